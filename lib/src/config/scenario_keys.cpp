#include "wingman/scenario_keys.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <set>
#include <vector>

#include "config_checks.h"
#include "wingman/config.h"
#include "wingman/detail/yaml_reader.h"

namespace wingman {

namespace {

using namespace detail;  // NOLINT: the strict reader's ranges and texts

/// What a key's value touches beyond its own field (FinishScenarioKeys), and what the tree
/// must hold for the key to be set on the typed scenario (ResolveScenarioKey).
enum Flag : unsigned {
  kSwitch = 1u << 0,     ///< a switch: 0 or 1 (true or false in a file)
  kDuration = 1u << 1,   ///< the steps, the APF period, the schedule's times
  kApfRate = 1u << 2,    ///< the APF period, the latency
  kLatency = 1u << 3,    ///< a whole number of APF periods
  kLeader = 1u << 4,     ///< followers started from the leader, the route's first leg
  kRadius = 1u << 5,     ///< an obstacle's or zone's repulsive radius follows its radius
  kRepulsive = 1u << 6,  ///< ... or is given (not with tolerance_m in the tree)
  kCap = 1u << 7,        ///< apf.radius.r_max_*_cap_m is at least the minimum
  kRouteOnly = 1u << 8,  ///< a key of leader_guidance's route mode
  kBank = 1u << 9,       ///< leader_guidance.bank_deg: track and route modes
  kInApf = 1u << 10,     ///< needs the tree's `apf` mapping (its presence is checked)
  kGiven = 1u << 11,     ///< needs the key in the tree (a manoeuvre's values name its mode)
};

/// The list a key's `[]` indexes.
enum class List { kNone, kSchedule, kObstacles, kZones, kFollowers };

using Field = std::function<double*(ScenarioSpec&, std::size_t)>;

/// One row of the key table: a scenario key path (`[]` for a list's index), the numbers it
/// takes, its range in the file's units against the final scenario, and its field with the
/// factor from the file's units.
struct Row {
  Row(std::string path, int numbers, unsigned what, std::function<Range(const ScenarioSpec&)> in,
      Field field, double factor = 1.0, Field negated_field = nullptr)
      : pattern(std::move(path)),
        components(numbers),
        flags(what),
        range(std::move(in)),
        at(std::move(field)),
        scale(factor),
        negated(std::move(negated_field)) {}
  std::string pattern;
  int components{1};
  unsigned flags{0};
  std::function<Range(const ScenarioSpec&)> range;
  Field at;
  double scale{1.0};
  Field negated;  ///< a PID limit also sets out_min = -limit
  std::function<bool*(ScenarioSpec&)> flag;
  List list{List::kNone};
};

Range Fixed(Range r) { return r; }
std::function<Range(const ScenarioSpec&)> R(Range r) {
  return [r](const ScenarioSpec&) { return Fixed(r); };
}

/// An initial speed's range (ReadInit), a scheduled speed's (ReadEntry).
Range InitSpeed(const ScenarioSpec& s) {
  const double v0 = s.airframe.trim.speed_mps, dv = s.envelope.speed_deviation_mps;
  return {std::max(1.0, v0 - dv), v0 + dv};
}
Range EntrySpeed(const ScenarioSpec& s) {
  const double v0 = s.airframe.trim.speed_mps, dv = s.autopilot.speed_limit_mps;
  return {std::max(1.0, v0 - dv), v0 + dv};
}

double* Speed(std::optional<double>& v) {
  if (!v) v = 0.0;
  return &*v;
}

void AddInitRows(std::vector<Row>& t, const std::string& prefix, List list) {
  auto init = [list](ScenarioSpec& s, std::size_t i) -> AircraftInit& {
    return list == List::kFollowers ? s.follower_init[i] : s.leader;
  };
  const unsigned leader = list == List::kNone ? unsigned{kLeader} : 0u;
  t.push_back({prefix + ".north_m", 1, leader, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &init(s, i).pos_ned_m.x(); }});
  t.push_back({prefix + ".east_m", 1, leader, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &init(s, i).pos_ned_m.y(); }});
  t.push_back({prefix + ".altitude_m", 1, leader, R({0, 20000}),
               [=](ScenarioSpec& s, std::size_t i) { return &init(s, i).pos_ned_m.z(); }, -1.0});
  t.push_back({prefix + ".heading_deg", 1, leader, R({-360, 360}),
               [=](ScenarioSpec& s, std::size_t i) { return &init(s, i).heading_rad; }, kDegToRad});
  t.push_back({prefix + ".speed_mps", 1, leader, InitSpeed,
               [=](ScenarioSpec& s, std::size_t i) { return Speed(init(s, i).speed_mps); }});
  for (std::size_t k = t.size() - 5; k < t.size(); ++k) t[k].list = list;
}

