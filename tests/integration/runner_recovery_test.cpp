// The campaign runner when things go wrong: resume over holes and failed runs, a different
// campaign refused, injected faults, a crashing run, SIGKILL, SIGINT and a killed MPI rank.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "campaign_runs.h"
#include "wingman/mc/runner.h"

namespace wingman::mc {
namespace {

// A store holding scattered rows (holes at the start, in the middle and at the end of the
// shard) resumes by running exactly the missing ids: stored rows are never re-run (their
// marker message survives), and the result equals an uninterrupted campaign.
TEST(Runner, ResumeWithHolesRunsExactlyTheMissingIds) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string whole = Temp("whole.db");
  (void)RunCampaign(c, Options(whole, 2));
  const auto all = Rows(whole);
  ASSERT_EQ(static_cast<long>(all.size()), c.runs);
  const std::set<long> kept = {1, 2, 3, 6, 7, 8, 9, 10, 15, 16, 17, 20, 21, 22};
  for (const auto& [k, n] : std::vector<std::pair<int, int>>{{1, 1}, {2, 3}}) {
    const std::string out = Temp("holes" + std::to_string(k) + ".db");
    std::vector<RunRecord> stored;
    long shard_runs = 0;
    for (RunRecord r : all) {
      if (!InShard(r.run_id, k, n)) continue;
      ++shard_runs;
      if (!kept.count(r.run_id)) continue;
      r.message = "kept";
      stored.push_back(r);
    }
    {
      Store st = Store::Create(out, CampaignMeta(c, k, n));
      st.Write(stored);
    }
    RunnerOptions o = Options(out, 2);
    o.shard_k = k;
    o.shard_n = n;
    const RunnerSummary s = RunCampaign(c, o);
    EXPECT_EQ(s.planned, shard_runs) << "shard " << k << "/" << n;
    EXPECT_EQ(s.skipped, static_cast<long>(stored.size())) << "shard " << k << "/" << n;
    EXPECT_EQ(s.executed, shard_runs - static_cast<long>(stored.size()));
    const auto rows = Rows(out);
    ASSERT_EQ(static_cast<long>(rows.size()), shard_runs) << "shard " << k << "/" << n;
    for (const RunRecord& r : rows) {
      ASSERT_TRUE(InShard(r.run_id, k, n)) << r.run_id;
      const RunRecord& want = all[static_cast<std::size_t>(r.run_id)];
      if (kept.count(r.run_id)) {
        EXPECT_EQ(r.message, "kept") << "stored run " << r.run_id << " was run again";
      } else {
        std::string diff;
        EXPECT_TRUE(SameBits(r, want, &diff)) << "run " << r.run_id << ": " << diff;
      }
    }
  }
  // --rerun-failed: stored error/timeout rows run again in the campaign, crashed ones in a
  // child process; every other stored row is kept.
  const std::string out = Temp("failed.db");
  std::vector<RunRecord> stored;
  for (RunRecord r : all) {
    if (!kept.count(r.run_id)) continue;
    r.message = "kept";
    if (r.run_id == 2 || r.run_id == 9) r.status = "error";
    if (r.run_id == 16) r.status = "timeout";
    if (r.run_id == 7 || r.run_id == 21) r.status = "crashed";
    stored.push_back(r);
  }
  {
    Store st = Store::Create(out, CampaignMeta(c, 1, 1));
    st.Write(stored);
  }
  RunnerOptions o = Options(out, 2);
  o.rerun_failed = true;
  const RunnerSummary s = RunCampaign(c, o);
  EXPECT_EQ(s.skipped, static_cast<long>(kept.size()) - 5);
  EXPECT_EQ(s.executed, c.runs - static_cast<long>(kept.size()) + 5);
  const auto rows = Rows(out);
  ASSERT_EQ(static_cast<long>(rows.size()), c.runs);
  for (const RunRecord& r : rows) {
    const bool redo =
        r.run_id == 2 || r.run_id == 9 || r.run_id == 16 || r.run_id == 7 || r.run_id == 21;
    if (kept.count(r.run_id) && !redo) {
      EXPECT_EQ(r.message, "kept") << "stored run " << r.run_id << " was run again";
    } else {
      std::string diff;
      EXPECT_TRUE(SameBits(r, all[static_cast<std::size_t>(r.run_id)], &diff))
          << "run " << r.run_id << ": " << diff;
    }
  }
}

TEST(Runner, ADifferentCampaignOnAnExistingStoreIsRefused) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string out = Temp("store.db");
  (void)RunCampaign(c, Options(out, 2));
  const auto before = Rows(out);
  CampaignSpec other = c;
  other.seed = 8;
  other.text += "\n# changed\n";
  other.hash = Fnv1a64(other.text + '\0' + other.scenario_text);
  EXPECT_THROW((void)RunCampaign(other, Options(out, 2)), StoreError);
  ExpectSameRows(before, Rows(out));
}

