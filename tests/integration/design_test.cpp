// The unit cube (a campaign as a function of a point) and the requirement margins that
// falsify, estimate and sensitivity build on; the store of flown points and its resume.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <vector>

#include "campaign_runs.h"
#include "wingman/mc/design.h"
#include "wingman/random.h"

namespace wingman::mc {
namespace {

TEST(UnitCube, HasOneCoordinatePerDrawAndABlockPerGenerator) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const UnitCube cube = UnitCubeOf(c);
  ASSERT_EQ(cube.groups.size(), 7u);
  EXPECT_EQ(cube.groups[0].name, "schedule[0].time_s");
  EXPECT_EQ(cube.groups[4].name, "schedule[0].shape");
  EXPECT_EQ(cube.groups[4].size, 1);
  EXPECT_EQ(cube.groups[6].name, "generators.manoeuvres");
  EXPECT_EQ(cube.groups[6].offset, 6);
  EXPECT_EQ(cube.groups[6].size, 1 + kManoeuvreCoordinates * 1);
  EXPECT_EQ(cube.dims, 10);
}

// A point made of the uniforms the run's own streams give (no Latin hypercube, no generator)
// samples the run itself: the cube is the campaign's distribution, coordinate by coordinate.
TEST(UnitCube, ThePointOfARunsOwnDrawsSamplesThatRun) {
  CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  c.latin_hypercube = false;
  c.manoeuvres.reset();
  const LatinHypercube lhs = MakeLatinHypercube(c);
  for (long run : {0L, 3L, 11L}) {
    std::vector<double> u;
    for (std::size_t di = 0; di < c.dispersions.size(); ++di) {
      RandomStream r(c.seed, static_cast<std::uint64_t>(run), kStreamDispersionBase + di);
      const Distribution d = c.dispersions[di].dist;
      const bool closed = d == Distribution::kChoice || d == Distribution::kUniformInt;
      u.push_back(closed ? r.Uniform() : r.UniformOpen());
    }
    const SampledRun a = SampleRun(c, lhs, run), b = SampleRun(c, lhs, run, {}, u);
    nlohmann::json ja = nlohmann::json::parse(a.dispersed_json),
                   jb = nlohmann::json::parse(b.dispersed_json);
    ASSERT_TRUE(jb.contains("unit"));
    EXPECT_EQ(UnitOf(b.dispersed_json), u);
    jb.erase("unit");
    EXPECT_EQ(ja, jb) << "run " << run;
    EXPECT_EQ(b.scenario.random_run, static_cast<std::uint64_t>(run));
  }
  EXPECT_THROW((void)SampleRun(c, lhs, 0, {}, std::vector<double>{0.5}), std::invalid_argument);
  EXPECT_THROW((void)SampleRun(c, lhs, 0, {}, std::vector<double>(6, 1.0)), std::invalid_argument);
}

// The generator's block: its count is the block's first coordinate, each entry a fixed slice.
TEST(UnitCube, AGeneratorReadsItsCountAndEachEntrysSlice) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const LatinHypercube lhs = MakeLatinHypercube(c);
  std::vector<double> u(10, 0.5);
  u[6] = 0.25;  // count in [0, 1]: 0
  const std::size_t base = SampleRun(c, lhs, 0, {}, u).scenario.schedule.size();
  u[6] = 0.75;  // 1 manoeuvre, at time 18 + 7 * 0.1
  u[7] = 0.1;
  const ScenarioSpec s = SampleRun(c, lhs, 0, {}, u).scenario;
  ASSERT_EQ(s.schedule.size(), base + 1);
  bool found = false;
  for (const ScheduleEntry& e : s.schedule) found = found || std::abs(e.time_s - 18.7) < 1e-12;
  EXPECT_TRUE(found);
}