/// A PID block's keys (ReadPid): gains in degrees wherever the input or output is an angle.
void AddPidRows(std::vector<Row>& t, const std::string& prefix,
                std::function<PidGains&(ScenarioSpec&)> pid, bool output_is_angle) {
  const double scale = output_is_angle ? kDegToRad : 1.0;
  auto gain = [&](const char* k, double PidGains::*f) {
    t.push_back({prefix + "." + k, 1, 0, R(kAny),
                 [=](ScenarioSpec& s, std::size_t) { return &(pid(s).*f); }, scale});
  };
  gain("kp", &PidGains::kp);
  gain("ki", &PidGains::ki);
  gain("kd", &PidGains::kd);
  t.push_back({prefix + ".derivative_filter_s", 1, 0, R(kPositive),
               [=](ScenarioSpec& s, std::size_t) { return &pid(s).derivative_filter_s; }});
  t.push_back({prefix + (output_is_angle ? ".limit_deg" : ".limit_mps"), 1, 0, R(kPositive),
               [=](ScenarioSpec& s, std::size_t) { return &pid(s).out_max; }, scale,
               [=](ScenarioSpec& s, std::size_t) { return &pid(s).out_min; }});
}

void AddObjectRows(std::vector<Row>& t) {
  auto zone = [](ScenarioSpec& s, std::size_t i) -> NoFlyZone& { return s.world.no_fly_zones[i]; };
  auto ob = [](ScenarioSpec& s, std::size_t i) -> Obstacle& { return s.world.obstacles[i]; };
  const std::size_t from = t.size();
  t.push_back({"world.no_fly_zones[].north_m", 1, 0, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &zone(s, i).centre_ne_m.x(); }});
  t.push_back({"world.no_fly_zones[].east_m", 1, 0, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &zone(s, i).centre_ne_m.y(); }});
  t.push_back({"world.no_fly_zones[].radius_m", 1, kRadius, R(kPositive),
               [=](ScenarioSpec& s, std::size_t i) { return &zone(s, i).radius_m; }});
  t.push_back({"world.no_fly_zones[].repulsive_radius_m", 1, kRepulsive, R(kPositive),
               [=](ScenarioSpec& s, std::size_t i) { return &zone(s, i).repulsive_radius_m; }});
  for (std::size_t k = from; k < t.size(); ++k) t[k].list = List::kZones;
  const std::size_t obstacles = t.size();
  t.push_back({"world.obstacles[].north_m", 1, 0, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &ob(s, i).centre_ned_m.x(); }});
  t.push_back({"world.obstacles[].east_m", 1, 0, R(kPositionM),
               [=](ScenarioSpec& s, std::size_t i) { return &ob(s, i).centre_ned_m.y(); }});
  t.push_back({"world.obstacles[].altitude_m", 1, 0, R({-500, 20000}),
               [=](ScenarioSpec& s, std::size_t i) { return &ob(s, i).centre_ned_m.z(); }, -1.0});
  t.push_back({"world.obstacles[].radius_m", 1, kRadius, R(kPositive),
               [=](ScenarioSpec& s, std::size_t i) { return &ob(s, i).radius_m; }});
  t.push_back({"world.obstacles[].repulsive_radius_m", 1, kRepulsive, R(kPositive),
               [=](ScenarioSpec& s, std::size_t i) { return &ob(s, i).repulsive_radius_m; }});
  t.push_back({"world.obstacles[].velocity_ned_mps", 3, 0, R({-1000, 1000}),
               [=](ScenarioSpec& s, std::size_t i) { return ob(s, i).velocity_ned_mps.data(); }});
  for (std::size_t k = obstacles; k < t.size(); ++k) t[k].list = List::kObstacles;
}

