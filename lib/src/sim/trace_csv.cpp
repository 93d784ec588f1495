// The trace as CSV (TraceCsvWriter).

#include <charconv>
#include <string>

#include "wingman/sim.h"

namespace wingman {

TraceCsvWriter::TraceCsvWriter(std::ostream& out, int aircraft_count) : out_(out) {
  out_ << "time_s";
  for (int i = 0; i < aircraft_count; ++i) {
    const std::string a = AircraftLabel(i);
    for (const char* col :
         {"north_m",        "east_m",     "altitude_m",    "phi_deg",      "theta_deg",
          "psi_deg",        "speed_mps",  "alpha_deg",     "beta_deg",     "cmd_heading_deg",
          "cmd_altitude_m", "cmd_vs_mps", "cmd_speed_mps", "ap_theta_deg", "ap_phi_deg",
          "elevator_deg",   "throttle",   "aileron_deg",   "rudder_deg",   "slot_error_m"}) {
      out_ << ',' << a << '_' << col;
    }
  }
  out_ << '\n';
}

void TraceCsvWriter::operator()(double time_s, const std::vector<TraceSample>& samples) {
  // The shortest text that reads back to the same double (a trace is for machines: plots,
  // comparisons with a replay).
  std::string line;
  auto put = [&line](double v) {
    char buf[32];
    line.append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
  };
  put(time_s);
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  for (const TraceSample& s : samples) {
    for (const double v : {s.pos_ned_m.x(),
                           s.pos_ned_m.y(),
                           -s.pos_ned_m.z(),
                           ToDeg(s.phi_rad),
                           ToDeg(s.theta_rad),
                           ToDeg(s.psi_rad),
                           s.speed_mps,
                           ToDeg(s.alpha_rad),
                           ToDeg(s.beta_rad),
                           ToDeg(s.targets.heading_rad),
                           s.targets.hold_altitude ? s.targets.altitude_m : kNan,
                           s.targets.hold_altitude ? kNan : s.targets.vertical_speed_mps,
                           s.targets.speed_mps,
                           ToDeg(s.ap.theta_rad),
                           ToDeg(s.ap.phi_rad),
                           ToDeg(s.actuators.elevator_rad),
                           s.actuators.throttle,
                           ToDeg(s.actuators.aileron_rad),
                           ToDeg(s.actuators.rudder_rad),
                           s.slot_error_m}) {
      line += ',';
      put(v);
    }
  }
  line += '\n';
  out_ << line;
}

}  // namespace wingman
