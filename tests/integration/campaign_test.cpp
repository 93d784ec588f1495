// Campaigns: sampling as a pure function of the run id, the typed route equal to the tree
// route, and the located errors of malformed campaigns.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "campaign_runs.h"
#include "wingman/config.h"
#include "wingman/mc/campaign.h"

namespace wingman::mc {
namespace {

TEST(Campaign, SamplingIsAPureFunctionOfTheRunId) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const LatinHypercube lhs = MakeLatinHypercube(c);
  const SampledRun a = SampleRun(c, lhs, 5), b = SampleRun(c, lhs, 5), d = SampleRun(c, lhs, 6);
  EXPECT_EQ(a.dispersed_json, b.dispersed_json);
  EXPECT_NE(a.dispersed_json, d.dispersed_json);
  EXPECT_EQ(a.scenario.random_run, 5u);
  // Latin hypercube: each continuous dimension has exactly one run per stratum.
  for (const auto& strata : lhs.strata) {
    std::vector<int> seen(static_cast<std::size_t>(c.runs), 0);
    for (std::uint32_t s : strata) ++seen[s];
    for (int k : seen) EXPECT_EQ(k, 1);
  }
  // Uniform dispersion within bounds, integer one integral, truncated normal within bounds.
  for (long run = 0; run < c.runs; ++run) {
    const ScenarioSpec s = SampleRun(c, lhs, run).scenario;
    EXPECT_GE(s.schedule.front().time_s, 3.0);
    EXPECT_LE(s.schedule.front().time_s, 8.0);
    EXPECT_EQ(s.spacing_m, std::floor(s.spacing_m));
    EXPECT_GE(s.leader.pos_ned_m.x(), -60.0);
    EXPECT_LE(s.leader.pos_ned_m.x(), 60.0);
    EXPECT_GT(s.disturbances.position_noise_m, 0.0);
  }
}

/// Every number of a scenario that sampling may set or derive, in hex: two scenarios with the
/// same text fly the same bits.
std::string Fingerprint(const ScenarioSpec& s) {
  std::ostringstream o;
  o << std::hexfloat;
  auto v3 = [&](const Vec3& v) { o << v.x() << ' ' << v.y() << ' ' << v.z() << ' '; };
  auto pid = [&](const PidGains& g) {
    o << g.kp << ' ' << g.ki << ' ' << g.kd << ' ' << g.derivative_filter_s << ' ' << g.out_min
      << ' ' << g.out_max << ' ';
  };
  auto shape = [&](const FormationShape& f) {
    o << f.name << ' ';
    for (const Vec3& v : f.slots) v3(v);
  };
  auto init = [&](const AircraftInit& a) {
    v3(a.pos_ned_m);
    o << a.heading_rad << ' ' << a.speed_mps.value_or(-1) << '\n';
  };
  o << s.name << ' ' << s.duration_s << ' ' << s.dt_s << ' ' << s.followers << ' ' << s.spacing_m
    << ' ' << static_cast<int>(s.law) << ' ' << static_cast<int>(s.follower_mode) << '\n';
  const ApfSpec& a = s.apf;
  o << a.planar << a.body_frame << static_cast<int>(a.solver) << ' ' << a.rate_hz << ' ' << a.k_a
    << ' ';
  for (const RepulsionGains& g : {a.leader, a.follower, a.obstacle, a.no_fly}) {
    o << g.k_r1 << ' ' << g.k_r2 << ' ';
  }
  o << a.firas_min_distance_m << ' ' << a.radius.r_min_leader_m << ' ' << a.radius.r_min_follower_m
    << ' ' << a.radius.r_max_leader_cap_m << ' ' << a.radius.r_max_follower_cap_m << ' ';
  v3(a.velocity.gain);
  v3(a.velocity.cap_mps);
  o << a.velocity.avoidance_cap_scale << a.velocity.avoidance_cap_aircraft << ' '
    << a.latency_compensation << a.latency_compensation_turn << a.slot_assignment << ' '
    << a.time_to_contact_s << ' ' << a.predictive.horizon_s << ' ' << a.predictive.buffer_m
    << a.predictive.aircraft << ' ' << a.predictive.aircraft_buffer_m << ' '
    << a.predictive.cap_scale << '\n';
  for (const PidGains& g :
       {a.control.lateral, a.control.forward, a.control.height, s.formation_pid.lateral,
        s.formation_pid.forward, s.formation_pid.height}) {
    pid(g);
  }
  o << s.formation_pid.bank_limit_rad << '\n';
  for (const Obstacle& ob : s.world.obstacles) {
    v3(ob.centre_ned_m);
    v3(ob.velocity_ned_mps);
    o << ob.radius_m << ' ' << ob.repulsive_radius_m << ' ' << ob.name << '\n';
  }
  for (const NoFlyZone& z : s.world.no_fly_zones) {
    o << z.centre_ne_m.x() << ' ' << z.centre_ne_m.y() << ' ' << z.radius_m << ' '
      << z.repulsive_radius_m << ' ' << z.floor_m << ' ' << z.ceiling_m << ' ' << z.name << '\n';
  }
  shape(s.initial_shape);
  init(s.leader);
  for (const AircraftInit& f : s.follower_init) init(f);
  const LeaderGuidance& lg = s.leader_guidance;
  o << static_cast<int>(lg.mode) << ' ' << lg.bank_rad << ' ' << lg.turn_lead_s << ' '
    << lg.capture_distance_m << ' ' << lg.max_intercept_rad << ' ';
  for (const Vec2& w : lg.waypoints_ne_m) o << w.x() << ' ' << w.y() << ' ';
  o << '\n';
  for (const ScheduleEntry& e : s.schedule) {
    o << e.time_s << ' ';
    if (e.manoeuvre) {
      const ManoeuvreCommand& m = *e.manoeuvre;
      o << static_cast<int>(m.mode) << ' ' << m.altitude_m << ' ' << m.vertical_speed_mps << ' '
        << m.heading_rad << ' ' << static_cast<int>(m.turn) << ' ' << m.sideslip_rad << ' '
        << m.speed_mps << ' ';
    }
    if (e.shape) shape(*e.shape);
    if (e.follower_mode) o << static_cast<int>(*e.follower_mode);
    if (e.obstacle) v3(e.obstacle->centre_ned_m);
    o << '\n';
  }
  const MetricsOptions& m = s.metrics;
  const Disturbances& d = s.disturbances;
  o << m.formation_tolerance_m << ' ' << m.formation_hold_s << ' ' << m.collision_distance_m << ' '
    << m.separation_distance_m << ' ' << d.position_noise_m << ' ' << d.latency_s << ' '
    << d.dropout_probability << ' ';
  v3(d.wind_mean_ned_mps);
  o << d.turbulence_sd_mps << ' ' << d.turbulence_time_s << ' ' << d.turbulence_rate_hz << ' '
    << s.stall.enabled << s.stall.time_s << ' ' << s.stall.distance_factor << ' '
    << s.stall.force_ratio << ' ' << s.random_seed << ' ' << s.random_run << '\n';
  return o.str();
}

/// Each run of `c` (with a call's `overrides`) sampled on the typed route, against the same
/// run's scenario file (SampledScenarioYaml, the tree route) parsed.
void ExpectTypedEqualsTree(const CampaignSpec& c, long runs,
                           const std::vector<Override>& overrides = {}) {
  const LatinHypercube lhs = MakeLatinHypercube(c);
  for (long run = 0; run < runs; ++run) {
    SCOPED_TRACE(c.name + " run " + std::to_string(run));
    const SampledRun typed = SampleRun(c, lhs, run, overrides);
    EXPECT_TRUE(typed.typed);
    const std::string yaml = SampledScenarioYaml(c, lhs, run, overrides, {});
    EXPECT_EQ(Fingerprint(typed.scenario), Fingerprint(ParseScenario(yaml, "sampled.yaml")));
  }
}

// A run's numbers set on the typed scenario equal the run's writes into the scenario tree,
// parsed: numbers, a list, a choice (a whole subtree), overrides (the campaign's and the
// call's, a text among them), keys the scenario lacks, followers started from a dispersed
// leader, generated entries, and the shipped campaigns.
TEST(Campaign, TypedRunsEqualTheTreeRoute) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  const std::string text =
      "scenario: mc-scenario.yaml\nruns: 12\nseed: 3\nsampling: latin_hypercube\n"
      "dispersions:\n"
      "  - {path: \"schedule[0].time_s\", dist: uniform, min: 3, max: 8}\n"
      "  - {path: \"schedule[1].heading_deg\", dist: normal, mean: -30, sd: 10}\n"
      "  - {path: \"apf.k_a\", dist: log_uniform, min: 0.7, max: 1.4}\n"
      "  - {path: \"schedule[0].shape\", dist: choice, values: [vic, box, echelon_left]}\n"
      "  - {path: \"disturbances.wind_mean_ned_mps\", dist: normal, mean: [0, 1, 0],\n"
      "     sd: [2, 2, 0.1]}\n"
      "  - {path: \"leader.east_m\", dist: normal, mean: 0, sd: 5}\n"
      "  - {path: \"apf.velocity.caps_mps\", dist: uniform, min: [4, 5, 2], max: [6, 7, 4]}\n"
      "  - {path: \"apf.control.lateral.limit_deg\", dist: uniform, min: 10, max: 20}\n"
      "overrides: {\"leader.heading_deg\": 4, \"apf.rate_hz\": 2, duration_s: 40}\n";
  std::ofstream(dir + "/typed.yaml") << text;
  const CampaignSpec c = LoadCampaign(dir + "/typed.yaml");
  ExpectTypedEqualsTree(c, c.runs);
  std::vector<Override> call(2);  // the call's: a number over a draw, a text over a choice
  call[0].path = "leader.east_m";
  call[0].value = 7;
  call[1].path = "schedule[0].shape";
  call[1].text = "box";
  ExpectTypedEqualsTree(c, c.runs, call);
  EXPECT_EQ(SampleRun(c, MakeLatinHypercube(c), 3, call).scenario.leader.pos_ned_m.y(), 7);
  std::ofstream(dir + "/generated.yaml")
      << text << "generators:\n  manoeuvres: {count: [1, 2], time_s: [18, 25], "
      << "heading_change_deg: [-20, 20]}\n  shapes: {count: [0, 1], time_s: [20, 30], "
      << "names: [box, vic]}\n";
  ExpectTypedEqualsTree(LoadCampaign(dir + "/generated.yaml"), 12);
  for (const char* shipped : {"ci-smoke.yaml", "apf-2d-nofly-10k.yaml",
                              "apf-3d-moving-obstacle-10k.yaml", "pid-formation-1k.yaml"}) {
    ExpectTypedEqualsTree(
        LoadCampaign(std::string(WINGMAN_SOURCE_DIR) + "/configs/campaigns/" + shipped), 40);
  }
  // The tuning job's kind of candidate: a list's component, a zone's repulsive radius, gains.
  std::vector<Override> gains(4);
  for (std::size_t i = 0; i < gains.size(); ++i) {
    gains[i].path = std::vector<std::string>{
        "apf.velocity.caps_mps[1]", "world.no_fly_zones[0].repulsive_radius_m",
        "apf.control.lateral.kp", "apf.radius.r_min_follower_m"}[i];
    gains[i].value = std::vector<double>{3.6102108300092075, 2745.741670059137, 3.87, 24.9}[i];
  }
  ExpectTypedEqualsTree(
      LoadCampaign(std::string(WINGMAN_SOURCE_DIR) + "/configs/campaigns/apf-2d-nofly-10k.yaml"),
      20, gains);
  // A key whose value changes how others are read takes the tree route.
  std::string spacing = text;
  spacing.replace(spacing.find("overrides:"), 0,
                  "  - {path: spacing_m, dist: uniform_int, min: 40, max: 60}\n");
  std::ofstream(dir + "/spacing.yaml") << spacing;
  const CampaignSpec sp = LoadCampaign(dir + "/spacing.yaml");
  const SampledRun r = SampleRun(sp, MakeLatinHypercube(sp), 1);
  EXPECT_FALSE(r.typed);
  EXPECT_EQ(Fingerprint(r.scenario),
            Fingerprint(ParseScenario(SampledScenarioYaml(sp, MakeLatinHypercube(sp), 1, {}, {}),
                                      "sampled.yaml")));
}

