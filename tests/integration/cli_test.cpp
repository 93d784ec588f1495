// The wingman program end to end: exit codes and messages, as a user or a script sees them.

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "wingman/mc/record.h"

namespace {

struct Outcome {
  int status;
  std::string out, err;
};

Outcome Wingman(const std::string& args, const std::string& stdin_text = "") {
  // ctest runs tests in parallel processes: every file is named after the test and call.
  static int call = 0;
  const std::string stem = ::testing::TempDir() + "/wm_" +
                           ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
                           std::to_string(++call);
  const std::string in = stem + ".in", out = stem + ".out", err = stem + ".err";
  std::ofstream(in) << stdin_text;
  const std::string cmd =
      std::string(WINGMAN_BINARY) + " " + args + " <" + in + " >" + out + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  auto slurp = [](const std::string& f) {
    std::ifstream s(f);
    std::stringstream b;
    b << s.rdbuf();
    return b.str();
  };
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}

std::string Write(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/wm_" +
                           ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
                           name;
  std::ofstream(path) << text;
  return path;
}

const std::string kPaper = std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/pid-formation.yaml";

TEST(Cli, BrokenConfigExitsTwoNamingFileLineAndKey) {
  const std::string f = Write("broken.yaml", "duration_s: 30\nspacing_m: -4\n");
  for (const std::string sub : {"sim ", "validate "}) {
    const Outcome r = Wingman(sub + f);
    EXPECT_EQ(r.status, 2) << sub;
    EXPECT_NE(r.err.find(f + ":2: spacing_m: expected a number in (0, 100000], got '-4'"),
              std::string::npos)
        << r.err;
    EXPECT_TRUE(r.out.empty()) << "nothing runs on bad input: " << r.out;
  }
}

TEST(Cli, MissingFileAndBadFlagsExitTwo) {
  EXPECT_EQ(Wingman("sim /nonexistent/x.yaml").status, 2);
  EXPECT_NE(Wingman("sim /nonexistent/x.yaml").err.find("cannot open"), std::string::npos);
  EXPECT_EQ(Wingman("sim " + kPaper + " --trace-every 0").status, 2);
  EXPECT_EQ(Wingman("frobnicate").status, 2);
}

TEST(Cli, ValidateAcceptsThePaperScenario) {
  const Outcome r = Wingman("validate " + kPaper);
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("ok (pid-formation, 4 followers"), std::string::npos) << r.out;
}

TEST(Cli, SimJsonAndTrace) {
  const std::string trace = ::testing::TempDir() + "/wm_SimJsonAndTrace.csv";
  const Outcome r = Wingman("sim " + kPaper + " --json --trace " + trace + " --trace-every 100");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["metrics"]["formations"].size(), 3u);
  EXPECT_GT(j["metrics"]["min_separation"]["min_m"].get<double>(), 15.0);
  std::ifstream t(trace);
  std::string header, line;
  std::getline(t, header);
  EXPECT_EQ(header.rfind("time_s,leader_north_m,leader_east_m,leader_altitude_m", 0), 0u);
  int rows = 0;
  while (std::getline(t, line)) ++rows;
  EXPECT_EQ(rows, 201);  // 0, 1, ..., 200 s
}

TEST(Cli, CommandsFromStandardInput) {
  const std::string f = Write("short.yaml", "duration_s: 40\nfollowers: 4\n");
  const Outcome r =
      Wingman("sim " + f + " --json --commands -",
              "# the joystick\n{time_s: 5, shape: vic}\ntime_s: 8, heading_deg: 30\n");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["metrics"]["formations"].size(), 2u);
  EXPECT_EQ(j["metrics"]["formations"][1]["shape"], "vic");
  const Outcome bad = Wingman("sim " + f + " --commands -", "time_s: 5, shape: vic\ntime_s: x\n");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("stdin:2: time_s: expected a number"), std::string::npos) << bad.err;
}