void AddScheduleRows(std::vector<Row>& t) {
  auto mc = [](ScenarioSpec& s, std::size_t i) -> ManoeuvreCommand& {
    return *s.schedule[i].manoeuvre;
  };
  const std::size_t from = t.size();
  t.push_back({"schedule[].time_s", 1, 0,
               [](const ScenarioSpec& s) {
                 return Range{0, s.duration_s};
               },
               [](ScenarioSpec& s, std::size_t i) { return &s.schedule[i].time_s; }});
  t.push_back({"schedule[].heading_deg", 1, kGiven, R({-360, 360}),
               [=](ScenarioSpec& s, std::size_t i) { return &mc(s, i).heading_rad; }, kDegToRad});
  t.push_back({"schedule[].vertical_speed_mps", 1, kGiven,
               [](const ScenarioSpec& s) {
                 const double lim = s.autopilot.altitude.out_max;
                 return Range{-lim, lim};
               },
               [=](ScenarioSpec& s, std::size_t i) { return &mc(s, i).vertical_speed_mps; }});
  t.push_back({"schedule[].altitude_m", 1, kGiven, R({0, 20000}),
               [=](ScenarioSpec& s, std::size_t i) { return &mc(s, i).altitude_m; }});
  t.push_back({"schedule[].speed_mps", 1, kGiven, EntrySpeed,
               [=](ScenarioSpec& s, std::size_t i) { return &mc(s, i).speed_mps; }});
  t.push_back({"schedule[].sideslip_deg", 1, kGiven, R({-10, 10}),
               [=](ScenarioSpec& s, std::size_t i) { return &mc(s, i).sideslip_rad; }, kDegToRad});
  for (std::size_t k = from; k < t.size(); ++k) t[k].list = List::kSchedule;
}

/// A plain number of the scenario: its field and range.
Row Plain(const std::string& pattern, Range r, std::function<double*(ScenarioSpec&)> f,
          unsigned flags = 0, double scale = 1.0) {
  return {pattern, 1, flags, R(r), [=](ScenarioSpec& s, std::size_t) { return f(s); }, scale};
}

Row Switch(const std::string& pattern, std::function<bool*(ScenarioSpec&)> f) {
  Row r{pattern, 1, kSwitch | kInApf, R({0, 1}), nullptr};
  r.flag = std::move(f);
  return r;
}

void AddApfRows(std::vector<Row>& t) {
  using S = ScenarioSpec;
  t.push_back(Plain(
      "apf.rate_hz", kPositive, [](S& s) { return &s.apf.rate_hz; }, kApfRate));
  t.push_back(Plain("apf.k_a", kPositive, [](S& s) { return &s.apf.k_a; }));
  for (const auto& [name, gains] : std::vector<std::pair<std::string, RepulsionGains ApfSpec::*>>{
           {"leader", &ApfSpec::leader},
           {"follower", &ApfSpec::follower},
           {"obstacle", &ApfSpec::obstacle},
           {"no_fly_zone", &ApfSpec::no_fly}}) {
    const auto g = gains;
    t.push_back(Plain("apf." + name + ".k_r1", kPositive, [g](S& s) { return &(s.apf.*g).k_r1; }));
    t.push_back(Plain("apf." + name + ".k_r2", kPositive, [g](S& s) { return &(s.apf.*g).k_r2; }));
  }
  t.push_back(Plain("apf.firas_min_distance_m", kPositive,
                    [](S& s) { return &s.apf.firas_min_distance_m; }));
  t.push_back(Plain(
      "apf.radius.r_min_leader_m", kPositive, [](S& s) { return &s.apf.radius.r_min_leader_m; },
      kCap));
  t.push_back(Plain(
      "apf.radius.r_min_follower_m", kPositive, [](S& s) { return &s.apf.radius.r_min_follower_m; },
      kCap));
  t.push_back({"apf.velocity.gains", 3, 0, R(kPositive),
               [](S& s, std::size_t) { return s.apf.velocity.gain.data(); }});
  t.push_back({"apf.velocity.caps_mps", 3, 0, R(kPositive),
               [](S& s, std::size_t) { return s.apf.velocity.cap_mps.data(); }});
  t.push_back(Plain("apf.velocity.avoidance_cap_scale", {1, 100},
                    [](S& s) { return &s.apf.velocity.avoidance_cap_scale; }));
  t.push_back(Switch("apf.velocity.avoidance_cap_aircraft",
                     [](S& s) { return &s.apf.velocity.avoidance_cap_aircraft; }));
  t.push_back(
      Plain("apf.latency_compensation", {0, 1}, [](S& s) { return &s.apf.latency_compensation; }));
  t.push_back(Switch("apf.latency_compensation_turn",
                     [](S& s) { return &s.apf.latency_compensation_turn; }));
  t.push_back(Switch("apf.slot_assignment", [](S& s) { return &s.apf.slot_assignment; }));
  t.push_back(
      Plain("apf.time_to_contact_s", {0, 600}, [](S& s) { return &s.apf.time_to_contact_s; }));
  const std::string p = "apf.predictive_avoidance.";
  t.push_back(Plain(p + "horizon_s", {0, 600}, [](S& s) { return &s.apf.predictive.horizon_s; }));
  t.push_back(Plain(p + "buffer_m", {0, 1000}, [](S& s) { return &s.apf.predictive.buffer_m; }));
  t.push_back(Switch(p + "aircraft", [](S& s) { return &s.apf.predictive.aircraft; }));
  t.push_back(Plain(p + "aircraft_buffer_m", {0, 1000},
                    [](S& s) { return &s.apf.predictive.aircraft_buffer_m; }));
  t.push_back(Plain(p + "cap_scale", {1, 100}, [](S& s) { return &s.apf.predictive.cap_scale; }));
  t.push_back(Switch(p + "turn", [](S& s) { return &s.apf.predictive.turn; }));
  AddPidRows(
      t, "apf.control.lateral", [](S& s) -> PidGains& { return s.apf.control.lateral; }, true);
  AddPidRows(
      t, "apf.control.forward", [](S& s) -> PidGains& { return s.apf.control.forward; }, false);
  AddPidRows(
      t, "apf.control.height", [](S& s) -> PidGains& { return s.apf.control.height; }, false);
  for (Row& r : t) {
    if (r.pattern.rfind("apf.", 0) == 0) r.flags |= kInApf;
  }
}

