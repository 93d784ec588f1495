// The aircraft stage's kernel for the avx512 path (step_kernel.h), built with this target's
// instruction set (lib/CMakeLists.txt). It includes no Eigen and no other inline code that the
// rest of the program also emits, so nothing built for avx512 can be linked into another path.
#define WINGMAN_LANE_SIMD 1
#include "lanes/step_kernel.h"

namespace wingman::lane {

void StepLanesAvx512(const StageConstants& c, LaneData& d, int count, bool advance) {
  StepLanes<Batch>(c, d, count, advance);
}

void PilotLanesAvx512(PilotData& d, int count) { PilotLanes<Batch>(d, count); }

void NormalLanesAvx512(NormalData& d, int count) { NormalLanes<Batch>(d, count); }

void NearLanesAvx512(const NearData& d) { NearLanes<Batch>(d); }

}  // namespace wingman::lane