TEST(Cli, TheSlotAssignmentIsPrintedAndInTheJson) {
  // A wall ordered into its mirror image (the same slots listed the other way round) with
  // apf.slot_assignment: each follower keeps its place, and the output says which slot it took.
  const std::string f = Write("mirrored.yaml", R"(duration_s: 20
followers: 4
formation_law: apf
apf: {slot_assignment: true, grid: {half_extent_m: 300}}
schedule:
  - {time_s: 5, shape: {name: custom, slots: [[0, -50, 0], [0, -100, 0], [0, 50, 0], [0, 100, 0]]}}
)");
  const Outcome j = Wingman("sim " + f + " --json");
  ASSERT_EQ(j.status, 0) << j.err;
  const nlohmann::json forms = nlohmann::json::parse(j.out)["metrics"]["formations"];
  ASSERT_EQ(forms.size(), 2u);
  EXPECT_FALSE(forms[0].contains("assignment"));
  EXPECT_EQ(forms[1]["assignment"], nlohmann::json({{"F1", 2}, {"F2", 3}, {"F3", 0}, {"F4", 1}}));
  const Outcome text = Wingman("sim " + f);
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("slots F1:2 F2:3 F3:0 F4:1"), std::string::npos) << text.out;
}

TEST(Cli, CommandsFromAFile) {
  const std::string f = Write("short.yaml", "duration_s: 40\nfollowers: 4\n");
  const std::string lines = "# the joystick\n{time_s: 5, shape: vic}\ntime_s: 8, heading_deg: 30\n";
  const std::string file = Write("session.commands", lines);
  const Outcome from_file = Wingman("sim " + f + " --json --commands " + file);
  ASSERT_EQ(from_file.status, 0) << from_file.err;
  const Outcome from_stdin = Wingman("sim " + f + " --json --commands -", lines);
  ASSERT_EQ(from_stdin.status, 0) << from_stdin.err;
  EXPECT_EQ(from_file.out, from_stdin.out);
  EXPECT_EQ(nlohmann::json::parse(from_file.out)["metrics"]["formations"][1]["shape"], "vic");
  // Errors name the file and the line.
  const std::string bad = Write("bad.commands", "time_s: 5, shape: vic\n\ntime_s: 9, turn: up\n");
  const Outcome r = Wingman("sim " + f + " --commands " + bad);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(bad + ":3: turn: expected one of"), std::string::npos) << r.err;
  const Outcome missing = Wingman("sim " + f + " --commands /nonexistent/x.commands");
  EXPECT_EQ(missing.status, 2);
  EXPECT_NE(missing.err.find("/nonexistent/x.commands: cannot open"), std::string::npos)
      << missing.err;
}

TEST(Cli, AirframeReportsModesGainsAndLevelOne) {
  const Outcome r = Wingman("airframe --json --strict");
  ASSERT_EQ(r.status, 0) << r.err << r.out.substr(0, 400);
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["mil_f_8785c"]["all_level1"].get<bool>());
  EXPECT_EQ(j["lqr"].size(), 3u);
  EXPECT_EQ(j["lqr"][2]["K"].size(), 2u);     // aileron and rudder rows
  EXPECT_EQ(j["lqr"][2]["K"][0].size(), 6u);  // beta, p, r, phi, int beta, int phi
  EXPECT_EQ(j["longitudinal"]["open_loop_eigenvalues"].size(), 4u);
  std::set<std::string> names;
  for (const auto& m : j["closed_loop_modes"]) names.insert(m["name"]);
  for (const char* n : {"short_period", "phugoid", "dutch_roll", "roll", "spiral"}) {
    EXPECT_TRUE(names.count(n)) << n;
  }
}