/// Points of the test campaign's cube, from a fixed stream.
std::vector<std::vector<double>> Points(const UnitCube& cube, int n) {
  std::vector<std::vector<double>> pts;
  RandomStream r(99, 0, 0);
  for (int i = 0; i < n; ++i) {
    std::vector<double> p;
    for (int d = 0; d < cube.dims; ++d) p.push_back(r.UniformOpen());
    pts.push_back(p);
  }
  return pts;
}

// Flown points are stored, replay bit for bit at their point, and a second flyer of the same
// store reads them back instead of flying; a store of other points is refused.
TEST(PointFlyer, StoresItsPointsAndResumesFromThem) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  const std::string path = Temp("points.db");
  std::vector<RunRecord> first;
  std::vector<std::vector<double>> pts;
  {
    PointFlyer f(c, {path, "estimate", "seed 1", 2, false});
    pts = Points(f.cube(), 12);
    first = f.Fly(0, pts, "test");
    EXPECT_EQ(f.flown(), 12);
    const RunRecord again = ExecuteRun(c, f.context(), 5, "", {}, UnitOf(first[5].dispersed_json));
    std::string diff;
    EXPECT_TRUE(SameBits(first[5], again, &diff)) << diff;
  }
  {
    PointFlyer f(c, {path, "estimate", "seed 1", 1, false});
    std::vector<std::vector<double>> more = pts;
    more.push_back(pts[0]);
    const std::vector<RunRecord> back = f.Fly(0, more, "test");
    EXPECT_EQ(f.reused(), 12);
    EXPECT_EQ(f.flown(), 1);
    ExpectSameRows(std::vector<RunRecord>(back.begin(), back.begin() + 12), first);
    // The same point under another run id: other disturbance streams, another run.
    std::string diff;
    EXPECT_FALSE(SameBits(back[12], first[0], &diff));
    std::vector<std::vector<double>> other = pts;
    other[3][0] = 0.123;
    EXPECT_THROW((void)f.Fly(0, other, "test"), StoreError);
  }
  EXPECT_THROW(PointFlyer(c, {path, "estimate", "seed 2", 1, false}), StoreError);
  EXPECT_THROW(PointFlyer(c, {path, "falsify", "seed 1", 1, false}), StoreError);
}

// The margin of every requirement kind agrees in sign with whether the run violates it.
TEST(Margin, AgreesInSignWithTheViolation) {
  const CampaignSpec c = LoadCampaign(kData + "mc-campaign.yaml");
  PointFlyer f(c, {Temp("margin.db"), "estimate", "", 2, false});
  const std::vector<RunRecord> runs = f.Fly(0, Points(f.cube(), 24), "test");
  std::vector<Requirement> reqs;
  for (const char* e :
       {"collision", "separation_below_threshold", "formation_unreached", "failed", "stalled"}) {
    reqs.push_back(EventRequirement(e));
  }
  Requirement sep;
  sep.metric = "min_separation_m";
  sep.min = 40;
  reqs.push_back(sep);
  Requirement leader = EventRequirement("separation_below_threshold");
  leader.select.pair = "leader-follower";
  reqs.push_back(leader);
  int violated = 0, kept = 0;
  for (const Requirement& q : reqs) {
    for (const RunRecord& r : runs) {
      const double m = Margin(q, f.context().base, r);
      const bool v = Violates(q, f.context().base, r);
      EXPECT_EQ(v, !(m > 0)) << q.metric << " run " << r.run_id << " margin " << m;
      (v ? violated : kept)++;
    }
  }
  EXPECT_GT(violated, 0);  // the test sees both signs
  EXPECT_GT(kept, 0);
  // The separation margin is the least pair separation minus the threshold (30 m).
  const Requirement q = EventRequirement("separation_below_threshold");
  const double m = Margin(q, f.context().base, runs[0]);
  if (m > 0) {
    EXPECT_NEAR(m, runs[0].metrics[MetricIndex("min_separation_m")] - 30.0, 1e-9);
  }
  EXPECT_THROW((void)EventRequirement("colision"), std::invalid_argument);
}

}  // namespace
}  // namespace wingman::mc
