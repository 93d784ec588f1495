#include "wingman/config.h"

#include "config_checks.h"
#include "wingman/detail/yaml_reader.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace wingman {

ConfigError::ConfigError(std::string file, int line, std::string key, const std::string& message)
    : std::runtime_error(file + ":" + (line > 0 ? std::to_string(line) + ":" : std::string()) +
                         " " + (key.empty() ? std::string() : key + ": ") + message),
      file_(std::move(file)),
      line_(line),
      key_(std::move(key)),
      message_(message) {}

namespace {

using namespace detail;  // NOLINT: the strict reader

// Every key a mapping accepts is read (so Finish knows it), even when absent.

PidGains ReadPid(std::optional<Map> m, PidGains g, bool output_is_angle, bool input_is_angle,
                 const std::string& limit_unit) {
  if (!m) return g;
  // Gains in files use degrees wherever the input or output is an angle.
  const double scale = (output_is_angle ? kDegToRad : 1.0) / (input_is_angle ? kDegToRad : 1.0);
  const double out_scale = output_is_angle ? kDegToRad : 1.0;
  g.kp = m->Number("kp", g.kp / scale, kAny) * scale;
  g.ki = m->Number("ki", g.ki / scale, kAny) * scale;
  g.kd = m->Number("kd", g.kd / scale, kAny) * scale;
  g.derivative_filter_s = m->Number("derivative_filter_s", g.derivative_filter_s, kPositive);
  const double limit = m->Number("limit_" + limit_unit, g.out_max / out_scale, kPositive);
  g.out_min = -limit * out_scale;
  g.out_max = limit * out_scale;
  m->Finish();
  return g;
}

void ReadLimit(Map& m, const std::string& k, double trim, double* lo, double* hi, bool degrees) {
  const double s = degrees ? kDegToRad : 1.0;
  const auto v = m.OptVector(k, 2, kAny);
  if (!v) return;
  if (!((*v)[0] < (*v)[1])) {
    m.Fail(m.node()[k], m.Key(k), "expected [min, max] with min < max");
  }
  if (trim < (*v)[0] * s || trim > (*v)[1] * s) {
    m.Fail(m.node()[k], m.Key(k),
           "expected [min, max] containing the trim value " + Num(degrees ? ToDeg(trim) : trim));
  }
  *lo = (*v)[0] * s;
  *hi = (*v)[1] * s;
}

AirframeParams ReadAirframe(std::optional<Map> m) {
  if (!m) return DefaultAirframe();
  Trim trim;
  if (auto t = m->Sub("trim")) {
    trim.speed_mps = t->Number("speed_mps", trim.speed_mps, {20, 300});
    if (t->Has("altitude_m") && t->Has("altitude_ft")) {
      t->Fail(t->node(), t->Key("altitude_m"), "give altitude_m or altitude_ft, not both");
    }
    trim.altitude_m = t->Number("altitude_m", trim.altitude_m, {0, 11000});
    if (auto ft = t->OptNumber("altitude_ft", {0, 36000})) trim.altitude_m = *ft * kFtToM;
    trim.alpha_rad = t->Angle("alpha_deg", trim.alpha_rad, {-10, 20});
    trim.theta_rad = t->Angle("theta_deg", trim.theta_rad, {-30, 30});
    trim.elevator_rad = t->Angle("elevator_deg", trim.elevator_rad, {-30, 30});
    trim.aileron_rad = t->Angle("aileron_deg", trim.aileron_rad, {-30, 30});
    trim.rudder_rad = t->Angle("rudder_deg", trim.rudder_rad, {-30, 30});
    trim.thrust_kgf = t->Number("thrust_kgf", trim.thrust_kgf, kPositive);
    t->Finish();
  }
  ActuatorLimits limits;
  if (auto l = m->Sub("limits")) {
    ReadLimit(*l, "elevator_deg", trim.elevator_rad, &limits.elevator_min_rad,
              &limits.elevator_max_rad, true);
    ReadLimit(*l, "aileron_deg", trim.aileron_rad, &limits.aileron_min_rad, &limits.aileron_max_rad,
              true);
    ReadLimit(*l, "rudder_deg", trim.rudder_rad, &limits.rudder_min_rad, &limits.rudder_max_rad,
              true);
    if (auto v = l->OptVector("throttle", 2, {0, 1})) {
      if (!((*v)[0] < (*v)[1])) {
        l->Fail(l->node()["throttle"], l->Key("throttle"), "expected [min, max] with min < max");
      }
      limits.throttle_min = (*v)[0];
      limits.throttle_max = (*v)[1];
    }
    l->Finish();
  }
  AirframeParams p;
  if (m->Has("matrices")) {
    if (m->Has("derivatives") || m->Has("geometry")) {
      m->Fail(m->node()["matrices"], m->Key("matrices"),
              "matrices replace derivatives and geometry: give one or the other");
    }
    Map x = *m->Sub("matrices");
    p.trim = trim;
    p.limits = limits;
    p.a_lon = x.Matrix("a_lon", 4, 4);
    p.b_lon = x.Matrix("b_lon", 4, 2);
    p.a_lat = x.Matrix("a_lat", 5, 5);
    p.b_lat = x.Matrix("b_lat", 5, 2);
    p.throttle_trim = x.Number("throttle_trim", 0.6, {0, 1});
    p.source = x.OptString("source").value_or("user-supplied matrices in " + m->file());
    x.Finish();
  } else {
    AeroDerivatives d;
    if (auto dm = m->Sub("derivatives")) {
      double* fields[] = {&d.cd_parasite, &d.oswald, &d.cl_alpha, &d.cm_alpha, &d.cm_alpha_dot,
                          &d.cm_q,        &d.cl_de,  &d.cm_de,    &d.cy_beta,  &d.cy_dr,
                          &d.cl_beta,     &d.cl_p,   &d.cl_r,     &d.cl_da,    &d.cl_dr,
                          &d.cn_beta,     &d.cn_p,   &d.cn_r,     &d.cn_da,    &d.cn_dr};
      const char* names[] = {"cd_parasite", "oswald", "cl_alpha", "cm_alpha", "cm_alpha_dot",
                             "cm_q",        "cl_de",  "cm_de",    "cy_beta",  "cy_dr",
                             "cl_beta",     "cl_p",   "cl_r",     "cl_da",    "cl_dr",
                             "cn_beta",     "cn_p",   "cn_r",     "cn_da",    "cn_dr"};
      for (std::size_t i = 0; i < std::size(names); ++i) {
        const Range r = i < 2 ? kPositive : kAny;
        *fields[i] = dm->Number(names[i], *fields[i], r);
      }
      dm->Finish();
    }
    AirframeGeometry g;
    if (auto gm = m->Sub("geometry")) {
      g.mass_kg = gm->Number("mass_kg", g.mass_kg, kPositive);
      g.wing_area_m2 = gm->Number("wing_area_m2", g.wing_area_m2, kPositive);
      g.span_m = gm->Number("span_m", g.span_m, kPositive);
      g.chord_m = gm->Number("chord_m", g.chord_m, kPositive);
      g.ixx_kgm2 = gm->Number("ixx_kgm2", g.ixx_kgm2, kPositive);
      g.iyy_kgm2 = gm->Number("iyy_kgm2", g.iyy_kgm2, kPositive);
      g.izz_kgm2 = gm->Number("izz_kgm2", g.izz_kgm2, kPositive);
      g.thrust_max_kgf = gm->Number("thrust_max_kgf", g.thrust_max_kgf, kPositive);
      gm->Finish();
    }
    if (trim.thrust_kgf >= g.thrust_max_kgf) {
      m->Fail(
          m->node(), m->Key("trim.thrust_kgf"),
          "expected a trim thrust below geometry.thrust_max_kgf (" + Num(g.thrust_max_kgf) + ")");
    }
    p = BuildFromDerivatives(d, g, trim, limits);
    const bool defaults = !m->Has("derivatives") && !m->Has("geometry");
    p.source = defaults ? DefaultAirframe().source
                        : "Navion-based derivatives with overrides from " + m->file();
  }
  if (p.throttle_trim < p.limits.throttle_min || p.throttle_trim > p.limits.throttle_max) {
    m->Fail(m->node(), m->Key("limits.throttle"),
            "expected [min, max] containing the trim throttle " + Num(p.throttle_trim));
  }
  m->Finish();
  return p;
}

InnerLoopWeights ReadWeights(std::optional<Map> m) {
  InnerLoopWeights w;
  if (!m) return w;
  auto vec = [&](const std::string& k, auto& target) {
    if (auto v = m->OptVector(k, static_cast<std::size_t>(target.size()), kNonNegative)) {
      for (int i = 0; i < target.size(); ++i) target[i] = (*v)[i];
    }
  };
  vec("q_elevator", w.q_elevator);
  w.r_elevator = m->Number("r_elevator", w.r_elevator, kPositive);
  vec("q_throttle", w.q_throttle);
  w.r_throttle = m->Number("r_throttle", w.r_throttle, kPositive);
  vec("q_lateral", w.q_lateral);
  if (auto v = m->OptVector("r_lateral", 2, kPositive)) w.r_lateral = {(*v)[0], (*v)[1]};
  m->Finish();
  return w;
}

AircraftInit ReadInit(Map m, const ScenarioSpec& s) {
  AircraftInit a;
  a.pos_ned_m.x() = m.Number("north_m", 0.0, kPositionM);
  a.pos_ned_m.y() = m.Number("east_m", 0.0, kPositionM);
  a.pos_ned_m.z() = -m.Number("altitude_m", s.airframe.trim.altitude_m, {0, 20000});
  a.heading_rad = m.Angle("heading_deg", 0.0, {-360, 360});
  const double v0 = s.airframe.trim.speed_mps, dv = s.envelope.speed_deviation_mps;
  a.speed_mps = m.OptNumber("speed_mps", {std::max(1.0, v0 - dv), v0 + dv});
  m.Finish();
  return a;
}

FormationShape ReadShape(const YAML::Node& v, const std::string& key, const std::string& file,
                         const ScenarioSpec& s) {
  std::string names;
  for (const auto& n : ShapeNames()) names += n + ", ";
  names += "custom";
  FormationShape shape;
  if (v.IsScalar()) {
    if (!MakeShape(v.Scalar(), s.followers, s.spacing_m, &shape)) {
      throw ConfigError(file, LineOf(v), key,
                        "expected a shape (" + names + "), got " + Describe(v));
    }
    return shape;
  }
  Map m(file, v, key);
  const std::string name = m.Choice("name", "", [&] {
    auto all = ShapeNames();
    all.push_back("custom");
    return all;
  }());
  if (name.empty()) m.Fail(v, m.Key("name"), "missing; expected one of " + names);
  const double spacing = m.Number("spacing_m", s.spacing_m, kPositive);
  const auto label = m.OptName("label");
  const YAML::Node slots = m.Raw("slots");
  if (name == "custom") {
    if (!slots || !slots.IsSequence() || static_cast<int>(slots.size()) != s.followers) {
      m.Fail(slots ? slots : v, m.Key("slots"),
             "expected a list of " + std::to_string(s.followers) +
                 " slots [forward_m, right_m, up_m], got " + Describe(slots));
    }
    shape.name = "custom";
    for (std::size_t i = 0; i < slots.size(); ++i) {
      const auto x =
          m.Vector(slots[i], m.Key("slots") + "[" + std::to_string(i) + "]", 3, kPositionM);
      shape.slots.push_back({x[0], x[1], x[2]});
    }
    if (MinFigureDist(shape) <= 0.0) {
      m.Fail(slots, m.Key("slots"), "expected distinct slots away from the leader (origin)");
    }
  } else {
    if (slots) m.Fail(slots, m.Key("slots"), "slots are only given for name: custom");
    MakeShape(name, s.followers, spacing, &shape);
  }
  if (label) shape.name = *label;  // the name the metrics report
  m.Finish();
  return shape;
}

double ReadRepulsiveRadius(Map& m, double radius, double def_r0);
Obstacle ReadObstacle(Map o);

ScheduleEntry ReadEntry(Map m, const ScenarioSpec& s) {
  ScheduleEntry e;
  e.origin = m.file() + ":" + std::to_string(LineOf(m.node()));
  e.time_s = m.Required("time_s", {0, s.duration_s});
  const double vs_lim = s.autopilot.altitude.out_max;
  const double v0 = s.airframe.trim.speed_mps, dv = s.autopilot.speed_limit_mps;
  const auto heading = m.OptNumber("heading_deg", {-360, 360});
  const auto vs = m.OptNumber("vertical_speed_mps", {-vs_lim, vs_lim});
  const auto alt = m.OptNumber("altitude_m", {0, 20000});
  const auto speed = m.OptNumber("speed_mps", {std::max(1.0, v0 - dv), v0 + dv});
  const auto sideslip = m.OptNumber("sideslip_deg", {-10, 10});
  const std::string turn = m.Choice("turn", "shortest", {"shortest", "left", "right"});
  const auto mode_name = m.OptString("mode");
  const bool any = heading || vs || alt || speed || sideslip || mode_name;
  if (any) {
    ManoeuvreCommand c;
    FlightMode mode;
    if (mode_name) {
      if (!ParseFlightMode(*mode_name, &mode)) {
        std::string all;
        for (int i = 0; i < kFlightModeCount; ++i) {
          all += (i ? ", " : "") + std::string(FlightModeName(static_cast<FlightMode>(i)));
        }
        m.Fail(m.node()["mode"], m.Key("mode"),
               "expected one of " + all + ", got '" + *mode_name + "'");
      }
    } else {
      // Inferred from the values given: at most one of heading, speed, sideslip, altitude.
      const int targets = !!heading + !!speed + !!sideslip + !!alt;
      if (targets > 1 || (alt && vs)) {
        m.Fail(m.node(), m.Key("mode"),
               "missing; the values given fit several flight modes, name one");
      }
      if (heading)
        mode = vs ? FlightMode::kHeadingVariableAltitude : FlightMode::kHeadingConstantAltitude;
      else if (speed)
        mode = vs ? FlightMode::kSpeedVariableAltitude : FlightMode::kSpeedConstantAltitude;
      else if (sideslip)
        mode = vs ? FlightMode::kSideslipVariableAltitude : FlightMode::kSideslipConstantAltitude;
      else if (alt)
        mode = FlightMode::kReachAltitude;
      else
        mode = FlightMode::kReachVerticalSpeed;
    }
    c.mode = mode;
    // Which values each mode needs; any other manoeuvre value is an error.
    const bool want_heading = mode == FlightMode::kHeadingConstantAltitude ||
                              mode == FlightMode::kHeadingVariableAltitude;
    const bool want_speed =
        mode == FlightMode::kSpeedConstantAltitude || mode == FlightMode::kSpeedVariableAltitude;
    const bool want_sideslip = mode == FlightMode::kSideslipConstantAltitude ||
                               mode == FlightMode::kSideslipVariableAltitude;
    const bool want_alt = mode == FlightMode::kReachAltitude;
    const bool want_vs =
        mode == FlightMode::kReachVerticalSpeed || mode == FlightMode::kHeadingVariableAltitude ||
        mode == FlightMode::kSideslipVariableAltitude || mode == FlightMode::kSpeedVariableAltitude;
    const std::string mn(FlightModeName(mode));
    auto check = [&](bool want, bool have, const std::string& k) {
      if (want && !have) m.Fail(m.node(), m.Key(k), "missing; mode " + mn + " needs it");
      if (!want && have) m.Fail(m.node()[k], m.Key(k), "not used by mode " + mn);
    };
    check(want_heading, heading.has_value(), "heading_deg");
    check(want_speed, speed.has_value(), "speed_mps");
    check(want_sideslip, sideslip.has_value(), "sideslip_deg");
    check(want_alt, alt.has_value(), "altitude_m");
    check(want_vs, vs.has_value(), "vertical_speed_mps");
    if (!want_heading && m.Has("turn")) {
      m.Fail(m.node()["turn"], m.Key("turn"), "not used by mode " + mn);
    }
    c.heading_rad = Deg(heading.value_or(0));
    c.turn = turn == "left"    ? TurnDirection::kLeft
             : turn == "right" ? TurnDirection::kRight
                               : TurnDirection::kShortest;
    c.vertical_speed_mps = vs.value_or(0);
    c.altitude_m = alt.value_or(0);
    c.speed_mps = speed.value_or(0);
    c.sideslip_rad = Deg(sideslip.value_or(0));
    e.manoeuvre = c;
  } else if (m.Has("turn")) {
    m.Fail(m.node()["turn"], m.Key("turn"), "a turn needs heading_deg");
  }
  if (const YAML::Node sh = m.Raw("shape")) e.shape = ReadShape(sh, m.Key("shape"), m.file(), s);
  if (const YAML::Node ob = m.Raw("obstacle")) {
    e.obstacle = ReadObstacle(Map(m.file(), ob, m.Key("obstacle")));
  }
  const std::string fm = m.Choice("follower_mode", "", {"formation", "autonomous"});
  if (!fm.empty()) {
    e.follower_mode = fm == "formation" ? FollowerMode::kFormation : FollowerMode::kAutonomous;
  }
  m.Finish();
  if (!e.manoeuvre && !e.shape && !e.follower_mode && !e.obstacle) {
    m.Fail(m.node(), m.Key(""),
           "an entry needs a manoeuvre (mode or its values), a shape, a follower_mode or an "
           "obstacle");
  }
  return e;
}

RepulsionGains ReadRepulsion(std::optional<Map> m, RepulsionGains g) {
  if (!m) return g;
  g.k_r1 = m->Number("k_r1", g.k_r1, kPositive);
  g.k_r2 = m->Number("k_r2", g.k_r2, kPositive);
  m->Finish();
  return g;
}

/// r0 = R_obs + toll: either the repulsive radius itself or the tolerance.
double ReadRepulsiveRadius(Map& m, double radius, double def_r0) {
  if (m.Has("repulsive_radius_m") && m.Has("tolerance_m")) {
    m.Fail(m.node()["tolerance_m"], m.Key("tolerance_m"),
           "give repulsive_radius_m or tolerance_m, not both");
  }
  double r0 = m.Number("repulsive_radius_m", def_r0, kPositive);
  const bool by_tolerance = m.Has("tolerance_m");
  if (auto toll = m.OptNumber("tolerance_m", kPositive)) r0 = radius + *toll;
  if (!(r0 > radius)) {
    m.Fail(
        m.node(), m.Key(by_tolerance ? "tolerance_m" : "repulsive_radius_m"),
        "expected a repulsive radius larger than radius_m (" + Num(radius) + "), got " + Num(r0));
  }
  return r0;
}

}  // namespace

