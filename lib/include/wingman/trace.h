#pragma once
/// A run's trace: every aircraft's state at the trace times, to a sink or as CSV.

#include <functional>
#include <ostream>
#include <vector>

#include "wingman/scenario.h"

namespace wingman {

/// One aircraft at one instant, as traced.
struct TraceSample {
  Vec3 pos_ned_m;
  double phi_rad, theta_rad, psi_rad, speed_mps, alpha_rad, beta_rad;
  AutopilotTargets targets;
  AutopilotOutput ap;
  ActuatorCommand actuators;
  double slot_error_m;  ///< distance to the slot (followers in formation), else NaN
};

/// Receives the state of every aircraft at the trace times (index 0 leader).
using TraceSink = std::function<void(double time_s, const std::vector<TraceSample>&)>;

/// Writes a trace as CSV: a header naming every column, then one line per trace time.
class TraceCsvWriter {
 public:
  TraceCsvWriter(std::ostream& out, int aircraft_count);
  void operator()(double time_s, const std::vector<TraceSample>& samples);

 private:
  std::ostream& out_;
};

}  // namespace wingman