TEST(Runner, InjectedFaultsAreRecordedAndTheRestComplete) {
  CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  c.faults.throw_runs = {3};
  c.faults.nan_runs = {5};
  c.faults.hang_runs = {7};
  c.wall_budget_s = 0.5;
  const std::string out = Temp("faults.db");
  const RunnerSummary s = RunCampaign(c, Options(out, 2));
  EXPECT_EQ(s.executed, c.runs);
  const auto rows = Rows(out);
  ASSERT_EQ(static_cast<long>(rows.size()), c.runs);
  EXPECT_EQ(rows[3].status, "error");
  EXPECT_NE(rows[3].message.find("injected fault"), std::string::npos);
  EXPECT_EQ(rows[5].status, "non_finite");
  EXPECT_NE(rows[5].message.find("non-finite"), std::string::npos);
  EXPECT_EQ(rows[7].status, "timeout");
  EXPECT_NE(rows[7].message.find("wall-clock budget"), std::string::npos);
  int ok = 0;
  for (const RunRecord& r : rows) ok += r.status == "ok";
  EXPECT_GE(ok, c.runs - 4);
}

TEST(Runner, ARunThatCrashesTheProcessIsRecordedAfterARestart) {
  const std::string dir = TestDir();
  std::filesystem::copy_file(kData + "mc-scenario.yaml", dir + "/mc-scenario.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  std::ifstream in(kData + "mc-campaign.yaml");
  std::stringstream text;
  text << in.rdbuf() << "test_faults: {crash: [4]}\n";
  const std::string camp = dir + "/crash-campaign.yaml";
  std::ofstream(camp) << text.str();
  const std::string out = Temp("crash.db");
  // First start: run 4 aborts the whole process.
  EXPECT_NE(Cli("mc " + camp + " --out " + out + " --threads 1 --quiet >/dev/null 2>&1"), 0);
  // Restart: run 4 is found in flight, re-run in a child, confirmed and recorded as crashed;
  // the campaign completes.
  EXPECT_EQ(Cli("mc " + camp + " --out " + out + " --threads 2 --quiet >/dev/null 2>&1"), 0);
  const auto rows = Rows(out);
  ASSERT_EQ(rows.size(), 24u);
  EXPECT_EQ(rows[4].status, "crashed");
  for (const RunRecord& r : rows) {
    if (r.run_id != 4) {
      EXPECT_NE(r.status, "crashed");
    }
  }
}

TEST(Runner, KilledAndResumedEqualsUninterrupted) {
  const std::string camp = LongCampaign("long", 1000);
  const std::string whole = Temp("whole.db"), killed = Temp("killed.db");
  ASSERT_EQ(Cli("mc " + camp + " --out " + whole + " --threads 2 --quiet >/dev/null"), 0);
  // Start, SIGKILL mid-campaign (after the first batches are committed), resume.
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "mc", camp.c_str(), "--out", killed.c_str(), "--threads",
          "2", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  WaitForRows(killed);  // the first batch is committed: the kill lands mid-campaign
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status));
  const long stored_at_kill =
      std::filesystem::exists(killed) ? static_cast<long>(Rows(killed).size()) : 0;
  EXPECT_LT(stored_at_kill, 1000);  // it really was interrupted
  ASSERT_EQ(Cli("mc " + camp + " --out " + killed + " --threads 2 --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(whole), Rows(killed));
}

TEST(Runner, SigintStopsDispatchingKeepsWhatFinishedAndSaysHowToResume) {
  const std::string camp = LongCampaign("int", 2000), out = Temp("int.db"), err = Temp("int.err");
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 2);
    execl(WINGMAN_BINARY, WINGMAN_BINARY, "mc", camp.c_str(), "--out", out.c_str(), "--threads",
          "2", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  WaitForRows(out);
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 3);
  std::ifstream e(err);
  std::stringstream msg;
  msg << e.rdbuf();
  EXPECT_NE(msg.str().find("Resume with:"), std::string::npos) << msg.str();
  EXPECT_NE(msg.str().find("--out '" + out + "'"), std::string::npos) << msg.str();
  const auto rows = Rows(out);
  EXPECT_GT(rows.size(), 0u);
  EXPECT_LT(rows.size(), 2000u);
  for (const RunRecord& r : rows) EXPECT_EQ(r.status, "ok") << r.run_id;
}