namespace detail {

/// Checks of the APF settings that hold whether or not the file has an `apf` section.
void CheckApf(const ApfSpec& a, const ScenarioSpec& s, const YAML::Node& at,
              const std::string& file) {
  auto fail = [&](const std::string& key, const std::string& msg) {
    throw ConfigError(file, LineOf(at), key, msg);
  };
  const double period = 1.0 / a.rate_hz;
  if (period < s.dt_s - 1e-12 || period > s.duration_s) {
    fail("apf.rate_hz", "expected an APF period (1 / rate_hz = " + Num(period) +
                            " s) between dt_s (" + Num(s.dt_s) + " s) and duration_s");
  }
  const double steps = period / s.dt_s;
  if (std::abs(steps - std::round(steps)) > 1e-6 * steps) {
    fail("apf.rate_hz",
         "expected an APF period that is a whole number of dt_s steps, got " + Num(steps));
  }
  const GridSpec& g = a.grid;
  const double per_axis_xy = 2.0 * std::round(g.half_extent_xy_m / g.spacing_m) + 1.0;
  const double per_axis_z =
      a.planar ? 1.0 : 2.0 * std::round(g.half_extent_z_m / g.spacing_m) + 1.0;
  if (per_axis_xy < 3.0 || (!a.planar && per_axis_z < 3.0)) {
    fail("apf.grid.spacing_m",
         "expected at least 3 grid points per axis (a half extent of at "
         "least one spacing), got spacing " +
             Num(g.spacing_m) + " m");
  }
  const double points = per_axis_xy * per_axis_xy * per_axis_z;
  const double cap = a.solver == GradientSolver::kFullGrid ? 5e6 : 1e9;
  if (points > cap) {
    fail("apf.grid.spacing_m", "expected at most " + Num(cap) + " grid points" +
                                   (a.solver == GradientSolver::kFullGrid ? " for full_grid" : "") +
                                   ", got " + Num(points));
  }
}

/// Every slot of every shape must lie inside the APF grid, two spacings from its edge: the
/// nearest grid point of a follower outside the grid is on the edge, where the field cannot
/// lead it to a slot beyond.
void CheckSlotsInGrid(const ApfSpec& a, const FormationShape& shape, const YAML::Node& at,
                      const std::string& file, const std::string& key) {
  const double margin = 2.0 * a.grid.spacing_m;
  for (std::size_t i = 0; i < shape.slots.size(); ++i) {
    const Vec3& v = shape.slots[i];
    const bool out = std::abs(v.x()) > a.grid.half_extent_xy_m - margin ||
                     std::abs(v.y()) > a.grid.half_extent_xy_m - margin ||
                     (!a.planar && std::abs(v.z()) > a.grid.half_extent_z_m - margin);
    if (out) {
      throw ConfigError(
          file, LineOf(at), key,
          "slot of F" + std::to_string(i + 1) + " [" + Num(v.x()) + ", " + Num(v.y()) + ", " +
              Num(v.z()) + "] m lies outside the APF grid less two spacings (half extent " +
              Num(a.grid.half_extent_xy_m) + " m" +
              (a.planar ? "" : ", half height " + Num(a.grid.half_extent_z_m) + " m") +
              "); enlarge apf.grid or shrink the shape");
    }
  }
}

std::optional<std::string> StepsError(const ScenarioSpec& s) {
  const double steps = s.duration_s / s.dt_s;
  if (steps < 1.0 || steps > 1e8) {
    return "expected between 1 and 1e8 time steps of dt_s (" + Num(s.dt_s) + " s), got " +
           Num(steps);
  }
  if (std::abs(steps - std::round(steps)) > 1e-6 * steps) {
    return "expected a whole number of dt_s (" + Num(s.dt_s) + " s) steps, got " + Num(steps);
  }
  return std::nullopt;
}

void CheckSteps(const ScenarioSpec& s, const YAML::Node& at, const std::string& file) {
  if (auto e = StepsError(s)) throw ConfigError(file, LineOf(at), "duration_s", *e);
}

std::optional<std::string> LatencyError(const ScenarioSpec& s) {
  if (s.law != FormationLaw::kApf) return std::nullopt;
  const double ticks = s.disturbances.latency_s * s.apf.rate_hz;
  if (std::abs(ticks - std::round(ticks)) <= 1e-6) return std::nullopt;
  return "expected a whole number of APF periods (" + Num(1.0 / s.apf.rate_hz) + " s), got " +
         Num(s.disturbances.latency_s);
}

bool ApfChecked(const ScenarioSpec& s, const YAML::Node& root) {
  return s.law == FormationLaw::kApf || static_cast<bool>(root["apf"]);
}

void FollowersFromLeader(ScenarioSpec& s) {
  // Followers start in their slots of the initial shape, flying as the leader does.
  s.follower_init.clear();
  const LeaderData l{s.leader.pos_ned_m, s.leader.heading_rad, 0, 0};
  for (const Vec3& slot : s.initial_shape.slots) {
    s.follower_init.push_back({SlotNed(l, slot), s.leader.heading_rad, s.leader.speed_mps});
  }
}

void CheckGuidanceKey(const LeaderGuidance& lg, const std::string& k, const YAML::Node& at,
                      const std::string& file) {
  const char* mode = lg.mode == LeaderGuidanceMode::kRoute   ? "route"
                     : lg.mode == LeaderGuidanceMode::kTrack ? "track"
                                                             : "heading";
  if (k == "bank_deg") {
    if (lg.mode == LeaderGuidanceMode::kHeading) {
      throw ConfigError(file, LineOf(at), "leader_guidance." + k,
                        "used by modes track and route only");
    }
  } else if (lg.mode != LeaderGuidanceMode::kRoute) {
    throw ConfigError(file, LineOf(at), "leader_guidance." + k,
                      "used by mode route only (mode is " + std::string(mode) + ")");
  }
}

void CheckLegs(const ScenarioSpec& s, const YAML::Node* waypoints, const std::string& file) {
  Vec2 from = s.leader.pos_ned_m.head<2>();
  const std::vector<Vec2>& wp = s.leader_guidance.waypoints_ne_m;
  for (std::size_t i = 0; i < wp.size(); ++i) {
    if ((wp[i] - from).norm() < 1.0) {
      throw ConfigError(file, waypoints ? LineOf((*waypoints)[i]) : 0,
                        "leader_guidance.waypoints[" + std::to_string(i) + "]",
                        "a leg must be at least 1 m long; this point is " +
                            Num((wp[i] - from).norm()) + " m from the " +
                            (i ? "previous waypoint" : "leader's initial position"));
    }
    from = wp[i];
  }
}

}  // namespace detail