TEST(Campaign, MalformedCampaignsAreLocatedErrors) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  auto expect = [&](const std::string& body, const std::string& key, const std::string& frag) {
    const std::string p = dir + "/bad-campaign.yaml";
    std::ofstream(p) << "scenario: mc-scenario.yaml\nruns: 10\nseed: 1\n" << body;
    try {
      (void)LoadCampaign(p);
      ADD_FAILURE() << "accepted: " << body;
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_NE(std::string(e.what()).find(frag), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad-campaign.yaml"), std::string::npos) << e.what();
    }
  };
  expect("runz: 3\n", "runz", "unknown key");
  expect("dispersions:\n  - {path: apf.k_a, dist: gamma, min: 1, max: 2}\n", "dispersions[0].dist",
         "expected one of uniform");
  expect("dispersions:\n  - {path: apf.k_a, dist: uniform, min: 2, max: 1}\n", "dispersions[0].max",
         "min <= max");
  expect("dispersions:\n  - {path: \"schedule[9].time_s\", dist: uniform, min: 1, max: 2}\n",
         "dispersions[0].path", "no entry [9]");
  expect("dispersions:\n  - {path: spacing_m, dist: uniform, min: -50, max: -40}\n",
         "dispersions[0].path", "spacing_m: expected a number in (0, 100000]");
  expect("sampling: sobol\n", "sampling", "random, latin_hypercube");
  expect("requirements:\n  - {metric: collision, stat: probability}\n", "requirements[0].max",
         "give min, max or both");
  // Selectors that match nothing are errors, not passes.
  auto req = [](const std::string& r) {
    return "requirements:\n  - {" + r + ", stat: probability_upper95, max: 0.01}\n";
  };
  expect(req("metric: collision, pair: F1-F9"), "requirements[0].pair", "F1 ... F3");
  expect(req("metric: collision, who: F5"), "requirements[0].who", "F1 ... F3");
  expect(req("metric: stalled, who: leader"), "requirements[0].who", "never stalls");
  expect(req("metric: nfz_incursion, who: followers"), "requirements[0].metric", "no no-fly zone");
  expect(req("metric: obstacle_contact"), "requirements[0].metric", "no obstacle");
  expect(req("metric: collision, phase: avoidance"), "requirements[0].phase", "nothing to avoid");
  expect(req("metric: collision, phase: landing"), "requirements[0].phase", "join_up");
  expect(req("metric: collision, while: leader_inside"), "requirements[0].while", "no-fly zones");
  expect(req("metric: collision, while: avoiding"), "requirements[0].while",
         "formation_unreached only");
  expect(req("metric: collision, object: x"), "requirements[0].object", "only nfz_incursion");
  expect(req("metric: min_separation_m, who: leader"), "requirements[0].metric",
         "not an event class");
}

}  // namespace
}  // namespace wingman::mc
