// wingman benchmarks (Google Benchmark). Run with scripts/bench.sh; figures and the machine
// they came from are in docs/PERFORMANCE.md. Compare ratios measured in one run.

#include <benchmark/benchmark.h>

#include "lanes/aircraft_stage.h"  // lib/src: the aircraft stage is private
#include "wingman/apf.h"
#include "wingman/avoidance.h"
#include "wingman/config.h"
#include "wingman/mc/runner.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

#include <unistd.h>
#include <chrono>  // the side-by-side timing of BM_ApfUpdate3dRatio

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace wingman {
namespace {

std::string Config(const char* name) {
  return std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/" + name;
}

// One aircraft-step, exactly as Simulate does it (the aircraft stage, AircraftStage):
// autopilots, LQR inner loops, the per-step metrics (bank, load factor, saturation), the exact
// ZOH step with navigation, the wind drift and the envelope check, the inputs a run writes into
// the stage at each step and the scatter included, and the peak load factor over the aircraft
// kept as a run keeps it. `aircraft` aircraft of the PID scenario, each turning to its own
// heading while climbing at 2 m/s, stepped side by side on SIMD path `path` (0 scalar, 1 sse2,
// 2 avx2, 3 avx512). The ns_per_aircraft_step counter is the cost of one aircraft-step,
// amortised over the lanes.
void BM_AircraftStep(benchmark::State& state) {
  const auto path = static_cast<SimdPath>(state.range(0));
  const int n = static_cast<int>(state.range(1));
  if (!SimdPathSupported(path)) {
    state.SkipWithError("this CPU cannot run the path");
    return;
  }
  const ScenarioSpec s = LoadScenarioFile(Config("pid-formation.yaml"));
  const PreparedPlant plant = Prepare(s);
  std::vector<AircraftLoop> a(n);
  std::vector<AutopilotTargets> t(n);
  std::vector<AircraftStepMetrics> m(n);
  std::vector<AircraftLane> lanes(n);
  for (int i = 0; i < n; ++i) {
    a[i].x.pos_ned_m = Vec3(30.0 * i, 0, -3048);
    a[i].f = Condition(s.airframe, a[i].x);
    ManoeuvreCommand c;
    c.mode = FlightMode::kHeadingVariableAltitude;
    c.heading_rad = Deg(170 - 7 * i);
    c.vertical_speed_mps = 2;
    t[i] = ApplyCommand(s.airframe, a[i].x, HoldCurrent(s.airframe, a[i].x), c);
    lanes[i].loop = &a[i];
    lanes[i].targets = &t[i];
    lanes[i].metrics = &m[i];
    lanes[i].autopilot = &s.autopilot;
  }
  // The peak load factor over every aircraft, as a run's (AircraftLane::load_floor).
  double peak = 1;
  for (AircraftLane& l : lanes) l.load_floor = &peak;
  AircraftStage stage(s, plant, path);
  stage.Bind(lanes);
  for (auto _ : state) {
    // What a run's guidance writes at every step: the targets, the gains, the drift.
    for (int i = 0; i < n; ++i) {
      lanes[i].SetTargets(t[i], 0.0);
      lanes[i].SetAutopilot(&s.autopilot);
      lanes[i].SetDrift(Vec3::Zero());
    }
    stage.Step(true);
    const double before = peak;
    for (const AircraftStepMetrics& x : m) {
      if (x.load_factor > peak) peak = x.load_factor;
    }
    if (peak != before) {
      for (AircraftLane& l : lanes) l.SetLoadFloor(peak);
    }
    benchmark::DoNotOptimize(peak);
  }
  for (const AircraftLoop& x : a) {
    if (!x.x.lon.allFinite() || !x.x.lat.allFinite()) state.SkipWithError("non-finite state");
  }
  state.counters["ns_per_aircraft_step"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * n * 1e-9,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_AircraftStep)
    ->ArgsProduct({{0, 1, 2, 3}, {1, 5, 8, 40, 64}})
    ->ArgNames({"path", "aircraft"});

// The transcendental calls of one aircraft-step (wingman/math.h, SLEEF's `finz` functions
// on lane 0): the two sincos of the flight condition and the hypot of the load factor, on
// arguments like the step's.
void BM_AircraftStepMath(benchmark::State& state) {
  double g = 0.01, chi = 1.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(g);
    benchmark::DoNotOptimize(chi);
    double sg, cg, sc, cc;
    math::SinCos(g, &sg, &cg);
    math::SinCos(chi, &sc, &cc);
    const double h = math::Hypot(cg * cc + sc * sg, 9.8 + g);
    benchmark::DoNotOptimize(h);
    g += 1e-9;
    chi += 1e-7;
  }
}
BENCHMARK(BM_AircraftStepMath);

// The same with glibc's libm, the functions the step called before SLEEF.
void BM_AircraftStepLibm(benchmark::State& state) {
  double g = 0.01, chi = 1.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(g);
    benchmark::DoNotOptimize(chi);
    const double v = std::cos(g) * std::cos(chi) + std::sin(chi) * std::sin(g);
    const double h = std::hypot(v, 9.8 + g);
    benchmark::DoNotOptimize(h);
    g += 1e-9;
    chi += 1e-7;
  }
}
BENCHMARK(BM_AircraftStepLibm);

// A whole paper scenario, one run per iteration, with the given APF solver.
void BM_Scenario(benchmark::State& state, const char* file, int solver) {
  ScenarioSpec s = LoadScenarioFile(Config(file));
  if (solver >= 0) s.apf.solver = static_cast<GradientSolver>(solver);
  const PreparedPlant plant = Prepare(s);
  for (auto _ : state) {
    const RunResult r = Simulate(s, plant);
    benchmark::DoNotOptimize(r.metrics.min_separation.min_m);
  }
  state.counters["runs_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["x_real_time"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * s.duration_s, benchmark::Counter::kIsRate);
}
constexpr int kStencil = static_cast<int>(GradientSolver::kStencil);
constexpr int kFull = static_cast<int>(GradientSolver::kFullGrid);
constexpr int kAnalytic = static_cast<int>(GradientSolver::kAnalytic);
BENCHMARK_CAPTURE(BM_Scenario, pid, "pid-formation.yaml", -1)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Scenario, apf2d_stencil, "apf-2d-nofly.yaml", kStencil)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Scenario, apf2d_analytic, "apf-2d-nofly.yaml", kAnalytic)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Scenario, apf2d_full_grid, "apf-2d-nofly.yaml", kFull)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK_CAPTURE(BM_Scenario, apf3d_stencil, "apf-3d-moving-obstacle.yaml", kStencil)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Scenario, apf3d_analytic, "apf-3d-moving-obstacle.yaml", kAnalytic)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Scenario, apf3d_full_grid, "apf-3d-moving-obstacle.yaml", kFull)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);