namespace {

/// A switch a campaign override (a number) can set: true/false or 0/1.
bool ReadFlag(Map& in, const std::string& key, bool def) {
  const YAML::Node v = in.Raw(key);
  if (!v) return def;
  if (v.IsScalar() && (v.Scalar() == "true" || v.Scalar() == "false")) {
    return v.Scalar() == "true";
  }
  const double x = in.ToNumber(v, in.Key(key), {0, 1});
  if (x != 0.0 && x != 1.0) {
    in.Fail(v, in.Key(key), "expected true, false, 0 or 1, got " + Describe(v));
  }
  return x == 1.0;
}

void ReadApfRadius(Map& r, RadiusLaw& l) {
  l.speed_low_mps = r.Number("speed_low_mps", l.speed_low_mps, kPositive);
  l.speed_high_mps = r.Number("speed_high_mps", l.speed_high_mps, kPositive);
  if (!(l.speed_low_mps < l.speed_high_mps)) {
    r.Fail(r.node(), r.Key("speed_low_mps"),
           "expected speed_low_mps below speed_high_mps (" + Num(l.speed_high_mps) + ")");
  }
  l.r_min_leader_m = r.Number("r_min_leader_m", l.r_min_leader_m, kPositive);
  l.r_min_follower_m = r.Number("r_min_follower_m", l.r_min_follower_m, kPositive);
  l.r_max_leader_cap_m =
      r.Number("r_max_leader_cap_m", l.r_max_leader_cap_m, {l.r_min_leader_m, kInf});
  l.r_max_follower_cap_m =
      r.Number("r_max_follower_cap_m", l.r_max_follower_cap_m, {l.r_min_follower_m, kInf});
  r.Finish();
}

void ReadApfVelocity(Map& v, VelocityCommandGains& g) {
  if (auto x = v.OptVector("gains", 3, kPositive)) g.gain = {(*x)[0], (*x)[1], (*x)[2]};
  if (auto x = v.OptVector("caps_mps", 3, kPositive)) g.cap_mps = {(*x)[0], (*x)[1], (*x)[2]};
  g.avoidance_cap_scale = v.Number("avoidance_cap_scale", g.avoidance_cap_scale, {1, 100});
  g.avoidance_cap_aircraft = ReadFlag(v, "avoidance_cap_aircraft", g.avoidance_cap_aircraft);
  v.Finish();
}

/// The grid, the velocity command, the control gains and the law variants of `apf`.
void ReadApfParts(Map& m, ApfSpec& a) {
  a.grid.planar = a.planar;
  if (!a.planar) {  // 3D grids are coarser (Sect. VIII.A)
    a.grid.spacing_m = 4.0;
    a.grid.half_extent_xy_m = 160.0;
    a.grid.half_extent_z_m = 100.0;
  }
  if (auto g = m.Sub("grid")) {
    a.grid.spacing_m = g->Number("spacing_m", a.grid.spacing_m, kPositive);
    a.grid.half_extent_xy_m =
        g->Number("half_extent_m", a.grid.half_extent_xy_m, {a.grid.spacing_m, 1e5});
    a.grid.half_extent_z_m =
        g->Number("half_height_m", a.grid.half_extent_z_m, {a.grid.spacing_m, 1e5});
    g->Finish();
  }
  if (auto v = m.Sub("velocity")) ReadApfVelocity(*v, a.velocity);
  if (auto c = m.Sub("control")) {
    a.control.lateral = ReadPid(c->Sub("lateral"), a.control.lateral, true, false, "deg");
    a.control.forward = ReadPid(c->Sub("forward"), a.control.forward, false, false, "mps");
    a.control.height = ReadPid(c->Sub("height"), a.control.height, false, false, "mps");
    c->Finish();
  }
  // Law variants, off by default (docs/MODEL.md, "Law variants").
  a.latency_compensation = m.Number("latency_compensation", a.latency_compensation, {0, 1});
  a.latency_compensation_turn =
      ReadFlag(m, "latency_compensation_turn", a.latency_compensation_turn);
  a.slot_assignment = ReadFlag(m, "slot_assignment", a.slot_assignment);
  a.time_to_contact_s = m.Number("time_to_contact_s", a.time_to_contact_s, {0, 600});
  if (auto p = m.Sub("predictive_avoidance")) {
    PredictiveAvoidanceSpec& q = a.predictive;
    q.horizon_s = p->Number("horizon_s", q.horizon_s, {0, 600});
    q.buffer_m = p->Number("buffer_m", q.buffer_m, {0, 1000});
    q.aircraft = ReadFlag(*p, "aircraft", q.aircraft);
    q.aircraft_buffer_m = p->Number("aircraft_buffer_m", q.aircraft_buffer_m, {0, 1000});
    q.cap_scale = p->Number("cap_scale", q.cap_scale, {1, 100});
    q.turn = ReadFlag(*p, "turn", q.turn);
    p->Finish();
  }
}

ApfSpec ReadApf(std::optional<Map> m) {
  ApfSpec a;
  if (!m) return a;
  const int dims = m->Int("dimensions", 2, 2, 3);
  a.planar = dims == 2;
  const std::string solver = m->Choice("solver", "stencil", {"stencil", "full_grid", "analytic"});
  a.solver = solver == "stencil"     ? GradientSolver::kStencil
             : solver == "full_grid" ? GradientSolver::kFullGrid
                                     : GradientSolver::kAnalytic;
  a.rate_hz = m->Number("rate_hz", a.rate_hz, kPositive);
  a.body_frame = m->Choice("frame", "body", {"body", "heading"}) == "body";
  a.k_a = m->Number("k_a", a.k_a, kPositive);
  a.law = m->Choice("repulsion", "dang", {"dang", "firas"}) == "dang" ? RepulsionLaw::kDang
                                                                      : RepulsionLaw::kFiras;
  a.leader = ReadRepulsion(m->Sub("leader"), a.leader);
  a.follower = ReadRepulsion(m->Sub("follower"), a.follower);
  a.obstacle = ReadRepulsion(m->Sub("obstacle"), a.obstacle);
  a.no_fly = ReadRepulsion(m->Sub("no_fly_zone"), a.no_fly);
  a.firas_min_distance_m = m->Number("firas_min_distance_m", a.firas_min_distance_m, kPositive);
  if (auto r = m->Sub("radius")) ReadApfRadius(*r, a.radius);
  ReadApfParts(*m, a);
  m->Finish();
  return a;
}

/// One sphere, as in `world.obstacles` (and a schedule entry's or command's `obstacle`).
Obstacle ReadObstacle(Map o) {
  Obstacle ob;
  ob.centre_ned_m = {o.Required("north_m", kPositionM), o.Required("east_m", kPositionM),
                     -o.Required("altitude_m", {-500, 20000})};
  ob.radius_m = o.Required("radius_m", kPositive);
  ob.repulsive_radius_m = ReadRepulsiveRadius(o, ob.radius_m, 2.0 * ob.radius_m);
  if (auto v = o.OptVector("velocity_ned_mps", 3, {-1000, 1000})) {
    ob.velocity_ned_mps = {(*v)[0], (*v)[1], (*v)[2]};
  }
  o.Finish();
  return ob;
}

World ReadWorld(std::optional<Map> m) {
  World w;
  if (!m) return w;
  w.sensing_range_m = m->Number("sensing_range_m", w.sensing_range_m, kPositive);
  auto list = [&](const std::string& key, auto&& read) {
    const YAML::Node v = m->Raw(key);
    if (!v) return;
    if (!v.IsSequence()) m->Fail(v, m->Key(key), "expected a list, got " + Describe(v));
    for (std::size_t i = 0; i < v.size(); ++i) {
      read(Map(m->file(), v[i], m->Key(key) + "[" + std::to_string(i) + "]"),
           key + "[" + std::to_string(i) + "]");
    }
  };
  std::set<std::string> names;
  auto read_name = [&](Map& o, const std::string& fallback) {
    std::string name = o.OptString("name").value_or(fallback);
    if (name.empty() || name.size() > 64 ||
        name.find_first_not_of(
            "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-[].") !=
            std::string::npos) {
      o.Fail(o.node()["name"], o.Key("name"),
             "expected 1 to 64 letters, digits or _-[]., got '" + name + "'");
    }
    if (!names.insert(name).second) {
      o.Fail(o.node()["name"] ? o.node()["name"] : o.node(), o.Key("name"),
             "'" + name + "' names another obstacle or zone already; names must be unique");
    }
    return name;
  };
  list("obstacles", [&](Map o, const std::string& fallback) {
    const std::string name = read_name(o, fallback);  // read before ReadObstacle finishes `o`
    Obstacle ob = ReadObstacle(o);
    ob.name = name;
    w.obstacles.push_back(ob);
  });
  list("no_fly_zones", [&](Map z, const std::string& fallback) {
    NoFlyZone nz;
    nz.name = read_name(z, fallback);
    nz.centre_ne_m = {z.Required("north_m", kPositionM), z.Required("east_m", kPositionM)};
    nz.radius_m = z.Required("radius_m", kPositive);
    nz.repulsive_radius_m = ReadRepulsiveRadius(z, nz.radius_m, 2.0 * nz.radius_m);
    nz.floor_m = z.Number("floor_m", nz.floor_m, kAny);
    nz.ceiling_m = z.Number("ceiling_m", nz.ceiling_m, {nz.floor_m, kInf, true});
    z.Finish();
    w.no_fly_zones.push_back(nz);
  });
  m->Finish();
  return w;
}

}  // namespace

