// The aircraft stage's kernel for the sse2 path (step_kernel.h), built with this target's
// instruction set (lib/CMakeLists.txt). It includes no Eigen and no other inline code that the
// rest of the program also emits, so nothing built for sse2 can be linked into another path.
#define WINGMAN_LANE_SIMD 1
#include "lanes/step_kernel.h"

namespace wingman::lane {

void StepLanesSse2(const StageConstants& c, LaneData& d, int count, bool advance) {
  StepLanes<Batch>(c, d, count, advance);
}

void PilotLanesSse2(PilotData& d, int count) { PilotLanes<Batch>(d, count); }

void NormalLanesSse2(NormalData& d, int count) { NormalLanes<Batch>(d, count); }

void NearLanesSse2(const NearData& d) { NearLanes<Batch>(d); }

}  // namespace wingman::lane
