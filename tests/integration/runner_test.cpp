// The campaign runner's determinism: the same rows at one and two threads, on every SIMD
// path, flown side by side or alone, in shards merged, replayed, and under MPI.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "campaign_runs.h"
#include "wingman/mc/runner.h"
#include "wingman/simd.h"

namespace wingman::mc {
namespace {

TEST(Runner, OneAndTwoThreadsGiveTheSameBits) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string one = Temp("one.db"), two = Temp("two.db");
  const RunnerSummary s1 = RunCampaign(c, Options(one, 1));
  const RunnerSummary s2 = RunCampaign(c, Options(two, 2));
  EXPECT_EQ(s1.executed, c.runs);
  EXPECT_EQ(s2.executed, c.runs);
  const auto a = Rows(one), b = Rows(two);
  ASSERT_EQ(static_cast<long>(a.size()), c.runs);
  ExpectSameRows(a, b);
  int ok = 0;
  std::size_t events = 0;
  for (const RunRecord& r : a) {
    ok += r.status == "ok";
    events += r.events.size();
    EXPECT_FALSE(r.pairs.empty());
  }
  EXPECT_GT(ok, 20);
  EXPECT_GT(events, 0u);  // the rows compared above carry events
  // Running the same command again resumes: nothing left to do.
  const RunnerSummary again = RunCampaign(c, Options(two, 2));
  EXPECT_EQ(again.executed, 0);
  EXPECT_EQ(again.skipped, c.runs);
}

// The store of a campaign flown on each SIMD path this CPU runs, at 2 threads: the same rows.
TEST(Runner, EverySimdPathStoresTheSameBits) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const SimdPath active = ActiveSimdPath();
  SetSimdPath(SimdPath::kScalar);
  const std::string scalar = Temp("simd-scalar.db");
  ASSERT_EQ(RunCampaign(c, Options(scalar, 2)).executed, c.runs);
  const auto want = Rows(scalar);
  for (SimdPath p : SupportedSimdPaths()) {
    if (p == SimdPath::kScalar) continue;
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    const std::string db = Temp(std::string("simd-") + SimdPathName(p) + ".db");
    ASSERT_EQ(RunCampaign(c, Options(db, 2)).executed, c.runs);
    ExpectSameRows(want, Rows(db));
  }
  SetSimdPath(active);
}

// Runs flown side by side (ExecuteRuns: one SimulateBatch, its lanes shared) give each run's
// record flown alone, on every SIMD path (runs leaving a batch early: Lanes.RunsSideBySide...).
TEST(Runner, RunsFlownSideBySideAreTheRunsFlownAlone) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const RunContext ctx = MakeRunContext(c);
  // The campaign's runs do fly together (else this would compare ExecuteRun with itself).
  EXPECT_TRUE(
      FlyTogether(SampleRun(c, ctx.lhs, 0).scenario, SampleRun(c, ctx.lhs, 5).scenario, ctx.plant));
  std::vector<long> ids(c.runs);
  for (long i = 0; i < c.runs; ++i) ids[i] = i;
  const SimdPath active = ActiveSimdPath();
  for (SimdPath p : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(p));
    SetSimdPath(p);
    std::vector<RunRecord> alone;
    for (long id : ids) alone.push_back(ExecuteRun(c, ctx, id));
    const std::vector<RunRecord> together = ExecuteRuns(c, ctx, ids);
    ExpectSameRows(alone, together);
  }
  SetSimdPath(active);
}

TEST(Runner, ShardsMergedEqualTheWholeCampaign) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string whole = Temp("whole.db"), s1 = Temp("s1.db"), s2 = Temp("s2.db"),
                    s3 = Temp("s3.db"), merged = Temp("merged.db");
  (void)RunCampaign(c, Options(whole, 2));
  for (int k = 1; k <= 3; ++k) {
    RunnerOptions o = Options(k == 1 ? s1 : k == 2 ? s2 : s3, 1);
    o.shard_k = k;
    o.shard_n = 3;
    const RunnerSummary s = RunCampaign(c, o);
    EXPECT_EQ(s.planned, c.runs / 3);
  }
  const std::string cmd = std::string(WINGMAN_BINARY) + " merge " + merged + " " + s1 + " " + s2 +
                          " " + s3 + " >/dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  ExpectSameRows(Rows(whole), Rows(merged));
  // Duplicates are refused and the output is never overwritten.
  const std::string dup = Temp("dup.db");
  const std::string twice =
      std::string(WINGMAN_BINARY) + " merge " + dup + " " + s1 + " " + s1 + " 2>/dev/null";
  EXPECT_NE(std::system(twice.c_str()), 0);
  const std::string again =
      std::string(WINGMAN_BINARY) + " merge " + merged + " " + s1 + " 2>/dev/null";
  EXPECT_NE(std::system(again.c_str()), 0);
  ExpectSameRows(Rows(whole), Rows(merged));
}

TEST(Runner, ReplayReproducesAStoredRunBitwise) {
  const std::string out = Temp("replay.db");
  ASSERT_EQ(Cli("mc " + kData + "mc-campaign.yaml --out " + out + " --quiet >/dev/null"), 0);
  EXPECT_EQ(Cli("replay " + out + " --run 11 >/dev/null"), 0);
  EXPECT_EQ(Cli("replay " + out + " --run 999 >/dev/null 2>&1"), 2);
}

#ifdef WINGMAN_MPIEXEC
TEST(Runner, MpiModeEqualsThreadedMode) {
  const std::string mpi = Temp("mpi.db"), threaded = Temp("threaded.db");
  const std::string camp = kData + "mc-campaign.yaml";
  ASSERT_EQ(Cli("mc " + camp + " --out " + threaded + " --threads 2 --quiet >/dev/null"), 0);
  // Two local ranks (rank 0 dispatches, rank 1 runs); root needs OpenMPI's consent.
  const std::string cmd =
      std::string("OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 ") + WINGMAN_MPIEXEC +
      " --oversubscribe -np 2 " + WINGMAN_BINARY + " mc " + camp + " --out " + mpi +
      " --mpi >/dev/null";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd;
  ExpectSameRows(Rows(threaded), Rows(mpi));
}
#endif

}  // namespace
}  // namespace wingman::mc