namespace detail {

/// A heading manoeuvre (a schedule entry's or a run-time command's, `key` its place) for a
/// leader flown on a route is refused: the pilot orders the heading, and the command would
/// fight it.
void CheckNoHeadingOnRoute(const ScenarioSpec& s, const ScheduleEntry& e, const std::string& file,
                           int line, const std::string& key) {
  const ManoeuvreCommand* mc = e.manoeuvre ? &*e.manoeuvre : nullptr;
  if (mc && s.leader_guidance.mode == LeaderGuidanceMode::kRoute &&
      (mc->mode == FlightMode::kHeadingConstantAltitude ||
       mc->mode == FlightMode::kHeadingVariableAltitude)) {
    throw ConfigError(file, line, key + "heading_deg",
                      std::string("the leader flies a route (leader_guidance.mode: route): a ") +
                          (key.empty() ? "commanded" : "scheduled") +
                          " heading would fight it; give the turn as a waypoint");
  }
}

}  // namespace detail

ScenarioSpec ParseScenario(const std::string& yaml_text, const std::string& file) {
  const YAML::Node root = LoadYaml(yaml_text, file);
  RefuseOtherKind(root, file, "a scenario");
  return ParseScenarioNode(root, file);
}

namespace {

/// name, description, duration_s, dt_s, followers, spacing_m.
void ReadTiming(Map& m, const YAML::Node& root, ScenarioSpec& s) {
  s.name = m.OptName("name").value_or(s.name);
  (void)m.OptString("description");
  s.duration_s = m.Required("duration_s", {0, 1e6, true, false});
  s.dt_s = m.Number("dt_s", s.dt_s, {1e-4, 0.1});
  CheckSteps(s, root["duration_s"], m.file());
  s.followers = m.Int("followers", s.followers, 1, 64);
  s.spacing_m = m.Number("spacing_m", s.spacing_m, {0, 1e5, true});
}

/// envelope, autopilot, formation_pid.
void ReadControl(Map& m, ScenarioSpec& s) {
  if (auto e = m.Sub("envelope")) {
    s.envelope.speed_deviation_mps =
        e->Number("speed_deviation_mps", s.envelope.speed_deviation_mps, kPositive);
    s.envelope.alpha_deviation_rad =
        e->Angle("alpha_deviation_deg", s.envelope.alpha_deviation_rad, {0, 90, true});
    s.envelope.bank_rad = e->Angle("bank_deg", s.envelope.bank_rad, {0, 180, true});
    s.envelope.pitch_deviation_rad =
        e->Angle("pitch_deviation_deg", s.envelope.pitch_deviation_rad, {0, 90, true});
    e->Finish();
  }
  if (auto a = m.Sub("autopilot")) {
    s.autopilot.altitude = ReadPid(a->Sub("altitude"), s.autopilot.altitude, false, false, "mps");
    s.autopilot.vertical_speed =
        ReadPid(a->Sub("vertical_speed"), s.autopilot.vertical_speed, true, false, "deg");
    s.autopilot.heading = ReadPid(a->Sub("heading"), s.autopilot.heading, true, true, "deg");
    s.autopilot.speed_limit_mps = a->Number("speed_limit_mps", s.autopilot.speed_limit_mps,
                                            {0, s.envelope.speed_deviation_mps, true});
    a->Finish();
  }
  if (auto f = m.Sub("formation_pid")) {
    s.formation_pid.lateral =
        ReadPid(f->Sub("lateral"), s.formation_pid.lateral, true, false, "deg");
    s.formation_pid.forward =
        ReadPid(f->Sub("forward"), s.formation_pid.forward, false, false, "mps");
    s.formation_pid.height = ReadPid(f->Sub("height"), s.formation_pid.height, false, false, "mps");
    s.formation_pid.bank_limit_rad =
        f->Angle("bank_limit_deg", s.formation_pid.bank_limit_rad, {0, 80, true});
    f->Finish();
  }
}

void ReadDisturbances(Map& d, ScenarioSpec& s) {
  Disturbances& x = s.disturbances;
  x.position_noise_m = d.Number("position_noise_m", x.position_noise_m, kNonNegative);
  x.latency_s = d.Number("latency_s", x.latency_s, {0, 60});
  x.dropout_probability = d.Number("dropout_probability", x.dropout_probability, {0, 1});
  if (auto w = d.OptVector("wind_mean_ned_mps", 3, {-100, 100})) {
    x.wind_mean_ned_mps = {(*w)[0], (*w)[1], (*w)[2]};
  }
  x.turbulence_sd_mps = d.Number("turbulence_sd_mps", x.turbulence_sd_mps, {0, 30});
  x.turbulence_time_s = d.Number("turbulence_time_s", x.turbulence_time_s, kPositive);
  x.turbulence_rate_hz =
      d.Number("turbulence_rate_hz", x.turbulence_rate_hz, {0, 1.0 / s.dt_s, true});
  if (auto e = LatencyError(s)) d.Fail(d.node()["latency_s"], d.Key("latency_s"), *e);
  d.Finish();
}

/// stall, metrics and random.
void ReadMonitoring(Map& m, ScenarioSpec& s) {
  if (auto st = m.Sub("stall")) {
    StallDetection& x = s.stall;
    const YAML::Node en = st->Raw("enabled");
    if (en) {
      if (!en.IsScalar() || (en.Scalar() != "true" && en.Scalar() != "false")) {
        st->Fail(en, st->Key("enabled"), "expected true or false, got " + Describe(en));
      }
      x.enabled = en.Scalar() == "true";
    }
    x.time_s = st->Number("time_s", x.time_s, kPositive);
    x.distance_factor = st->Number("distance_factor", x.distance_factor, kPositive);
    x.force_ratio = st->Number("force_ratio", x.force_ratio, kPositive);
    st->Finish();
  }
  if (auto mm = m.Sub("metrics")) {
    s.metrics.formation_tolerance_m =
        mm->Number("formation_tolerance_m", s.metrics.formation_tolerance_m, kPositive);
    s.metrics.formation_hold_s =
        mm->Number("formation_hold_s", s.metrics.formation_hold_s, kNonNegative);
    s.metrics.collision_distance_m =
        mm->Number("collision_distance_m", s.metrics.collision_distance_m, kNonNegative);
    s.metrics.separation_distance_m =
        mm->Number("separation_distance_m", s.metrics.separation_distance_m, kNonNegative);
    mm->Finish();
  }
  if (auto rnd = m.Sub("random")) {
    // The key of the run's disturbance streams: a campaign run's (seed, run id), so that the
    // scenario file of a sampled run (wingman falsify) flies that run.
    auto whole = [&](const char* k, std::uint64_t def) {
      const YAML::Node v = rnd->Raw(k);
      if (!v) return def;
      std::uint64_t x = 0;
      const std::string t = v.IsScalar() ? v.Scalar() : std::string();
      const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), x);
      if (t.empty() || ec != std::errc() || end != t.data() + t.size()) {
        rnd->Fail(v, rnd->Key(k),
                  "expected an integer in [0, 18446744073709551615], got " + Describe(v));
      }
      return x;
    };
    s.random_seed = whole("seed", s.random_seed);
    s.random_run = whole("run", s.random_run);
    rnd->Finish();
  }
}

