#pragma once
// Test support for the campaign runner's tests: temporary stores, runner options, the wingman
// program run as a child, a longer copy of the test campaign, and row-by-row comparison of
// stores.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "wingman/mc/runner.h"
#include "wingman/mc/store.h"

namespace wingman::mc {

inline const std::string kData = std::string(WINGMAN_SOURCE_DIR) + "/tests/data/";

/// The directory of the tests' files: gtest's TempDir(), which ctest points at the build
/// directory's own tests/tmp (tests/CMakeLists.txt), so that two builds' suites run at once
/// never share a store.
inline std::string TestDir() { return ::testing::TempDir(); }

/// A path in TestDir named after the test: `TestDir()/wm_mc_TEST_name`.
inline std::string TestPath(const std::string& name) {
  return TestDir() + "/wm_mc_" + ::testing::UnitTest::GetInstance()->current_test_info()->name() +
         "_" + name;
}

/// A store path named after the test, with nothing left at it (nor its -wal, -shm,
/// -inflight and -writer files).
inline std::string Temp(const std::string& name) {
  const std::string p = TestPath(name);
  for (const char* suffix : {"", "-wal", "-shm", "-inflight", "-writer"}) {
    std::filesystem::remove(p + suffix);
  }
  return p;
}

/// Runner options for a campaign into `out` at `threads` threads, without progress output.
inline RunnerOptions Options(const std::string& out, int threads) {
  RunnerOptions o;
  o.out_path = out;
  o.threads = threads;
  o.progress = false;
  return o;
}

inline void ExpectSameRows(const std::vector<RunRecord>& a, const std::vector<RunRecord>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    std::string diff;
    EXPECT_TRUE(SameBits(a[i], b[i], &diff)) << "run " << a[i].run_id << ": " << diff;
  }
}

inline std::vector<RunRecord> Rows(const std::string& path) {
  return Store::Open(path, true).ReadAll();
}

/// Waits (up to 60 s) until a campaign that another process is writing has stored rows.
inline void WaitForRows(const std::string& path) {
  for (int i = 0; i < 1200; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    try {
      if (!Store::Open(path, true).Statuses().empty()) return;
    } catch (const StoreError&) {  // not created yet
    }
  }
}

/// Runs a shell command; returns its exit status (-1: a signal).
inline int Shell(const std::string& command) {
  const int rc = std::system(command.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

/// Runs the wingman program through the shell; returns its exit status (-1: a signal).
inline int Cli(const std::string& args) { return Shell(std::string(WINGMAN_BINARY) + " " + args); }

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream b;
  b << in.rdbuf();
  return b.str();
}

/// Writes a longer copy of the test campaign (`runs` runs of a 120 s scenario) into the
/// temporary directory, so that a signal lands in the middle of it; returns its path.
inline std::string LongCampaign(const std::string& stem, int runs) {
  const std::string dir = TestDir();
  std::string scen = Slurp(kData + "mc-scenario.yaml");
  scen.replace(scen.find("duration_s: 30"), 14, "duration_s: 120");
  std::ofstream(dir + "/" + stem + "-scenario.yaml") << scen;
  std::string body = Slurp(kData + "mc-campaign.yaml");
  body.replace(body.find("runs: 24"), 8, "runs: " + std::to_string(runs));
  body.replace(body.find("scenario: mc-scenario.yaml"), 26, "scenario: " + stem + "-scenario.yaml");
  const std::string camp = dir + "/" + stem + "-campaign.yaml";
  std::ofstream(camp) << body;
  return camp;
}

}  // namespace wingman::mc