// Runs side by side (SimulateBatch): a batch of `runs` runs of a paper scenario, each with its
// own random stream, per run. Against BM_Scenario (one run at a time) in the same session.
void BM_ScenarioBatch(benchmark::State& state, const char* file) {
  const int runs = static_cast<int>(state.range(0));
  const ScenarioSpec base = LoadScenarioFile(Config(file));
  std::vector<ScenarioSpec> specs(runs, base);
  std::vector<BatchRun> batch(runs);
  for (int k = 0; k < runs; ++k) {
    specs[k].random_run = k;
    batch[k].spec = &specs[k];
  }
  const PreparedPlant plant = Prepare(base);
  for (auto _ : state) {
    SimulateBatch(batch, plant);
    benchmark::DoNotOptimize(batch[0].result->metrics.min_separation.min_m);
  }
  state.counters["ms_per_run"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * runs / 1e3,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK_CAPTURE(BM_ScenarioBatch, apf2d_stencil, "apf-2d-nofly.yaml")
    ->Arg(1)
    ->Arg(2)
    ->Arg(4)
    ->Arg(8)
    ->Arg(16)
    ->ArgName("runs")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ScenarioBatch, pid, "pid-formation.yaml")
    ->Arg(1)
    ->Arg(8)
    ->ArgName("runs")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ScenarioBatch, apf3d_stencil, "apf-3d-moving-obstacle.yaml")
    ->Arg(1)
    ->Arg(8)
    ->ArgName("runs")
    ->Unit(benchmark::kMillisecond);