#ifdef WINGMAN_MPIEXEC
// A worker rank killed mid-campaign (SIGKILL, through the WINGMAN_TEST_MPI_KILL hook: rank 2
// dies when handed its second batch of run ids, after sending one: early, so that a loaded
// machine cannot let rank 1 finish the campaign first): Open MPI ends the job, rank 0 commits
// what it received and says so, the job exits nonzero, and a resume without MPI completes the
// campaign with the rows of an uninterrupted run.
TEST(Runner, MpiRankKilledStopsTheJobResumably) {
  const std::string mpi = Temp("killed.db"), threaded = Temp("threaded.db"), err = Temp("err");
  const std::string camp = kData + "mc-campaign.yaml";
  ASSERT_EQ(Cli("mc " + camp + " --out " + threaded + " --threads 2 --quiet >/dev/null"), 0);
  const std::string cmd = std::string(
                              "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
                              "WINGMAN_TEST_MPI_KILL=2:1 ") +
                          WINGMAN_MPIEXEC + " --oversubscribe -np 3 " + WINGMAN_BINARY + " mc " +
                          camp + " --out " + mpi + " --mpi >/dev/null 2>" + err;
  const int rc = std::system(cmd.c_str());
  std::ifstream in(err);
  std::stringstream text;
  text << in.rdbuf();
  const std::string said = text.str();
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) != 0) << cmd << "\n" << said;
  EXPECT_NE(said.find("wingman mc --mpi: the MPI job was stopped before the campaign finished"),
            std::string::npos)
      << said;
  EXPECT_NE(said.find("In flight and not stored (run again on resume): run"), std::string::npos)
      << said;
  EXPECT_NE(said.find("Resume with the same command, or without MPI:\n  wingman mc '" + camp +
                      "' --out '" + mpi + "'"),
            std::string::npos)
      << said;
  const std::size_t stored = Rows(mpi).size();
  EXPECT_GE(stored, 1u);  // rank 2's result, at least
  EXPECT_LT(stored, 24u);
  // The store is whole: every row's checksum, SQLite's check.
  EXPECT_EQ(Cli("verify " + mpi + " --replay 0 >/dev/null"), 0);
  ASSERT_EQ(Cli("mc " + camp + " --out " + mpi + " --quiet >/dev/null"), 0);
  ExpectSameRows(Rows(threaded), Rows(mpi));
}
#endif

}  // namespace
}  // namespace wingman::mc