void AddScenarioRows(std::vector<Row>& t) {
  using S = ScenarioSpec;
  t.push_back(Plain(
      "duration_s", {0, 1e6, true, false}, [](S& s) { return &s.duration_s; }, kDuration));
  t.push_back(Plain("metrics.formation_tolerance_m", kPositive,
                    [](S& s) { return &s.metrics.formation_tolerance_m; }));
  t.push_back(Plain("metrics.formation_hold_s", kNonNegative,
                    [](S& s) { return &s.metrics.formation_hold_s; }));
  t.push_back(Plain("metrics.collision_distance_m", kNonNegative,
                    [](S& s) { return &s.metrics.collision_distance_m; }));
  t.push_back(Plain("metrics.separation_distance_m", kNonNegative,
                    [](S& s) { return &s.metrics.separation_distance_m; }));
  t.push_back(Plain("stall.time_s", kPositive, [](S& s) { return &s.stall.time_s; }));
  t.push_back(
      Plain("stall.distance_factor", kPositive, [](S& s) { return &s.stall.distance_factor; }));
  t.push_back(Plain("stall.force_ratio", kPositive, [](S& s) { return &s.stall.force_ratio; }));
  const std::string d = "disturbances.";
  t.push_back(Plain(d + "position_noise_m", kNonNegative,
                    [](S& s) { return &s.disturbances.position_noise_m; }));
  t.push_back(Plain(
      d + "latency_s", {0, 60}, [](S& s) { return &s.disturbances.latency_s; }, kLatency));
  t.push_back(Plain(d + "dropout_probability", {0, 1},
                    [](S& s) { return &s.disturbances.dropout_probability; }));
  t.push_back({d + "wind_mean_ned_mps", 3, 0, R({-100, 100}),
               [](S& s, std::size_t) { return s.disturbances.wind_mean_ned_mps.data(); }});
  t.push_back(Plain(d + "turbulence_sd_mps", {0, 30},
                    [](S& s) { return &s.disturbances.turbulence_sd_mps; }));
  t.push_back(Plain(d + "turbulence_time_s", kPositive,
                    [](S& s) { return &s.disturbances.turbulence_time_s; }));
  t.push_back({d + "turbulence_rate_hz", 1, 0,
               [](const S& s) {
                 return Range{0, 1.0 / s.dt_s, false, true};
               },
               [](S& s, std::size_t) { return &s.disturbances.turbulence_rate_hz; }});
  const std::string g = "leader_guidance.";
  t.push_back(Plain(
      g + "bank_deg", {0, 60, true, false}, [](S& s) { return &s.leader_guidance.bank_rad; }, kBank,
      kDegToRad));
  t.push_back(Plain(
      g + "turn_lead_s", {-60, 60}, [](S& s) { return &s.leader_guidance.turn_lead_s; },
      kRouteOnly));
  t.push_back(Plain(
      g + "capture_distance_m", kPositive,
      [](S& s) { return &s.leader_guidance.capture_distance_m; }, kRouteOnly));
  t.push_back(Plain(
      g + "max_intercept_deg", {0, 90, false, true},
      [](S& s) { return &s.leader_guidance.max_intercept_rad; }, kRouteOnly, kDegToRad));
  AddPidRows(
      t, "formation_pid.lateral", [](S& s) -> PidGains& { return s.formation_pid.lateral; }, true);
  AddPidRows(
      t, "formation_pid.forward", [](S& s) -> PidGains& { return s.formation_pid.forward; }, false);
  AddPidRows(
      t, "formation_pid.height", [](S& s) -> PidGains& { return s.formation_pid.height; }, false);
  t.push_back(Plain(
      "formation_pid.bank_limit_deg", {0, 80, false, true},
      [](S& s) { return &s.formation_pid.bank_limit_rad; }, 0, kDegToRad));
}