// The 2D no-fly scenario (stencil) on each SIMD path (0 scalar .. 3 avx512): same bits, the
// aircraft stage's speed.
void BM_ScenarioSimd(benchmark::State& state) {
  const auto path = static_cast<SimdPath>(state.range(0));
  if (!SimdPathSupported(path)) {
    state.SkipWithError("this CPU cannot run the path");
    return;
  }
  const SimdPath before = ActiveSimdPath();
  SetSimdPath(path);
  const ScenarioSpec s = LoadScenarioFile(Config("apf-2d-nofly.yaml"));
  const PreparedPlant plant = Prepare(s);
  for (auto _ : state) {
    const RunResult r = Simulate(s, plant);
    benchmark::DoNotOptimize(r.metrics.min_separation.min_m);
  }
  SetSimdPath(before);
}
BENCHMARK(BM_ScenarioSimd)->DenseRange(0, 3)->ArgName("path")->Unit(benchmark::kMillisecond);

// One APF follower update (field build + solve) against the number of followers, 3D.
void BM_ApfFollowerUpdate(benchmark::State& state, int solver) {
  const int followers = static_cast<int>(state.range(0));
  ScenarioSpec s = LoadScenarioFile(Config("apf-3d-moving-obstacle.yaml"));
  s.followers = followers;
  s.apf.solver = static_cast<GradientSolver>(solver);
  FormationShape shape;
  MakeShape("line_astern", followers, 30, &shape);
  std::vector<Kinematics> k(followers + 1);
  for (int i = 0; i <= followers; ++i) {
    k[i].pos_ned_m = Vec3(-30.0 * i, 3.0 * (i % 3), -3048);
    k[i].speed_mps = 82.3;
  }
  int i = 1;
  for (auto _ : state) {
    const Field f = BuildFollowerField(s, k, i, 10.0, shape);
    const ApfCommand c = SolveApf(f, s.apf.grid, s.apf.solver, s.apf.velocity,
                                  k[i].pos_ned_m + Vec3(1.3, -0.7, 0.4), 0.0);
    benchmark::DoNotOptimize(c);
    i = i % followers + 1;
  }
  state.SetComplexityN(followers);
}
BENCHMARK_CAPTURE(BM_ApfFollowerUpdate, stencil, kStencil)
    ->RangeMultiplier(2)
    ->Range(4, 64)
    ->Complexity(benchmark::oN);
BENCHMARK_CAPTURE(BM_ApfFollowerUpdate, analytic, kAnalytic)
    ->RangeMultiplier(2)
    ->Range(4, 64)
    ->Complexity(benchmark::oN);

// The same update with predictive avoidance on (apf.predictive_avoidance, horizon 8 s, the
// leader and the other followers as threats too): the scenario's intruder ahead and
// receding, the formation flying together, so that the variant tests every threat and acts
// only where a follower's command closes on a neighbour (a campaign's usual tick). The difference
// from BM_ApfFollowerUpdate/stencil is its cost per follower update (one an APF period, 100 steps).
void BM_ApfFollowerUpdatePredictive(benchmark::State& state) {
  const int followers = static_cast<int>(state.range(0));
  ScenarioSpec s = LoadScenarioFile(Config("apf-3d-moving-obstacle.yaml"));
  s.followers = followers;
  s.apf.predictive.horizon_s = 8;
  s.apf.predictive.aircraft = true;
  FormationShape shape;
  MakeShape("line_astern", followers, 30, &shape);
  std::vector<Kinematics> k(followers + 1);
  for (int i = 0; i <= followers; ++i) {
    k[i].pos_ned_m = Vec3(-30.0 * i, 3.0 * (i % 3), -3048);
    k[i].vel_ned_mps = Vec3(82.3, 0, 0);
    k[i].speed_mps = 82.3;
  }
  const double t = 10.0;
  std::vector<Threat> threats;
  VelocityScratch scratch;
  int i = 1;
  long acted = 0;
  for (auto _ : state) {
    const Field f = BuildFollowerField(s, k, i, t, shape);
    ApfCommand c = SolveApf(f, s.apf.grid, s.apf.solver, s.apf.velocity,
                            k[i].pos_ned_m + Vec3(1.3, -0.7, 0.4), 0.0);
    // What the simulator's link tick gives it (Flight::Avoid).
    threats.clear();
    for (const Obstacle& o : s.world.obstacles) {
      threats.push_back({CentreAt(o, t), o.velocity_ned_mps, o.radius_m, 10.0, 1.0});
    }
    for (int j = 0; j <= followers; ++j) {
      if (j != i) {
        threats.push_back({k[j].pos_ned_m, k[j].vel_ned_mps, 5.0, 10.0, j > 0 ? 0.5 : 1.0});
      }
    }
    acted +=
        AvoidPredicted(s.apf.predictive, s.apf.velocity, false, 1.0, s.apf.grid.half_extent_xy_m,
                       {k[i].pos_ned_m, k[i].vel_ned_mps, k[i].psi_rad}, k[0].vel_ned_mps, threats,
                       &c, &scratch)
            .acted;
    benchmark::DoNotOptimize(c);
    i = i % followers + 1;
  }
  state.counters["acted"] = static_cast<double>(acted);
  state.SetComplexityN(followers);
}
BENCHMARK(BM_ApfFollowerUpdatePredictive)
    ->RangeMultiplier(2)
    ->Range(4, 64)
    ->Complexity(benchmark::oN);