/// follower_mode, initial_shape, leader and follower_initial.
void ReadAircraft(Map& m, const YAML::Node& root, ScenarioSpec& s) {
  const std::string& file = m.file();
  const std::string fm = m.Choice("follower_mode", "formation", {"formation", "autonomous"});
  s.follower_mode = fm == "formation" ? FollowerMode::kFormation : FollowerMode::kAutonomous;
  if (const YAML::Node sh = m.Raw("initial_shape")) {
    s.initial_shape = ReadShape(sh, "initial_shape", file, s);
  } else {
    MakeShape("wall", s.followers, s.spacing_m, &s.initial_shape);
  }
  if (s.law == FormationLaw::kApf) {
    CheckSlotsInGrid(s.apf, s.initial_shape, root["initial_shape"] ? root["initial_shape"] : root,
                     file, "initial_shape");
  }
  if (auto l = m.Sub("leader")) {
    s.leader = ReadInit(*l, s);
  } else {
    s.leader.pos_ned_m.z() = -s.airframe.trim.altitude_m;
  }
  if (const YAML::Node fi = m.Raw("follower_initial")) {
    if (!fi.IsSequence() || static_cast<int>(fi.size()) != s.followers) {
      m.Fail(fi, "follower_initial",
             "expected a list of " + std::to_string(s.followers) + " initial states, got " +
                 Describe(fi));
    }
    for (std::size_t i = 0; i < fi.size(); ++i) {
      s.follower_init.push_back(
          ReadInit(Map(file, fi[i], "follower_initial[" + std::to_string(i) + "]"), s));
    }
  } else {
    FollowersFromLeader(s);
  }
}