TEST(Cli, FieldWritesEveryGridPoint) {
  const std::string cfg = std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-2d-nofly.yaml";
  const std::string csv = ::testing::TempDir() + "/wm_field.csv";
  const Outcome r = Wingman("field " + cfg + " --time 70 --follower 3 --json --out " + csv);
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["follower"], "F3");
  EXPECT_DOUBLE_EQ(j["time_s"].get<double>(), 70.0);
  const int nx = j["grid"]["nx"], ny = j["grid"]["ny"];
  EXPECT_EQ(nx, 301);  // +-300 m at 2 m
  std::ifstream f(csv);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line,
            "x_leader_m,y_leader_m,z_leader_m,north_m,east_m,altitude_m,total,attraction,"
            "vehicles,obstacles,no_fly");
  int rows = 0;
  while (std::getline(f, line)) ++rows;
  EXPECT_EQ(rows, nx * ny);
  // The unit descent direction.
  double norm = 0;
  for (double v : j["descent_direction_follower_frame"]) norm += v * v;
  EXPECT_NEAR(norm, 1.0, 1e-9);
  // Bad requests exit 2 with the reason.
  EXPECT_EQ(Wingman("field " + cfg + " --time 70 --follower 9").status, 2);
  EXPECT_EQ(Wingman("field " + cfg + " --time 900 --follower 1").status, 2);
  EXPECT_EQ(Wingman("field " + kPaper + " --time 5 --follower 1").status, 2);
}