// AvoidPredicted alone, one follower of the paper's wall against the leader, three followers
// and an intruder of radius 30 m 100 m behind it: closing at 10 m/s on its track (`conflict`:
// ORCA's half-spaces and the velocity-space solver run) or passing 200 m abeam (the conflict
// test only); `turn`: the formation turning right at 4 deg/s and the turn predicted
// (TurnedTrack for every threat, and the solver's second pass when it acts), the intruder in
// conflict placed where the follower's arc meets it 5 s on (44 m behind, 74 m to its right).
void BM_PredictiveAvoidance(benchmark::State& state, bool conflict, bool turn) {
  PredictiveAvoidanceSpec p;
  p.horizon_s = 8;
  p.aircraft = true;
  p.turn = turn;
  const VelocityCommandGains v;
  const Vec3 vel(82.3, 0, 0);
  const FollowerState self{{0, 50, -3048}, vel, 0.0, 4 * kDegToRad};
  std::vector<Threat> threats = {
      {conflict ? (turn ? Vec3(-43.7, 123.8, -3048) : Vec3(-100, 50, -3048))
                : Vec3(-100, 250, -3048),
       {92.3, 0, 0},
       30,
       20,
       1.0,
       false},
      {{0, 0, -3048}, vel, 5, 10, 1.0, true},
      {{0, 100, -3048}, vel, 5, 10, 0.5, true},
      {{0, -50, -3048}, vel, 5, 10, 0.5, true},
      {{0, -100, -3048}, vel, 5, 10, 0.5, true}};
  ApfCommand apf;
  apf.forward_mps = 1.0;
  apf.lateral_mps = -0.5;
  apf.up_mps = 0.2;
  VelocityScratch scratch;
  bool acted = false;
  for (auto _ : state) {
    ApfCommand c = apf;
    acted = AvoidPredicted(p, v, false, 1.0, 160, self, vel, threats, &c, &scratch).acted;
    benchmark::DoNotOptimize(c);
  }
  state.counters["acted"] = acted ? 1 : 0;
}
BENCHMARK_CAPTURE(BM_PredictiveAvoidance, conflict, true, false);
BENCHMARK_CAPTURE(BM_PredictiveAvoidance, clear, false, false);
BENCHMARK_CAPTURE(BM_PredictiveAvoidance, conflict_turn, true, true);
BENCHMARK_CAPTURE(BM_PredictiveAvoidance, clear_turn, false, true);

