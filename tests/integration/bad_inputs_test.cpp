// The corpus of bad inputs (tests/data/bad/): every case refused by its loader and by the
// program with exit status 2, naming the place its first line expects; plus the inputs too
// big to commit, generated here. Nothing may hang: the program runs under a timeout.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "wingman/config.h"
#include "wingman/mc/campaign.h"
#include "wingman/tune/job.h"

namespace wingman {
namespace {

namespace fs = std::filesystem;

const fs::path kBad = fs::path(WINGMAN_SOURCE_DIR) / "tests/data/bad";

struct Expectation {
  std::string file, key, fragment;
  int line{0};
};

// "# expect: FILE:LINE KEY | FRAGMENT"
Expectation ReadExpectation(const fs::path& p) {
  std::ifstream in(p);
  std::string first;
  std::getline(in, first);
  const std::string tag = "# expect: ";
  EXPECT_EQ(first.rfind(tag, 0), 0u) << p << " has no expectation line";
  Expectation x;
  std::istringstream s(first.substr(tag.size()));
  std::string place, bar;
  s >> place >> x.key >> bar;
  std::getline(s, x.fragment);
  x.fragment.erase(0, x.fragment.find_first_not_of(' '));
  const auto colon = place.rfind(':');
  x.file = place.substr(0, colon);
  x.line = std::stoi(place.substr(colon + 1));
  if (x.key == "-") x.key.clear();
  EXPECT_EQ(bar, "|") << p;
  return x;
}

std::vector<fs::path> Cases(const std::string& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kBad / dir)) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// The base name of the file an error names (a sampled run's adds " (run N)").
std::string BaseName(const std::string& file) {
  return fs::path(file.substr(0, file.find(" (run "))).filename().string();
}

void ExpectRefused(const fs::path& p, const std::function<void()>& load) {
  const Expectation x = ReadExpectation(p);
  try {
    load();
    ADD_FAILURE() << p << ": accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(BaseName(e.file()), x.file) << p << ": " << e.what();
    EXPECT_EQ(e.line(), x.line) << p << ": " << e.what();
    EXPECT_EQ(e.key(), x.key) << p << ": " << e.what();
    EXPECT_NE(std::string(e.what()).find(x.fragment), std::string::npos) << p << ": " << e.what();
  }
}

struct Outcome {
  int status;
  std::string err;
  double wall_s;
};

// The program under a 20 s timeout (status 124 when it hangs).
Outcome Wingman(const std::string& args) {
  static int call = 0;
  const std::string err = ::testing::TempDir() + "/wm_bad_" +
                          ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
                          std::to_string(++call) + ".err";
  const std::string cmd =
      "timeout 20 " + std::string(WINGMAN_BINARY) + " " + args + " </dev/null >/dev/null 2>" + err;
  const auto t0 = std::chrono::steady_clock::now();
  const int rc = std::system(cmd.c_str());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::ifstream s(err);
  std::stringstream b;
  b << s.rdbuf();
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, b.str(), wall};
}

std::string Temp(const std::string& name) {
  return ::testing::TempDir() + "/wm_bad_" +
         ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" + name;
}

// The program refuses the case with exit 2, naming "FILE:LINE: KEY:" (or "FILE:LINE:").
void ExpectProgramRefuses(const fs::path& p, const std::string& args) {
  const Expectation x = ReadExpectation(p);
  const Outcome o = Wingman(args);
  EXPECT_EQ(o.status, 2) << p << ": " << o.err;
  const std::string place =
      x.file + ":" + std::to_string(x.line) + ":" + (x.key.empty() ? "" : " " + x.key + ":");
  EXPECT_NE(o.err.find(place), std::string::npos) << p << ": expected " << place << " in\n"
                                                  << o.err;
  EXPECT_NE(o.err.find(x.fragment), std::string::npos) << p << ": " << o.err;
}

TEST(BadInputs, CorpusIsThere) {
  EXPECT_GE(Cases("scenarios").size(), 10u);
  EXPECT_GE(Cases("campaigns").size(), 10u);
  EXPECT_GE(Cases("jobs").size(), 10u);
}

TEST(BadInputs, ScenariosAreRefusedWithTheirPlace) {
  for (const fs::path& p : Cases("scenarios")) {
    ExpectRefused(p, [&] { (void)LoadScenarioFile(p.string()); });
    ExpectProgramRefuses(p, "validate " + p.string());
  }
}

TEST(BadInputs, CampaignsAreRefusedWithTheirPlace) {
  for (const fs::path& p : Cases("campaigns")) {
    ExpectRefused(p, [&] { (void)mc::LoadCampaign(p.string()); });
    const std::string db = Temp(p.stem().string() + ".db");
    ExpectProgramRefuses(p, "mc " + p.string() + " --quiet --out " + db);
    EXPECT_FALSE(fs::exists(db)) << p << ": a store was created for a refused campaign";
  }
}

TEST(BadInputs, TuningJobsAreRefusedWithTheirPlace) {
  for (const fs::path& p : Cases("jobs")) {
    ExpectRefused(p, [&] { (void)tune::LoadTuningJob(p.string()); });
    const std::string out = Temp(p.stem().string());
    ExpectProgramRefuses(p, "tune " + p.string() + " --quiet --out " + out);
    EXPECT_FALSE(fs::exists(out / fs::path("tuning.json"))) << p;
  }
}