/// The key table: every number sampling sets on the typed scenario (docs/MONTECARLO.md,
/// "Sampling"), with the ranges of the parser (config.cpp).
const std::vector<Row>& Rows() {
  static const std::vector<Row> rows = [] {
    std::vector<Row> t;
    AddScenarioRows(t);
    AddInitRows(t, "leader", List::kNone);
    AddInitRows(t, "follower_initial[]", List::kFollowers);
    AddObjectRows(t);
    AddScheduleRows(t);
    AddApfRows(t);
    return t;
  }();
  return rows;
}

/// The list a path starts in, with its `[]` pattern: `schedule[3].time_s` -> schedule[].time_s.
struct Split {
  std::string pattern;
  std::size_t index{0};
  int component{-1};
};
std::optional<Split> SplitPath(const std::string& path) {
  Split out{path};
  for (const char* list :
       {"schedule", "world.obstacles", "world.no_fly_zones", "follower_initial"}) {
    const std::string head = std::string(list) + "[";
    if (path.rfind(head, 0) != 0) continue;
    const std::size_t close = path.find(']', head.size());
    if (close == std::string::npos) return std::nullopt;
    const auto r = std::from_chars(path.data() + head.size(), path.data() + close, out.index);
    if (r.ec != std::errc() || r.ptr != path.data() + close) return std::nullopt;
    out.pattern = head + path.substr(close);
    break;
  }
  // A component of a list value: `caps_mps[1]`.
  if (!out.pattern.empty() && out.pattern.back() == ']') {
    const std::size_t open = out.pattern.rfind('[');
    const std::string digits = out.pattern.substr(open + 1, out.pattern.size() - open - 2);
    if (digits.empty()) return std::nullopt;
    int c = 0;
    const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), c);
    if (r.ec != std::errc() || r.ptr != digits.data() + digits.size()) return std::nullopt;
    out.component = c;
    out.pattern.resize(open);
  }
  return out;
}