void ReadLeaderGuidance(Map& g, ScenarioSpec& s) {
  LeaderGuidance& lg = s.leader_guidance;
  const std::string mode = g.Choice("mode", "heading", {"heading", "track", "route"});
  lg.mode = mode == "route"   ? LeaderGuidanceMode::kRoute
            : mode == "track" ? LeaderGuidanceMode::kTrack
                              : LeaderGuidanceMode::kHeading;
  for (const char* k :
       {"waypoints", "turn_lead_s", "capture_distance_m", "max_intercept_deg", "bank_deg"}) {
    if (g.Has(k)) CheckGuidanceKey(lg, k, g.node()[k], g.file());
  }
  lg.bank_rad = g.Angle("bank_deg", 0.0, {0, 60, true, false});
  lg.turn_lead_s = g.Number("turn_lead_s", lg.turn_lead_s, {-60, 60});
  lg.capture_distance_m = g.Number("capture_distance_m", lg.capture_distance_m, kPositive);
  lg.max_intercept_rad = g.Angle("max_intercept_deg", lg.max_intercept_rad, {0, 90, true});
  const YAML::Node wp = g.Raw("waypoints");
  if (lg.mode == LeaderGuidanceMode::kRoute) {
    if (!wp || !wp.IsSequence() || wp.size() == 0 || wp.size() > 1000) {
      g.Fail(wp ? wp : g.node(), g.Key("waypoints"),
             std::string(wp ? "" : "missing; ") +
                 "expected a list of 1 to 1000 [north_m, east_m] points" +
                 (wp ? ", got " + Describe(wp) : ""));
    }
    for (std::size_t i = 0; i < wp.size(); ++i) {
      const std::string key = g.Key("waypoints") + "[" + std::to_string(i) + "]";
      const std::vector<double> v = g.Vector(wp[i], key, 2, {-1e7, 1e7});
      lg.waypoints_ne_m.emplace_back(v[0], v[1]);
    }
    CheckLegs(s, &wp, g.file());
  }
  g.Finish();
}