TEST(BadInputs, DevicesAndDirectoriesAreNotConfigs) {
  for (const char* path : {"/dev/zero", "/dev/urandom", "/tmp"}) {
    try {
      (void)LoadScenarioFile(path);
      ADD_FAILURE() << path << " accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_NE(std::string(e.what()).find("expected a regular file"), std::string::npos)
          << e.what();
    }
    const Outcome o = Wingman(std::string("validate ") + path);
    EXPECT_EQ(o.status, 2) << o.err;
  }
}

TEST(BadInputs, OversizedFilesAndNamesAreRefused) {
  // A file over the 1 MiB limit (a comment: the parser would accept it).
  const std::string big = Temp("big.yaml");
  std::ofstream(big) << "duration_s: 30\n# " << std::string(2 << 20, 'x') << "\n";
  const Outcome o = Wingman("validate " + big);
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("at most 1048576 bytes"), std::string::npos) << o.err;
  // A 1 MB name (the file is still under 1 MiB) is refused as a name.
  const std::string named = Temp("named.yaml");
  std::ofstream(named) << "duration_s: 30\nname: " << std::string(1'000'000, 'n') << "\n";
  const Outcome n = Wingman("validate " + named);
  EXPECT_EQ(n.status, 2);
  EXPECT_NE(n.err.find(":2: name: expected a name of 1 to 200 bytes, got 1000000"),
            std::string::npos)
      << n.err.substr(0, 300);
  // 200 bytes is still a name.
  EXPECT_EQ(ParseScenario("duration_s: 30\nname: " + std::string(200, 'n') + "\n", "n.yaml").name,
            std::string(200, 'n'));
}

std::string JobWithParameters(int n, const std::string& first) {
  std::ostringstream j;
  j << "campaign: " << (fs::path(WINGMAN_SOURCE_DIR) / "tests/data/mc-campaign.yaml").string()
    << "\ntraining_runs: 4\nvalidation_runs: 4\nparameters:\n"
    << first;
  for (int i = 1; i < n; ++i) {
    j << "  - {path: \"world.obstacles[" << i << "].radius_m\", min: 1, max: 2}\n";
  }
  return j.str();
}

TEST(BadInputs, TenThousandParametersAreRefusedAtOnce) {
  const std::string p = Temp("job.yaml");
  std::ofstream(p) << JobWithParameters(10'000, "  - {path: apf.k_a, min: 0.5, max: 2}\n");
  const Outcome o = Wingman("tune " + p + " --quiet --out " + Temp("out"));
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find(":5: parameters: expected at most 100 parameters, got 10000"),
            std::string::npos)
      << o.err;
  EXPECT_LT(o.wall_s,
            15.0);  // 0.9 s in a release build; it used to hang (a sanitizer build is slower)
}

TEST(BadInputs, AnErrorInTheFirstOfManyParametersIsReportedCheaply) {
  // 100 parameters (the limit), the first at a schedule entry the scenario does not have.
  const std::string p = Temp("job.yaml");
  std::ofstream(p) << JobWithParameters(100,
                                        "  - {path: \"schedule[99].time_s\", min: 1, max: 2}\n");
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)tune::LoadTuningJob(p);
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 5) << e.what();
    EXPECT_EQ(e.key(), "parameters[0].path") << e.what();
    EXPECT_NE(std::string(e.what()).find("the scenario has no entry [99]"), std::string::npos)
        << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3.0);
}

TEST(BadInputs, EveryShippedConfigIsStillAccepted) {
  const fs::path configs = fs::path(WINGMAN_SOURCE_DIR) / "configs";
  int n = 0;
  for (const auto& e : fs::directory_iterator(configs / "paper")) {
    EXPECT_NO_THROW((void)LoadScenarioFile(e.path().string())) << e.path();
    ++n;
  }
  for (const auto& e : fs::directory_iterator(configs / "campaigns")) {
    EXPECT_NO_THROW((void)mc::LoadCampaign(e.path().string())) << e.path();
    ++n;
  }
  for (const auto& e : fs::directory_iterator(configs / "tuning")) {
    EXPECT_NO_THROW((void)tune::LoadTuningJob(e.path().string())) << e.path();
    ++n;
  }
  EXPECT_GE(n, 9);
}

TEST(BadInputs, OddButMeaningfulInputsAreStillAccepted) {
  // An apf block in a PID scenario that an APF scenario would accept.
  EXPECT_NO_THROW((void)ParseScenario("duration_s: 30\napf: {k_a: 2}\n", "ok.yaml"));
  // A name with UTF-8 letters and spaces.
  EXPECT_EQ(ParseScenario("duration_s: 30\nname: \"Virage à droite\"\n", "ok.yaml").name,
            "Virage à droite");
  // Positions far from the origin but on Earth.
  EXPECT_NO_THROW(
      (void)ParseScenario("duration_s: 30\nleader: {north_m: 9e6, east_m: -9e6}\n", "ok.yaml"));
  // An empty document after a lone leading '---' is one document.
  EXPECT_NO_THROW((void)ParseScenario("---\nduration_s: 30\n", "ok.yaml"));
}

}  // namespace
}  // namespace wingman