/// The node at the dotted `keys` under `n` (const lookups: nothing is added), or undefined.
YAML::Node Lookup(const YAML::Node& n, const std::string& keys) {
  YAML::Node cur = n;
  std::size_t from = 0;
  while (from <= keys.size()) {
    const std::size_t dot = std::min(keys.find('.', from), keys.size());
    const YAML::Node& at = cur;
    if (!at.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node next = at[keys.substr(from, dot - from)];
    if (!next) return YAML::Node(YAML::NodeType::Undefined);
    cur.reset(next);
    from = dot + 1;
  }
  return cur;
}

const char* ListKey(List l) {
  switch (l) {
    case List::kSchedule:
      return "schedule";
    case List::kObstacles:
      return "world.obstacles";
    case List::kZones:
      return "world.no_fly_zones";
    case List::kFollowers:
      return "follower_initial";
    case List::kNone:
      break;
  }
  return "";
}

/// The tree's facts around a key in a list entry (an obstacle's or zone's radius form); false
/// when the key is not one to set on the typed scenario there.
bool ResolveInEntry(const Row& row, const YAML::Node& entry, const std::string& leaf,
                    ScenarioKey* k) {
  if ((row.flags & kGiven) && !entry[leaf]) return false;
  if (row.flags & (kRadius | kRepulsive)) {
    k->repulsive_given = static_cast<bool>(entry["repulsive_radius_m"]);
    if (entry["tolerance_m"]) {
      if (row.flags & kRepulsive) return false;  // the parser refuses both
      try {
        Map m("", entry, "");
        k->tolerance_m = m.OptNumber("tolerance_m", kPositive);
      } catch (const ConfigError&) {
        return false;
      }
    }
  }
  return true;
}

/// The leaf key of a path (`bank_deg` of `leader_guidance.bank_deg`).
std::string Leaf(const std::string& path) { return path.substr(path.rfind('.') + 1); }

[[noreturn]] void Refuse(const std::string& file, const std::string& key, const Range& r,
                         double x) {
  throw ConfigError(file, 0, key, "expected " + r.Text() + ", got '" + NumberText(x) + "'");
}

/// A write's value against its range in the final scenario (and a switch's 0 or 1).
void CheckValue(const ScenarioSpec& s, const KeyWrite& w, const std::string& file) {
  const ScenarioKey& k = *w.key;
  const Row& row = Rows()[static_cast<std::size_t>(k.row)];
  if (row.flags & (kRouteOnly | kBank)) {
    CheckGuidanceKey(s.leader_guidance, Leaf(k.key), YAML::Node(), file);
  }
  const Range r = row.range(s);
  for (int c = 0; c < k.components; ++c) {
    const double x = w.v[static_cast<std::size_t>(c)];
    const std::string key = k.components > 1 ? k.key + "[" + std::to_string(c) + "]" : k.key;
    if (!std::isfinite(x) || !r.Contains(x)) Refuse(file, key, r, x);
    if ((row.flags & kSwitch) && x != 0.0 && x != 1.0) {
      throw ConfigError(file, 0, key, "expected true, false, 0 or 1, got '" + NumberText(x) + "'");
    }
  }
}

/// The repulsive radius of the obstacle or zone a radius write is in, as the parser derives
/// it (ReadRepulsiveRadius): radius + tolerance, the given radius, or twice the radius.
void DeriveRepulsive(ScenarioSpec& s, const KeyWrite& w, std::span<const KeyWrite> writes,
                     const std::string& file) {
  const ScenarioKey& k = *w.key;
  const List list = Rows()[static_cast<std::size_t>(k.row)].list;
  bool given = k.repulsive_given;
  for (const KeyWrite& o : writes) {
    const Row& r = Rows()[static_cast<std::size_t>(o.key->row)];
    given |= (r.flags & kRepulsive) && r.list == list && o.key->index == k.index;
  }
  double radius = 0, *r0 = nullptr;
  if (list == List::kZones) {
    radius = s.world.no_fly_zones[k.index].radius_m;
    r0 = &s.world.no_fly_zones[k.index].repulsive_radius_m;
  } else {
    radius = s.world.obstacles[k.index].radius_m;
    r0 = &s.world.obstacles[k.index].repulsive_radius_m;
  }
  if (k.tolerance_m) {
    *r0 = radius + *k.tolerance_m;
  } else if (!given) {
    *r0 = 2.0 * radius;
  }
  if (!(*r0 > radius)) {
    throw ConfigError(
        file, 0,
        std::string(ListKey(list)) + "[" + std::to_string(k.index) + "]." +
            (k.tolerance_m ? "tolerance_m" : "repulsive_radius_m"),
        "expected a repulsive radius larger than radius_m (" + Num(radius) + "), got " + Num(*r0));
  }
}

/// apf.radius.r_max_*_cap_m against a written minimum, when the tree gives the cap.
void CheckCap(const ScenarioSpec& s, const ScenarioKey& k, const std::string& file) {
  if (!k.cap_given) return;
  const bool leader = k.key == "apf.radius.r_min_leader_m";
  const RadiusLaw& l = s.apf.radius;
  const Range r{leader ? l.r_min_leader_m : l.r_min_follower_m, kInf};
  const double cap = leader ? l.r_max_leader_cap_m : l.r_max_follower_cap_m;
  if (!r.Contains(cap)) {
    Refuse(file, leader ? "apf.radius.r_max_leader_cap_m" : "apf.radius.r_max_follower_cap_m", r,
           cap);
  }
}

/// The checks across keys that the written keys touch (`touched`, of Flag).
void CheckAcross(ScenarioSpec& s, unsigned touched, bool apf_checked, bool followers_from_leader,
                 const std::string& file) {
  if (touched & kDuration) {
    if (auto e = StepsError(s)) throw ConfigError(file, 0, "duration_s", *e);
    const Range r{0, s.duration_s};
    for (std::size_t i = 0; i < s.schedule.size(); ++i) {
      if (!r.Contains(s.schedule[i].time_s)) {
        Refuse(file, "schedule[" + std::to_string(i) + "].time_s", r, s.schedule[i].time_s);
      }
    }
  }
  if ((touched & (kDuration | kApfRate)) && apf_checked) CheckApf(s.apf, s, YAML::Node(), file);
  if (touched & (kLatency | kApfRate)) {
    if (auto e = LatencyError(s)) throw ConfigError(file, 0, "disturbances.latency_s", *e);
  }
  if (touched & kLeader) {
    if (followers_from_leader) FollowersFromLeader(s);
    if (s.leader_guidance.mode == LeaderGuidanceMode::kRoute) CheckLegs(s, nullptr, file);
  }
}

bool SameKey(const ScenarioKey& a, const ScenarioKey& b) {
  return a.row == b.row && a.index == b.index && a.component == b.component;
}

}  // namespace

