// One aircraft-step of the simulator's hot loop (sim.h, StepAircraft). The laws come inline
// from step_laws.h so that the whole step is one body.

#include <cmath>

#include "step_laws.h"
#include "wingman/sim.h"

namespace wingman {

AircraftStepMetrics StepAircraft(const ScenarioSpec& s, const PreparedPlant& plant,
                                 const AutopilotGains& autopilot, const AutopilotTargets& targets,
                                 double bank_offset_rad, const Vec3& drift_ned_mps, bool advance,
                                 AircraftLoop* a) {
  const AirframeParams& p = s.airframe;
  const double dt = s.dt_s;
  AircraftLoop& c = *a;

  // Controls from the state at t.
  laws::StepAutopilot(p, autopilot, &c.autopilot, c.x, c.f, targets, dt, bank_offset_rad, &c.ap);
  c.saturated = laws::StepInnerLoops(p, plant.gains, &c.inner, c.x, c.ap, dt, &c.u);

  // Per-step metrics at t.
  AircraftStepMetrics m;
  const FlightCondition& f = c.f;
  m.bank_rad = std::abs(f.phi_rad);
  Vec4 lon_dot;
  Vec5 lat_dot;
  laws::Derivatives(p, c.x, c.u, &lon_dot, &lat_dot);
  const double gamma_dot = lon_dot[3] - lon_dot[1];  // theta_dot - alpha_dot
  const double chi_dot = lat_dot[4] + lat_dot[0];    // r + beta_dot
  const double cg = f.cos_gamma;
  m.load_factor = std::hypot(f.speed_mps * chi_dot * cg, f.speed_mps * gamma_dot + kG0 * cg) / kG0;
  m.saturated = c.saturated;
  if (!advance) return m;

  // Advance to t + dt.
  laws::AdvanceAirframe(p, plant.discrete, c.u, &c.x, &c.f);
  c.x.pos_ned_m += dt * drift_ned_mps;
  c.f.altitude_m = -c.x.pos_ned_m.z();
  const EnvelopeLimits& env = s.envelope;
  m.inside = c.x.lon.allFinite() && c.x.lat.allFinite() && c.x.pos_ned_m.allFinite() &&
             std::abs(c.x.lon[0]) <= env.speed_deviation_mps &&
             std::abs(c.x.lon[1]) <= env.alpha_deviation_rad &&
             std::abs(c.x.lat[3]) <= env.bank_rad &&
             std::abs(c.x.lon[3]) <= env.pitch_deviation_rad;
  return m;
}

}  // namespace wingman
