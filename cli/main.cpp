// wingman: the command-line front end. Exit status: 0 success, 1 the run ended with a non-ok
// status (or an airframe misses Level 1 with --strict), 2 bad input (nothing ran).
//
// The same source builds the front program `wingman` and its helpers (programs.h): each
// parses the whole command line, runs the commands its libraries serve and hands the others
// to the helper that runs them. WINGMAN_CLI_MC, _MPI, _TUNE, _LIVE and _ANALYSIS (0 or 1) say
// which parts this program holds; the core commands are in every one.

#include <sys/statvfs.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "estimate_command.h"
#include "falsify_command.h"
#include "json_out.h"
#include "live.h"
#include "mc_commands.h"
#include "programs.h"
#include "sensitivity_command.h"
#include "tune_command.h"
#include "wingman/config.h"
#include "wingman/handling.h"
#include "wingman/sim.h"
#include "wingman/simd.h"

namespace {

using wingman::ConfigError;

constexpr int kExitRunFailed = 1;
constexpr int kExitBadInput = 2;
/// Output that could not be written (docs/MONTECARLO.md, the store's exit status).
constexpr int kExitStoreFault = 4;

int RunSim(const std::string& config, const std::string& trace_path, int trace_every, bool json,
           const std::string& commands, const std::string& guidance) {
  wingman::ScenarioSpec spec = wingman::LoadScenarioFile(config);
  if (!guidance.empty()) {
    if (spec.law != wingman::FormationLaw::kApf) {
      std::cerr << config << ": --guidance applies to formation_law: apf scenarios only\n";
      return kExitBadInput;
    }
    spec.apf.solver = guidance == "stencil"     ? wingman::GradientSolver::kStencil
                      : guidance == "full_grid" ? wingman::GradientSolver::kFullGrid
                                                : wingman::GradientSolver::kAnalytic;
  }
  const wingman::PreparedPlant plant = wingman::Prepare(spec);
  std::ofstream trace_file;
  wingman::TraceSink sink;
  if (!trace_path.empty()) {
    trace_file.open(trace_path, std::ios::trunc);
    if (!trace_file) {
      std::cerr << "wingman sim: cannot write the trace file " << trace_path << "\n";
      return kExitBadInput;
    }
    sink = wingman::TraceCsvWriter(trace_file, spec.followers + 1);
  }
  wingman::CommandSource source;
  int line_no = 0;
  std::ifstream commands_file;
  std::istream* commands_in = &std::cin;
  const std::string commands_name = commands == "-" ? "stdin" : commands;
  if (!commands.empty() && commands != "-") {
    commands_file.open(commands);
    if (!commands_file) {
      std::cerr << commands << ": cannot open the commands file\n";
      return kExitBadInput;
    }
    commands_in = &commands_file;
  }
  if (!commands.empty()) {
    // The joystick analogue: one command per line, a YAML flow mapping with a time_s. Read
    // when the simulator needs the next one, so a pipe can feed it while the run goes on.
    source = [&]() -> std::optional<wingman::ScheduleEntry> {
      std::string line;
      while (std::getline(*commands_in, line)) {
        ++line_no;
        const auto first = line.find_first_not_of(" \t\r");
        if (first == std::string::npos || line[first] == '#') continue;
        return wingman::ParseCommand(spec, line, commands_name, line_no);
      }
      return std::nullopt;
    };
  }
  wingman::SimOptions opt;
  opt.trace_every = trace_every;
  const auto t0 = std::chrono::steady_clock::now();
  const wingman::RunResult r = wingman::Simulate(spec, plant, opt, sink, source);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (trace_file.is_open()) {
    trace_file.close();
    if (!trace_file) {
      std::cerr << "wingman sim: writing the trace file " << trace_path
                << " failed (a full disk?); the trace is cut\n";
      return kExitStoreFault;
    }
  }
  if (json) {
    std::cout << wingman::cli::ToJson(spec, r).dump(2, ' ', false,
                                                    nlohmann::json::error_handler_t::replace)
              << "\n";
  } else {
    wingman::cli::PrintText(std::cout, spec, r, wall);
    if (!trace_path.empty()) std::cout << "trace           " << trace_path << "\n";
  }
  return r.status == wingman::RunStatus::kOk ? 0 : kExitRunFailed;
}

int RunAirframe(const std::string& config, bool json, const std::string& cls_name, bool strict) {
  wingman::ScenarioSpec spec;
  if (!config.empty()) spec = wingman::LoadScenarioFile(config);
  const wingman::InnerLoopGains gains = wingman::DesignInnerLoops(spec.airframe, spec.weights);
  const wingman::AircraftClass cls = cls_name == "I"     ? wingman::AircraftClass::kI
                                     : cls_name == "II"  ? wingman::AircraftClass::kII
                                     : cls_name == "III" ? wingman::AircraftClass::kIII
                                                         : wingman::AircraftClass::kIV;
  const wingman::ModalAnalysis a = wingman::AnalyseModes(spec.airframe, gains, cls);
  if (json) {
    std::cout << wingman::cli::ToJson(spec.airframe, gains, a, cls)
                     .dump(2, ' ', false, nlohmann::json::error_handler_t::replace)
              << "\n";
  } else {
    wingman::cli::PrintText(std::cout, spec.airframe, gains, a, cls);
  }
  return strict && !a.level1 ? kExitRunFailed : 0;
}

/// Why `wingman field` cannot probe (follower, time_s) in `spec`, or empty.
std::string FieldRequestError(const std::string& config, const wingman::ScenarioSpec& spec,
                              double time_s, int follower) {
  std::ostringstream why;
  if (spec.law != wingman::FormationLaw::kApf) {
    why << config << ": formation_law: the field command needs formation_law: apf";
  } else if (follower < 1 || follower > spec.followers) {
    why << "wingman field: --follower: expected 1.." << spec.followers << ", got " << follower;
  } else if (!(time_s >= 0 && time_s <= spec.duration_s)) {
    why << "wingman field: --time: expected a time in [0, " << spec.duration_s << "] s, got "
        << time_s;
  }
  return why.str();
}

/// The probe's summary: the follower, the leader frame's force and the commands (eq 22, 23).
nlohmann::json FieldSummary(const wingman::ScenarioSpec& spec, int follower, double t,
                            const wingman::Field& f, const wingman::ApfCommand& c,
                            const wingman::Vec3& pos) {
  const wingman::Vec3 x = f.rotation.transpose() * (pos - f.origin_ned_m);
  const wingman::GridSize n = wingman::SizeOf(spec.apf.grid);
  auto vec = [](const wingman::Vec3& v) { return nlohmann::json{v.x(), v.y(), v.z()}; };
  return {
      {"scenario", spec.name},
      {"time_s", t},
      {"follower", "F" + std::to_string(follower)},
      {"grid", {{"nx", n.nx}, {"ny", n.ny}, {"nz", n.nz}, {"spacing_m", spec.apf.grid.spacing_m}}},
      {"leader_ned_m", vec(f.origin_ned_m)},
      {"follower_ned_m", vec(pos)},
      {"follower_leader_frame_m", vec(x)},
      {"goal_ned_m", vec(f.goal_ned_m)},
      {"nearest_grid_index", {c.grid_index.x(), c.grid_index.y(), c.grid_index.z()}},
      {"force_leader_frame", vec(c.force_leader)},
      {"descent_direction_follower_frame", vec(c.direction_follower)},
      {"velocity_commands_mps",
       {{"forward", c.forward_mps}, {"lateral", c.lateral_mps}, {"up", c.up_mps}}},
      {"repulsors", f.repulsors.size()}};
}

/// Every grid point's position and potentials, one CSV row each, in shortest round-trip
/// numbers: the file is for machines.
void WriteFullField(std::ostream& out, const wingman::ScenarioSpec& spec, const wingman::Field& f) {
  const wingman::GridSize n = wingman::SizeOf(spec.apf.grid);
  const wingman::FullField full = wingman::EvaluateFullField(f, spec.apf.grid);
  out << "x_leader_m,y_leader_m,z_leader_m,north_m,east_m,altitude_m,total,attraction,"
         "vehicles,obstacles,no_fly\n";
  std::string row;
  auto put = [&row](double v, char end) {
    char buf[32];
    row.append(buf, std::to_chars(buf, buf + sizeof buf, v).ptr);
    row += end;
  };
  for (int k = 0; k < n.nz; ++k) {
    for (int j = 0; j < n.ny; ++j) {
      for (int i = 0; i < n.nx; ++i) {
        const wingman::Vec3 g = wingman::GridPoint(spec.apf.grid, n, i, j, k);
        const wingman::Vec3 gx = f.planar ? wingman::Vec3(g.x(), g.y(), 0.0) : g;
        const wingman::Vec3 ned = f.origin_ned_m + f.rotation * gx;
        const long at = full.Index(i, j, k);
        const wingman::PotentialParts& pp = full.parts[at];
        row.clear();
        for (const double v : {g.x(), g.y(), g.z(), ned.x(), ned.y(), -ned.z(), full.total[at],
                               pp.attraction, pp.vehicles, pp.obstacles}) {
          put(v, ',');
        }
        put(pp.no_fly, '\n');
        out << row;
      }
    }
  }
}

void PrintFieldSummary(const nlohmann::json& summary, const std::string& out_path) {
  std::cout << "field of " << summary["follower"].get<std::string>()
            << " at t = " << summary["time_s"].get<double>() << " s ("
            << summary["repulsors"].get<int>() << " repulsors sensed)\n"
            << "  follower, leader frame  " << summary["follower_leader_frame_m"].dump() << " m\n"
            << "  force, leader frame     " << summary["force_leader_frame"].dump() << "\n"
            << "  descent direction (eq 22, follower frame) "
            << summary["descent_direction_follower_frame"].dump() << "\n"
            << "  velocity commands (eq 23) " << summary["velocity_commands_mps"].dump()
            << " m/s\n";
  if (!out_path.empty()) std::cout << "  field            " << out_path << "\n";
}

int RunField(const std::string& config, double time_s, int follower, const std::string& out_path,
             bool json) {
  wingman::ScenarioSpec spec = wingman::LoadScenarioFile(config);
  if (const std::string why = FieldRequestError(config, spec, time_s, follower); !why.empty()) {
    std::cerr << why << "\n";
    return kExitBadInput;
  }
  std::ofstream out;
  if (!out_path.empty()) {
    out.open(out_path, std::ios::trunc);
    if (!out) {
      std::cerr << "wingman field: cannot write " << out_path << "\n";
      return kExitBadInput;
    }
  }
  wingman::SimOptions opt;
  bool got = false;
  nlohmann::json summary;
  opt.probe = wingman::FieldProbe{time_s, follower,
                                  [&](double t, const wingman::Field& f,
                                      const wingman::ApfCommand& c, const wingman::Vec3& pos) {
                                    got = true;
                                    summary = FieldSummary(spec, follower, t, f, c, pos);
                                    if (out.is_open()) WriteFullField(out, spec, f);
                                  }};
  const wingman::RunResult r = wingman::Simulate(spec, wingman::Prepare(spec), opt);
  if (!got) {
    std::cerr << "wingman field: the run ended (" << wingman::RunStatusName(r.status) << ": "
              << r.message << ") before t = " << time_s << " s\n";
    return kExitRunFailed;
  }
  if (out.is_open()) {
    out.close();
    if (!out) {
      std::cerr << "wingman field: writing " << out_path << " failed (a full disk?); it is cut\n";
      return kExitStoreFault;
    }
    summary["field_csv"] = out_path;
  }
  if (json) {
    std::cout << summary.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  } else {
    PrintFieldSummary(summary, out_path);
  }
  return 0;
}

int RunValidate(const std::vector<std::string>& files) {
  int status = 0;
  for (const std::string& f : files) {
    try {
      const wingman::ScenarioSpec s = wingman::LoadScenarioFile(f);
      (void)wingman::Prepare(s);  // the LQR design must exist too
      std::cout << f << ": ok (" << s.name << ", " << s.followers << " followers, "
                << s.schedule.size() << " schedule entries, " << s.duration_s << " s)\n";
    } catch (const ConfigError& e) {
      std::cerr << e.what() << "\n";
      status = kExitBadInput;
    } catch (const std::runtime_error& e) {
      std::cerr << f << ": " << e.what() << "\n";
      status = kExitBadInput;
    }
  }
  return status;
}

/// Every command's options, as CLI11 binds them.
struct Args {
  std::string config, trace_path, commands, cls = "I", simd, guidance, field_out;
  int trace_every = 10, field_follower = 1;
  bool json = false, strict = false;
  double field_time = 0;
  std::vector<std::string> files;
  wingman::cli::TuneArgs tune;
  wingman::cli::SensitivityArgs sensitivity;
  wingman::cli::EstimateArgs estimate;
  wingman::cli::FalsifyArgs falsify;
  wingman::cli::LiveArgs live;
};

/// The commands every program runs itself, and the Monte-Carlo ones.
struct Commands {
  CLI::App *sim, *air, *fld, *val;
  wingman::cli::McCommands mc;
};

/// The commands and their options, in the order `wingman --help` lists them.
Commands AddCommands(CLI::App& app, Args& a) {
  Commands c{};
  app.add_option("--simd", a.simd,
                 "SIMD path of the aircraft stage: scalar, sse2, avx2 or avx512 (default: the "
                 "widest this CPU runs, or WINGMAN_SIMD); every path gives the same bits");

  c.sim = app.add_subcommand("sim", "Simulate one scenario and print its metrics");
  c.sim->add_option("config", a.config, "Scenario YAML file")->required();
  c.sim->add_option("--trace", a.trace_path, "Write the trace (CSV) to this file");
  c.sim->add_option("--trace-every", a.trace_every, "Trace every N dynamics steps")
      ->check(CLI::Range(1, 1000000));
  c.sim->add_flag("--json", a.json, "Print the metrics as one JSON object");
  c.sim->add_option("--commands", a.commands,
                    "Read run-time commands from this file, one per line ('-' = standard input; "
                    "a session file that wingman live recorded replays it)");
  c.sim
      ->add_option("--guidance", a.guidance,
                   "Override the APF gradient solver: stencil, full_grid or analytic")
      ->check(CLI::IsMember({"stencil", "full_grid", "analytic"}));

  c.air = app.add_subcommand("airframe",
                             "Print eigenvalues, modes, LQR gains and MIL-F-8785C Level 1 checks");
  c.air->add_option("--config", a.config,
                    "Scenario YAML whose airframe to analyse (default model "
                    "when absent)");
  c.air->add_flag("--json", a.json, "Print as one JSON object");
  c.air->add_option("--class", a.cls, "MIL-F-8785C aircraft class")
      ->check(CLI::IsMember({"I", "II", "III", "IV"}));
  c.air->add_flag("--strict", a.strict, "Exit 1 when any Level 1 limit is missed");

  c.fld = app.add_subcommand("field",
                             "Write one follower's potential field at one time (APF scenarios)");
  c.fld->add_option("config", a.config, "Scenario YAML file")->required();
  c.fld->add_option("--time", a.field_time, "Simulated time, s")->required();
  c.fld->add_option("--follower", a.field_follower, "Follower number, 1..N")->required();
  c.fld->add_option("--out", a.field_out, "Write every grid point's potentials here (CSV)");
  c.fld->add_flag("--json", a.json, "Print the summary as JSON");

  c.val = app.add_subcommand("validate", "Check scenario files without running them");
  c.val->add_option("files", a.files, "Scenario YAML files")->required();

  c.mc = wingman::cli::AddMcCommands(app);
  wingman::cli::AddTuneCommand(app, &a.tune);
  wingman::cli::AddSensitivityCommand(app, &a.sensitivity);
  wingman::cli::AddEstimateCommand(app, &a.estimate);
  wingman::cli::AddFalsifyCommand(app, &a.falsify);
  wingman::cli::AddLiveCommand(app, &a.live);
  return c;
}

/// Whether this CPU computes as the simulator needs and runs the SIMD path asked for (--simd
/// or WINGMAN_SIMD), which it then sets; says why not otherwise.
bool SetUpArithmetic(const std::string& simd) {
  if (const std::string cpu = wingman::ArithmeticError(); !cpu.empty()) {
    std::cerr << "wingman: " << cpu << "\n";
    return false;
  }
  if (simd.empty()) {
    const std::string bad = wingman::SimdEnvironmentError();
    if (!bad.empty()) std::cerr << "wingman: " << bad << "\n";
    return bad.empty();
  }
  const std::optional<wingman::SimdPath> path = wingman::ParseSimdPath(simd);
  if (!path) {
    std::cerr << "wingman: --simd: expected scalar, sse2, avx2 or avx512, got '" << simd << "'\n";
    return false;
  }
  if (!wingman::SimdPathSupported(*path)) {
    std::cerr << "wingman: --simd " << simd << ": this CPU cannot run it\n";
    return false;
  }
  wingman::SetSimdPath(*path);
  return true;
}

/// The helper program that runs the command parsed, or null when this program runs it.
const char* HelperFor(const Commands& c, const Args& a) {
  if (c.mc.Given()) {
    const bool mpi = *c.mc.mc && wingman::cli::McArguments().mpi;
    if (mpi && !WINGMAN_CLI_MPI) return "wingman-mpi";
    if (!mpi && !WINGMAN_CLI_MC && !WINGMAN_CLI_MPI) return "wingman-mc";
    return nullptr;
  }
  if (*a.tune.cmd && !WINGMAN_CLI_TUNE) return "wingman-tune";
  if ((*a.estimate.cmd || *a.falsify.cmd || *a.sensitivity.cmd) && !WINGMAN_CLI_ANALYSIS) {
    return "wingman-analysis";
  }
  if (*a.live.cmd && !WINGMAN_CLI_LIVE) return "wingman-live";
  return nullptr;
}

/// Runs the command parsed, here; bad input that escaped a command exits 2.
int Dispatch(const Commands& c, const Args& a) {
  try {
#if WINGMAN_CLI_MC || WINGMAN_CLI_MPI
    if (const int rc = wingman::cli::RunMcCommands(c.mc); rc >= 0) return rc;
#endif
#if WINGMAN_CLI_TUNE
    if (*a.tune.cmd) return wingman::cli::RunTune(a.tune);
#endif
#if WINGMAN_CLI_ANALYSIS
    if (*a.estimate.cmd) return wingman::cli::RunEstimate(a.estimate);
#endif
#if WINGMAN_CLI_LIVE
    if (*a.live.cmd) return wingman::cli::RunLive(a.live);
#endif
#if WINGMAN_CLI_ANALYSIS
    if (*a.sensitivity.cmd) return wingman::cli::RunSensitivity(a.sensitivity);
    if (*a.falsify.cmd) return wingman::cli::RunFalsify(a.falsify);
#endif
    if (*c.sim) {
      return RunSim(a.config, a.trace_path, a.trace_every, a.json, a.commands, a.guidance);
    }
    if (*c.fld) return RunField(a.config, a.field_time, a.field_follower, a.field_out, a.json);
    if (*c.air) return RunAirframe(a.config, a.json, a.cls, a.strict);
    if (*c.val) return RunValidate(a.files);
  } catch (const ConfigError& e) {
    std::cerr << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "wingman: " << e.what() << "\n";
    return kExitBadInput;
  }
  return 0;
}

/// `rc`, unless what a command printed could not all be written: a full disk under `> FILE`
/// otherwise leaves a cut file and exit 0.
int StandardOutputWritten(int rc) {
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) {
    // The write that failed is past (errno is another call's by now): the file system says.
    struct statvfs fs;
    const bool full = ::fstatvfs(STDOUT_FILENO, &fs) == 0 && fs.f_bavail == 0;
    std::cerr << "wingman: cannot write the standard output ("
              << (full ? "its disk is full" : "an I/O error") << "); what it printed is cut\n";
    return kExitStoreFault;
  }
  return rc;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"wingman: formation-flight simulation, evaluation and tuning"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("wingman ") + "0.1.0");
  Args args;
  const Commands commands = AddCommands(app, args);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : kExitBadInput;
  }
  if (!SetUpArithmetic(args.simd)) return kExitBadInput;
#if !WINGMAN_CLI_HAVE_MPI
  if (commands.mc.Given() && *commands.mc.mc && wingman::cli::McArguments().mpi &&
      !WINGMAN_CLI_MPI) {
    std::cerr << "wingman mc: --mpi: this wingman was built without MPI\n";
    return kExitBadInput;
  }
#endif
  // Which program runs the command: this one, or a helper with the libraries it needs.
  if (const char* helper = HelperFor(commands, args)) {
    return wingman::cli::ExecHelper(helper, argv);
  }
  return StandardOutputWritten(Dispatch(commands, args));
}