// The full-grid evaluation of one follower's field against spacing (a +-100 m cube), with
// the parts (what `wingman field` writes) or the totals only (what the full-grid solver uses).
void BM_FullGridField(benchmark::State& state, bool with_parts) {
  const double spacing = static_cast<double>(state.range(0));
  ScenarioSpec s = LoadScenarioFile(Config("apf-3d-moving-obstacle.yaml"));
  FormationShape shape;
  MakeShape("wall", 4, 50, &shape);
  std::vector<Kinematics> k(5);
  for (int i = 0; i <= 4; ++i) k[i].pos_ned_m = Vec3(0, 50.0 * i - 100, -3048);
  const Field f = BuildFollowerField(s, k, 1, 0.0, shape);
  const GridSpec g{false, 100, 100, spacing};
  for (auto _ : state) {
    benchmark::DoNotOptimize(EvaluateFullField(f, g, with_parts).total.data());
  }
  const double points = static_cast<double>(SizeOf(g).Count());
  state.SetComplexityN(SizeOf(g).Count());
  state.counters["points"] = points;
  state.counters["time_per_point"] = benchmark::Counter(
      points, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK_CAPTURE(BM_FullGridField, parts, true)
    ->Arg(16)
    ->Arg(8)
    ->Arg(4)
    ->Unit(benchmark::kMillisecond)
    ->Complexity(benchmark::oN);
BENCHMARK_CAPTURE(BM_FullGridField, totals, false)
    ->Arg(16)
    ->Arg(8)
    ->Arg(4)
    ->Unit(benchmark::kMillisecond)
    ->Complexity(benchmark::oN);

// One follower update (field build + SolveApf) on the paper's 3D scenario: its grid (+-160 m
// by +-160 m by +-100 m at 4 m, 81 x 81 x 51 points) and F1's field at t = 25 s, when the
// obstacle passes between F1 and F2 and all five repulsors are inside the grid. The
// whole-scenario benchmarks hide this ratio behind the aircraft dynamics.
struct Apf3dInstant {
  ScenarioSpec s;
  std::vector<Kinematics> k;
  FormationShape shape;
  double t_s{25.0};
};
const Apf3dInstant& Apf3dAt25s() {
  static const Apf3dInstant in = [] {
    Apf3dInstant r;
    r.s = LoadScenarioFile(Config("apf-3d-moving-obstacle.yaml"));
    SimOptions o;
    o.trace_every = 1;
    o.probe = FieldProbe{r.t_s, 1, [](double, const Field&, const ApfCommand&, const Vec3&) {}};
    std::vector<TraceSample> last;
    (void)Simulate(r.s, Prepare(r.s), o,
                   [&](double, const std::vector<TraceSample>& a) { last = a; });
    for (const TraceSample& a : last) {
      r.k.push_back({a.pos_ned_m, Vec3::Zero(), a.speed_mps, a.psi_rad, a.theta_rad, a.phi_rad});
    }
    MakeShape("arrow", r.s.followers, r.s.spacing_m, &r.shape);  // the shape from t = 25 s
    return r;
  }();
  return in;
}
double ApfUpdate3d(GradientSolver solver) {
  const Apf3dInstant& in = Apf3dAt25s();
  const Field f = BuildFollowerField(in.s, in.k, 1, in.t_s, in.shape);
  const ApfCommand c =
      SolveApf(f, in.s.apf.grid, solver, in.s.apf.velocity, in.k[1].pos_ned_m, in.k[1].psi_rad);
  return c.direction_follower.x();
}
void BM_ApfUpdate3d(benchmark::State& state, int solver) {
  const Apf3dInstant& in = Apf3dAt25s();
  for (auto _ : state) benchmark::DoNotOptimize(ApfUpdate3d(static_cast<GradientSolver>(solver)));
  state.counters["points"] = static_cast<double>(SizeOf(in.s.apf.grid).Count());
  state.counters["repulsors"] =
      static_cast<double>(BuildFollowerField(in.s, in.k, 1, in.t_s, in.shape).repulsors.size());
}
BENCHMARK_CAPTURE(BM_ApfUpdate3d, stencil, kStencil);
BENCHMARK_CAPTURE(BM_ApfUpdate3d, analytic, kAnalytic);
BENCHMARK_CAPTURE(BM_ApfUpdate3d, full_grid, kFull)->Unit(benchmark::kMillisecond);
// The same updates timed side by side in each iteration (one full-grid, 1000 stencil), so that
// the ratio is printed: full_over_stencil is the stencil's speed-up per follower update.
void BM_ApfUpdate3dRatio(benchmark::State& state) {
  using Clock = std::chrono::steady_clock;
  std::chrono::duration<double> full{0}, stencil{0};
  long updates = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    benchmark::DoNotOptimize(ApfUpdate3d(GradientSolver::kFullGrid));
    const auto t1 = Clock::now();
    for (int i = 0; i < 1000; ++i) benchmark::DoNotOptimize(ApfUpdate3d(GradientSolver::kStencil));
    const auto t2 = Clock::now();
    full += t1 - t0;
    stencil += t2 - t1;
    ++updates;
  }
  state.counters["full_grid_ms"] = 1e3 * full.count() / static_cast<double>(updates);
  state.counters["stencil_us"] = 1e6 * stencil.count() / (1000.0 * static_cast<double>(updates));
  state.counters["full_over_stencil"] = 1000.0 * full.count() / stencil.count();
}
BENCHMARK(BM_ApfUpdate3dRatio)->Unit(benchmark::kMillisecond);

// The CI smoke campaign at 1 and 2 threads: runs per second and, from the two, the parallel
// efficiency (runs/s at 2 threads / (2 x runs/s at 1 thread)). Each iteration writes a new store.
void BM_CampaignThroughput(benchmark::State& state) {
  const mc::CampaignSpec c =
      mc::LoadCampaign(std::string(WINGMAN_SOURCE_DIR) + "/configs/campaigns/ci-smoke.yaml");
  long runs = 0;
  int k = 0;
  for (auto _ : state) {
    const std::string out = "/tmp/wingman_bench_campaign_" + std::to_string(::getpid()) + "_" +
                            std::to_string(k++) + ".db";
    mc::RunnerOptions o;
    o.out_path = out;
    o.threads = static_cast<int>(state.range(0));
    o.progress = false;
    runs += mc::RunCampaign(c, o).executed;
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((out + suffix).c_str());
  }
  state.counters["runs_per_s"] =
      benchmark::Counter(static_cast<double>(runs), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CampaignThroughput)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

// Per-run setup: sampling a run of a shipped campaign (draws, setters, validation), the runs
// in turn on one thread, as a runner's thread samples them.
void BM_SampleRun(benchmark::State& state, const char* campaign) {
  const mc::CampaignSpec c =
      mc::LoadCampaign(std::string(WINGMAN_SOURCE_DIR) + "/configs/campaigns/" + campaign);
  const mc::LatinHypercube lhs = mc::MakeLatinHypercube(c);
  long run = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(mc::SampleRun(c, lhs, run).scenario.duration_s);
    run = (run + 1) % c.runs;
  }
}
BENCHMARK_CAPTURE(BM_SampleRun, ci_smoke, "ci-smoke.yaml")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SampleRun, apf2d_10k, "apf-2d-nofly-10k.yaml")->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SampleRun, apf3d_10k, "apf-3d-moving-obstacle-10k.yaml")
    ->Unit(benchmark::kMicrosecond);

// The store on its own: rows per second through the writer thread (batched transactions).
void BM_StoreRowsPerSecond(benchmark::State& state) {
  mc::RunRecord r;
  r.status = "ok";
  r.dispersed_json = R"({"apf.k_a":1.0312,"schedule[1].time_s":40.7})";
  r.metrics.fill(1.5);
  long rows = 0;
  int k = 0;
  for (auto _ : state) {
    const std::string out = "/tmp/wingman_bench_store_" + std::to_string(::getpid()) + "_" +
                            std::to_string(k++) + ".db";
    {
      mc::Store store = mc::Store::Create(out, {{"format", "wingman-campaign 1"}});
      mc::StoreWriter w(store);
      for (long i = 0; i < state.range(0); ++i) {
        r.run_id = i;
        w.Push(r);
      }
      w.Close();
      rows += w.written();
    }
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((out + suffix).c_str());
  }
  state.counters["rows_per_s"] =
      benchmark::Counter(static_cast<double>(rows), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_StoreRowsPerSecond)->Arg(20000)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace wingman

BENCHMARK_MAIN();