/// The schedule, in the file's order.
void ReadSchedule(Map& m, const YAML::Node& sc, ScenarioSpec& s) {
  const std::string& file = m.file();
  if (!sc.IsSequence()) m.Fail(sc, "schedule", "expected a list of entries, got " + Describe(sc));
  for (std::size_t i = 0; i < sc.size(); ++i) {
    const std::string key = "schedule[" + std::to_string(i) + "]";
    s.schedule.push_back(ReadEntry(Map(file, sc[i], key), s));
    CheckNoHeadingOnRoute(s, s.schedule.back(), file, LineOf(sc[i]), key + ".");
    if (s.law == FormationLaw::kApf && s.schedule.back().shape) {
      CheckSlotsInGrid(s.apf, *s.schedule.back().shape, sc[i], file, key + ".shape");
    }
  }
}

}  // namespace

ScenarioSpec ReadScenarioNode(const YAML::Node& root, const std::string& file) {
  if (!root || root.IsNull()) throw ConfigError(file, 0, "", "empty file; expected a mapping");
  Map m(file, root, "");
  ScenarioSpec s;
  ReadTiming(m, root, s);
  s.airframe = ReadAirframe(m.Sub("airframe"));
  s.weights = ReadWeights(m.Sub("inner_loops"));
  ReadControl(m, s);
  s.law = m.Choice("formation_law", "pid", {"pid", "apf"}) == "pid" ? FormationLaw::kPid
                                                                    : FormationLaw::kApf;
  s.apf = ReadApf(m.Sub("apf"));
  // An `apf` block is checked whatever the law: one that an APF scenario would reject is a
  // mistake in a PID scenario too (and a campaign may switch the law).
  if (ApfChecked(s, root)) CheckApf(s.apf, s, root["apf"] ? root["apf"] : root, file);
  s.world = ReadWorld(m.Sub("world"));
  if (auto d = m.Sub("disturbances")) ReadDisturbances(*d, s);
  ReadMonitoring(m, s);
  ReadAircraft(m, root, s);
  if (auto g = m.Sub("leader_guidance")) ReadLeaderGuidance(*g, s);
  if (const YAML::Node sc = m.Raw("schedule")) ReadSchedule(m, sc, s);
  m.Finish();
  return s;
}