// `sim --json` writes its events in the store's format (the record schema's columns), the
// format `export --json` writes them in: two followers ordered to swap sides collide.
TEST(Cli, SimJsonEventsAreTheRecordSchemasRows) {
  const std::string f = ::testing::TempDir() + "/wm_cli_swap.yaml";
  std::ofstream(f) << "duration_s: 60\nfollowers: 2\n"
                      "initial_shape: {name: custom, slots: [[-60, 30, 0], [-60, -30, 0]]}\n"
                      "schedule:\n  - {time_s: 10, shape: {name: custom, label: swapped, "
                      "slots: [[-60, -30, 0], [-60, 30, 0]]}}\n";
  const Outcome r = Wingman("sim " + f + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json ev = nlohmann::json::parse(r.out)["metrics"]["events"];
  ASSERT_FALSE(ev.empty());
  EXPECT_EQ(ev[0]["kind"], "collision");
  EXPECT_EQ(ev[0]["who"], "F1-F2");
  EXPECT_EQ(ev[0]["a"], 1);
  EXPECT_EQ(ev[0]["b"], 2);
  EXPECT_EQ(ev[0]["phase"], "shape_change");
  for (const wingman::mc::Column<wingman::mc::EventRow>& c : wingman::mc::kEventColumns) {
    EXPECT_TRUE(ev[0].contains(c.name)) << c.name;
  }
  EXPECT_EQ(ev[0].size(), std::size(wingman::mc::kEventColumns));
}

TEST(Cli, CampaignStoreExportAndStats) {
  const std::string db = ::testing::TempDir() + "/wm_cli_campaign.db";
  for (const char* suffix : {"", "-wal", "-shm", "-inflight"}) std::remove((db + suffix).c_str());
  const std::string camp = std::string(WINGMAN_SOURCE_DIR) + "/tests/data/mc-campaign.yaml";
  Outcome r = Wingman("mc " + camp + " --out " + db + " --gate --quiet");
  ASSERT_EQ(r.status, 0) << r.err << r.out;
  EXPECT_NE(r.out.find("24 run now"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("gate: pass"), std::string::npos) << r.out;
  r = Wingman("stats " + db + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json s = nlohmann::json::parse(r.out);
  EXPECT_EQ(s["runs"], 24);
  EXPECT_EQ(s["events"]["failed"]["n"], 24);
  EXPECT_GT(s["metrics"]["min_separation_m"]["n"].get<int>(), 0);
  r = Wingman("export " + db + " --csv");
  ASSERT_EQ(r.status, 0) << r.err;
  int lines = 0;
  for (char c : r.out) lines += c == '\n';
  EXPECT_EQ(lines, 25);  // header + 24 rows
  EXPECT_EQ(r.out.rfind("run_id,status,wall_s,end_time_s", 0), 0u);
  r = Wingman("export " + db + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json runs = nlohmann::json::parse(r.out)["runs"];
  ASSERT_EQ(runs.size(), 24u);
  // Every child table, each row keyed by the record schema's column names.
  ASSERT_EQ(runs[0]["formations"].size(), 2u);  // wall at 0 s, vic at 5 s
  EXPECT_EQ(runs[0]["formations"][1]["shape"], "vic");
  EXPECT_GT(runs[0]["formations"][1]["commanded_s"].get<double>(), 0.0);  // its drawn time
  EXPECT_TRUE(runs[0]["formations"][1]["assignment"].is_null());
  EXPECT_TRUE(runs[0]["pairs"][0].contains("who"));
  EXPECT_TRUE(runs[0]["clearances"].is_array());
  r = Wingman("export " + db + " --csv --table formations");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out.rfind("run_id,seq,shape,commanded_s,reached_after_s,assignment\n0,0,wall,0,", 0),
            0u)
      << r.out.substr(0, 200);
  lines = 0;
  for (char c : r.out) lines += c == '\n';
  EXPECT_EQ(lines, 1 + 48);  // header + two shapes a run
  r = Wingman("export " + db + " --csv --table events");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(
      r.out.rfind("run_id,seq,kind,who,a,b,object,start_s,duration_s,worst,worst_time_s,final,", 0),
      0u);
  EXPECT_EQ(Wingman("export " + db).status, 2);  // neither --csv nor --json
  // The schema a reader iterates is the one the exports write: each child table's CSV header
  // is run_id, seq and the schema's columns, in order.
  r = Wingman("export --schema");
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json schema = nlohmann::json::parse(r.out);
  ASSERT_EQ(schema["tables"].size(), 5u);
  for (const auto& [table, columns] : schema["tables"].items()) {
    std::string header = "run_id,seq";
    for (const auto& c : columns) header += "," + c["name"].get<std::string>();
    const Outcome t = Wingman("export " + db + " --csv --table " + table);
    ASSERT_EQ(t.status, 0) << t.err;
    EXPECT_EQ(t.out.substr(0, t.out.find('\n')), header) << table;
  }
  EXPECT_EQ(schema["event_classes"][0]["metric"], "collision");
  EXPECT_EQ(schema["circumstances"].size(), std::size(wingman::mc::kCircumstances));
  EXPECT_EQ(schema["circumstances"].back()["name"], "avoiding");
  EXPECT_EQ(Wingman("export").status, 2);  // neither a store nor --schema
  // A different campaign on the same store is refused and the store is untouched.
  const std::string other = ::testing::TempDir() + "/wm_cli_other.yaml";
  std::ifstream in(camp);
  std::stringstream text;
  text << in.rdbuf();
  std::string body = text.str();
  body.replace(body.find("seed: 7"), 7, "seed: 8");
  body.replace(body.find("scenario: mc-scenario.yaml"), 26,
               "scenario: " + std::string(WINGMAN_SOURCE_DIR) + "/tests/data/mc-scenario.yaml");
  std::ofstream(other) << body;
  r = Wingman("mc " + other + " --out " + db + " --quiet");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("holds campaign 'mc-test'"), std::string::npos) << r.err;
  EXPECT_EQ(Wingman("stats " + db + " --json").out, s.dump(2) + "\n");
}

TEST(Cli, GuidanceModesOfTheSim) {
  const std::string cfg =
      std::string(WINGMAN_SOURCE_DIR) + "/configs/paper/apf-3d-moving-obstacle.yaml";
  for (const char* g : {"stencil", "analytic"}) {
    const Outcome r = Wingman("sim " + cfg + " --json --guidance " + g);
    ASSERT_EQ(r.status, 0) << g << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["guidance"], g);
    EXPECT_EQ(j["metrics"]["obstacle_collisions"], 0);
  }
  EXPECT_EQ(Wingman("sim " + kPaper + " --guidance analytic").status, 2);
}

}  // namespace
