#include "wingman/airframe.h"

#include "model/plant.h"
#include "wingman/linalg.h"

namespace wingman {

AirframeParams BuildFromDerivatives(const AeroDerivatives& d, const AirframeGeometry& g,
                                    const Trim& trim, const ActuatorLimits& limits) {
  const double u0 = trim.speed_mps;
  const double qbar = 0.5 * IsaDensity(trim.altitude_m) * u0 * u0;
  const double qs = qbar * g.wing_area_m2, qsc = qs * g.chord_m, qsb = qs * g.span_m;
  const double m = g.mass_kg, b = g.span_m, c = g.chord_m;
  // Trim lift equals weight in level flight; drag from the parabolic polar at that lift.
  const double cl0 = m * kG0 / qs;
  const double aspect = b * b / g.wing_area_m2;
  const double k_ind = 1.0 / (kPi * d.oswald * aspect);
  const double cd0 = d.cd_parasite + k_ind * cl0 * cl0;
  const double cd_alpha = 2.0 * k_ind * cl0 * d.cl_alpha;

  // Dimensional derivatives (Nelson Table 4.2); u, w in m/s, stability axes, theta0 = 0.
  const double xu = -2.0 * cd0 * qs / (m * u0);
  const double xw = -(cd_alpha - cl0) * qs / (m * u0);
  const double zu = -2.0 * cl0 * qs / (m * u0);
  const double zw = -(d.cl_alpha + cd0) * qs / (m * u0);
  const double mw = d.cm_alpha * qsc / (u0 * g.iyy_kgm2);
  const double mwdot = d.cm_alpha_dot * (c / (2.0 * u0)) * qsc / (u0 * g.iyy_kgm2);
  const double mq = d.cm_q * (c / (2.0 * u0)) * qsc / g.iyy_kgm2;
  const double zde = -d.cl_de * qs / m;
  const double mde = d.cm_de * qsc / g.iyy_kgm2;
  const double xdt = g.thrust_max_kgf * kG0 / m;

  AirframeParams p;
  p.trim = trim;
  p.limits = limits;
  p.throttle_trim = trim.thrust_kgf / g.thrust_max_kgf;
  // eq 5 state [V, alpha, q, theta] with w = u0 alpha (alpha-form of the u-w equations).
  p.a_lon << xu, xw * u0, 0.0, -kG0,                             //
      zu / u0, zw, 1.0, 0.0,                                     //
      mwdot * zu, (mw + mwdot * zw) * u0, mq + mwdot * u0, 0.0,  //
      0.0, 0.0, 1.0, 0.0;
  p.b_lon << 0.0, xdt,         //
      zde / u0, 0.0,           //
      mde + mwdot * zde, 0.0,  //
      0.0, 0.0;

  // Dimensional lateral derivatives (Nelson Table 5.1).
  const double ybeta = qs * d.cy_beta / m, ydr = qs * d.cy_dr / m;
  const double lbeta = qsb * d.cl_beta / g.ixx_kgm2;
  const double lp = qsb * b * d.cl_p / (2.0 * g.ixx_kgm2 * u0);
  const double lr = qsb * b * d.cl_r / (2.0 * g.ixx_kgm2 * u0);
  const double lda = qsb * d.cl_da / g.ixx_kgm2, ldr = qsb * d.cl_dr / g.ixx_kgm2;
  const double nbeta = qsb * d.cn_beta / g.izz_kgm2;
  const double np = qsb * b * d.cn_p / (2.0 * g.izz_kgm2 * u0);
  const double nr = qsb * b * d.cn_r / (2.0 * g.izz_kgm2 * u0);
  const double nda = qsb * d.cn_da / g.izz_kgm2, ndr = qsb * d.cn_dr / g.izz_kgm2;
  // eq 6 state [beta, p, r, phi, psi].
  p.a_lat << ybeta / u0, 0.0, -1.0, kG0 / u0, 0.0,  //
      lbeta, lp, lr, 0.0, 0.0,                      //
      nbeta, np, nr, 0.0, 0.0,                      //
      0.0, 1.0, 0.0, 0.0, 0.0,                      //
      0.0, 0.0, 1.0, 0.0, 0.0;
  p.b_lat << 0.0, ydr / u0,  //
      lda, ldr,              //
      nda, ndr,              //
      0.0, 0.0,              //
      0.0, 0.0;
  return p;
}

AirframeParams DefaultAirframe() {
  AirframeParams p =
      BuildFromDerivatives(AeroDerivatives{}, AirframeGeometry{}, Trim{}, ActuatorLimits{});
  p.source =
      "Navion non-dimensional derivatives (Teper 1969, NASA CR-96008; Nelson 1998 App. B) "
      "re-dimensionalised at the Table 1 trim (82.3111 m/s, 10000 ft ISA)";
  return p;
}

FlightCondition Condition(const AirframeParams& p, const AircraftState& s) {
  laws::Condition<double> f;
  laws::ConditionOf(laws::MakePlant(p), laws::ToLane(s), &f);
  return laws::FromLane(f);
}

DiscreteAirframe Discretise(const AirframeParams& p, double dt_s) {
  const ZohModel lon = DiscretiseZoh(p.a_lon, p.b_lon, dt_s);
  const ZohModel lat = DiscretiseZoh(p.a_lat, p.b_lat, dt_s);
  return {dt_s, lon.phi, lon.gamma, lat.phi, lat.gamma};
}

ActuatorCommand Saturate(const AirframeParams& p, const ActuatorCommand& u, bool* saturated) {
  laws::Command<double> o;
  const bool clipped = laws::Saturate(laws::MakePlant(p), laws::ToLane(u), &o);
  if (saturated) *saturated = clipped;
  return laws::FromLane(o);
}

AircraftState StepAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                           const AircraftState& s, const ActuatorCommand& u) {
  return StepAirframe(p, d, s, Condition(p, s), u, nullptr);
}

AircraftState StepAirframe(const AirframeParams& p, const DiscreteAirframe& d,
                           const AircraftState& s, const FlightCondition& fs,
                           const ActuatorCommand& u, FlightCondition* fn) {
  laws::State<double> x = laws::ToLane(s);
  laws::Condition<double> f = laws::ToLane(fs);  // fs and fn may be the same object
  laws::AdvanceAirframe(laws::MakePlant(p, &d), laws::ToLane(u), &x, &f);
  if (fn) *fn = laws::FromLane(f);
  return laws::FromLane(x);
}

void Derivatives(const AirframeParams& p, const AircraftState& s, const ActuatorCommand& u,
                 Vec4* lon_dot, Vec5* lat_dot) {
  double lon[4], lat[5];
  laws::Derivatives(laws::MakePlant(p), laws::ToLane(s), laws::ToLane(u), lon, lat);
  *lon_dot = Vec4(lon[0], lon[1], lon[2], lon[3]);
  *lat_dot << lat[0], lat[1], lat[2], lat[3], lat[4];
}

}  // namespace wingman