std::optional<ScenarioKey> ResolveScenarioKey(const YAML::Node& root, const std::string& path,
                                              int components) {
  const std::optional<Split> split = SplitPath(path);
  if (!split || !root.IsMap()) return std::nullopt;
  const std::vector<Row>& rows = Rows();
  const auto it = std::find_if(rows.begin(), rows.end(),
                               [&](const Row& r) { return r.pattern == split->pattern; });
  if (it == rows.end()) return std::nullopt;
  const Row& row = *it;
  ScenarioKey k;
  k.key = path;
  k.row = static_cast<int>(it - rows.begin());
  k.index = split->index;
  k.component = split->component;
  k.components = components;
  if (k.component >= 0 ? row.components != 3 || components != 1 || k.component > 2
                       : row.components != components) {
    return std::nullopt;
  }
  const YAML::Node apf = root["apf"];
  const bool apf_map = apf && apf.IsMap();
  if ((row.flags & kInApf) && !apf_map) return std::nullopt;
  const std::string leaf = Leaf(split->pattern);
  YAML::Node parent = root;
  if (row.list != List::kNone) {
    const YAML::Node list = Lookup(root, ListKey(row.list));
    if (!list.IsSequence() || k.index >= list.size() || !list[k.index].IsMap()) return std::nullopt;
    parent.reset(list[k.index]);
    if (!ResolveInEntry(row, parent, leaf, &k)) return std::nullopt;
  } else if (const std::size_t dot = split->pattern.rfind('.'); dot != std::string::npos) {
    parent.reset(Lookup(root, split->pattern.substr(0, dot)));
  }
  if (k.component >= 0) {
    const YAML::Node& p = parent;
    const YAML::Node v = p && p.IsMap() ? p[leaf] : YAML::Node();
    if (!v || !v.IsSequence() || v.size() != 3) return std::nullopt;
  }
  if (row.flags & kCap) {
    const YAML::Node radius = apf["radius"];
    const char* cap = leaf == "r_min_leader_m" ? "r_max_leader_cap_m" : "r_max_follower_cap_m";
    k.cap_given = radius && radius.IsMap() && static_cast<bool>(radius[cap]);
  }
  const YAML::Node law = root["formation_law"];
  k.apf_checked = static_cast<bool>(apf) || (law && law.IsScalar() && law.Scalar() == "apf");
  k.followers_from_leader = !root["follower_initial"];
  return k;
}

void SetScenarioKeys(ScenarioSpec& s, std::span<const KeyWrite> writes) {
  for (const KeyWrite& w : writes) {
    const Row& row = Rows()[static_cast<std::size_t>(w.key->row)];
    if (row.flag) {
      *row.flag(s) = w.v[0] == 1.0;
      continue;
    }
    double* at = row.at(s, w.key->index);
    if (w.key->component >= 0) {
      at[w.key->component] = w.v[0] * row.scale;
    } else {
      for (int c = 0; c < row.components; ++c) at[c] = w.v[static_cast<std::size_t>(c)] * row.scale;
    }
    if (row.negated) *row.negated(s, w.key->index) = -(w.v[0] * row.scale);
  }
}

void FinishScenarioKeys(ScenarioSpec& s, std::span<const KeyWrite> writes,
                        const std::string& file) {
  unsigned touched = 0;
  bool apf_checked = false, followers_from_leader = false;
  for (std::size_t i = 0; i < writes.size(); ++i) {
    const KeyWrite& w = writes[i];
    // The last write of a key is the value the tree would hold.
    const bool later =
        std::any_of(writes.begin() + static_cast<std::ptrdiff_t>(i) + 1, writes.end(),
                    [&](const KeyWrite& o) { return SameKey(*o.key, *w.key); });
    if (later) continue;
    CheckValue(s, w, file);
    const unsigned flags = Rows()[static_cast<std::size_t>(w.key->row)].flags;
    if (flags & kRadius) DeriveRepulsive(s, w, writes, file);
    if (flags & kRepulsive) DeriveRepulsive(s, w, writes, file);
    if (flags & kCap) CheckCap(s, *w.key, file);
    touched |= flags;
    apf_checked |= w.key->apf_checked;
    followers_from_leader |= w.key->followers_from_leader;
  }
  CheckAcross(s, touched, apf_checked, followers_from_leader, file);
}