void SortSchedule(ScenarioSpec& s) {
  std::stable_sort(
      s.schedule.begin(), s.schedule.end(),
      [](const ScheduleEntry& a, const ScheduleEntry& b) { return a.time_s < b.time_s; });
}

ScenarioSpec ParseScenarioNode(const YAML::Node& root, const std::string& file) {
  ScenarioSpec s = ReadScenarioNode(root, file);
  SortSchedule(s);
  return s;
}

ScenarioSpec LoadScenarioFile(const std::string& path) {
  return ParseScenario(ReadConfigText(path, path, 0, ""), path);
}

ScheduleEntry ParseCommand(const ScenarioSpec& s, const std::string& text,
                           const std::string& source, int line) {
  std::string t = text;
  const auto first = t.find_first_not_of(" \t");
  if (first == std::string::npos || t[first] != '{') t = "{" + t + "}";
  YAML::Node n;
  try {
    n = LoadYaml(t, source);
  } catch (const ConfigError& ce) {
    throw ConfigError(source, line, "",
                      "not a valid command (a YAML flow mapping): " + ce.message());
  }
  ScheduleEntry e;
  try {
    e = ReadEntry(Map(source, n, ""), s);
    e.origin = source + ":" + std::to_string(line);
  } catch (const ConfigError& ce) {
    throw ConfigError(source, line, ce.key(), ce.message());
  }
  CheckNoHeadingOnRoute(s, e, source, line, "");
  return e;
}

}  // namespace wingman