void AppendObstacle(ScenarioSpec& s, double north_m, double east_m, double altitude_m,
                    double radius_m, double tolerance_m,
                    const std::optional<Vec3>& velocity_ned_mps, const std::string& file) {
  const std::size_t i = s.world.obstacles.size();
  const std::string key = "world.obstacles[" + std::to_string(i) + "]";
  Obstacle ob;
  ob.name = "obstacles[" + std::to_string(i) + "]";
  for (const Obstacle& o : s.world.obstacles) {
    if (o.name == ob.name) {
      throw ConfigError(
          file, 0, key + ".name",
          "'" + ob.name + "' names another obstacle or zone already; names must be unique");
    }
  }
  auto check = [&](const char* k, const Range& r, double x) {
    if (!std::isfinite(x) || !r.Contains(x)) Refuse(file, key + "." + k, r, x);
  };
  check("north_m", kPositionM, north_m);
  check("east_m", kPositionM, east_m);
  check("altitude_m", {-500, 20000}, altitude_m);
  check("radius_m", kPositive, radius_m);
  check("tolerance_m", kPositive, tolerance_m);
  ob.centre_ned_m = {north_m, east_m, -altitude_m};
  ob.radius_m = radius_m;
  ob.repulsive_radius_m = radius_m + tolerance_m;
  if (!(ob.repulsive_radius_m > radius_m)) {
    throw ConfigError(file, 0, key + ".tolerance_m",
                      "expected a repulsive radius larger than radius_m (" + Num(radius_m) +
                          "), got " + Num(ob.repulsive_radius_m));
  }
  if (velocity_ned_mps) {
    for (int c = 0; c < 3; ++c) {
      const double x = (*velocity_ned_mps)[c];
      const Range r{-1000, 1000};
      if (!std::isfinite(x) || !r.Contains(x)) {
        Refuse(file, key + ".velocity_ned_mps[" + std::to_string(c) + "]", r, x);
      }
    }
    ob.velocity_ned_mps = *velocity_ned_mps;
  }
  for (std::size_t j = 0; j < s.world.no_fly_zones.size(); ++j) {
    if (s.world.no_fly_zones[j].name == ob.name) {
      throw ConfigError(
          file, 0, "world.no_fly_zones[" + std::to_string(j) + "].name",
          "'" + ob.name + "' names another obstacle or zone already; names must be unique");
    }
  }
  s.world.obstacles.push_back(std::move(ob));
}

namespace {

/// A generated entry's time, against the run's duration; the entry's key.
ScheduleEntry GeneratedEntry(const ScenarioSpec& s, double time_s, const std::string& key,
                             const std::string& file) {
  const Range r{0, s.duration_s};
  if (!std::isfinite(time_s) || !r.Contains(time_s)) Refuse(file, key + ".time_s", r, time_s);
  ScheduleEntry e;
  e.time_s = time_s;
  e.origin = file + ":0";
  return e;
}

}  // namespace

void AppendShapeEntry(ScenarioSpec& s, double time_s, const std::string& shape,
                      const std::string& file) {
  const std::string key = "schedule[" + std::to_string(s.schedule.size()) + "]";
  ScheduleEntry e = GeneratedEntry(s, time_s, key, file);
  FormationShape f;
  if (!MakeShape(shape, s.followers, s.spacing_m, &f)) {
    std::string names;
    for (const auto& n : ShapeNames()) names += n + ", ";
    throw ConfigError(file, 0, key + ".shape",
                      "expected a shape (" + names + "custom), got '" + shape + "'");
  }
  if (s.law == FormationLaw::kApf) CheckSlotsInGrid(s.apf, f, YAML::Node(), file, key + ".shape");
  e.shape = std::move(f);
  s.schedule.push_back(std::move(e));
}

void AppendHeadingEntry(ScenarioSpec& s, double time_s, double heading_deg,
                        double vertical_speed_mps, const std::string& file) {
  const std::string key = "schedule[" + std::to_string(s.schedule.size()) + "]";
  ScheduleEntry e = GeneratedEntry(s, time_s, key, file);
  const double lim = s.autopilot.altitude.out_max;
  const Range heading{-360, 360}, vs{-lim, lim};
  if (!std::isfinite(heading_deg) || !heading.Contains(heading_deg)) {
    Refuse(file, key + ".heading_deg", heading, heading_deg);
  }
  if (!std::isfinite(vertical_speed_mps) || !vs.Contains(vertical_speed_mps)) {
    Refuse(file, key + ".vertical_speed_mps", vs, vertical_speed_mps);
  }
  ManoeuvreCommand c;
  c.mode = FlightMode::kHeadingVariableAltitude;
  c.heading_rad = Deg(heading_deg);
  c.vertical_speed_mps = vertical_speed_mps;
  e.manoeuvre = c;
  CheckNoHeadingOnRoute(s, e, file, 0, key + ".");
  s.schedule.push_back(std::move(e));
}

}  // namespace wingman
