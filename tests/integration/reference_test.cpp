// Bit-for-bit regression guard for optimisations: the metrics of the paper scenarios and of a
// small campaign must stay exactly those recorded in tests/data/reference-metrics.txt.
// After an intended change of behaviour, regenerate it with
//   WINGMAN_UPDATE_REFERENCE=1 ./build/tests/wingman_integration_tests --gtest_filter='Reference.*'
// and say why in the commit.

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>

#include "wingman/config.h"
#include "wingman/mc/runner.h"
#include "wingman/simd.h"

namespace wingman::mc {
namespace {

std::string Hex(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

// One line a value, `CASE COLUMN=VALUE` (the store's column names, the values in C's exact %a
// hexadecimal): a diff of the reference names the case and the metric that moved.
std::string Lines(const std::string& name, const RunRecord& r) {
  std::string s = name + " status=" + r.status + "\n";
  for (std::size_t k = 0; k < r.metrics.size(); ++k) {
    s += name + " " + kMetricColumns[k] + "=" + Hex(r.metrics[k]) + "\n";
  }
  return s;
}

std::string Current() {
  const std::string src = WINGMAN_SOURCE_DIR;
  std::string out;
  for (const char* f : {"pid-formation.yaml", "apf-2d-nofly.yaml", "apf-3d-moving-obstacle.yaml"}) {
    const ScenarioSpec s = LoadScenarioFile(src + "/configs/paper/" + f);
    out += Lines(f, MakeRecord(0, s, Simulate(s, Prepare(s)), 0.0, "{}"));
  }
  const CampaignSpec c = LoadCampaign(src + "/tests/data/mc-campaign.yaml");
  const RunContext ctx = MakeRunContext(c);
  for (long run = 0; run < c.runs; ++run) {
    const RunRecord r = ExecuteRun(c, ctx, run);
    out += Lines("mc-campaign/" + std::to_string(run), r);
  }
  return out;
}

// On every SIMD path this machine runs (wingman/simd.h): the paths must agree bit for bit.
TEST(Reference, MetricsAreBitIdenticalToTheRecordedOnes) {
  const std::string path = std::string(WINGMAN_SOURCE_DIR) + "/tests/data/reference-metrics.txt";
  const SimdPath active = ActiveSimdPath();
  if (std::getenv("WINGMAN_UPDATE_REFERENCE")) {
    SetSimdPath(SimdPath::kScalar);
    std::ofstream(path) << Current();
    std::cout << "reference rewritten: " << path << "\n";
  }
  std::ifstream in(path);
  ASSERT_TRUE(in) << "missing " << path;
  std::stringstream want;
  want << in.rdbuf();
  ASSERT_GE(SupportedSimdPaths().size(), 2u);  // scalar and SSE2 at least (x86-64)
  for (SimdPath simd : SupportedSimdPaths()) {
    SCOPED_TRACE(SimdPathName(simd));
    SetSimdPath(simd);
    const std::string now = Current();
    std::istringstream a(want.str()), b(now);
    std::string la, lb;
    int line = 0;
    while (std::getline(a, la)) {
      ++line;
      ASSERT_TRUE(std::getline(b, lb)) << "fewer lines than the reference";
      EXPECT_EQ(la, lb) << "line " << line;
    }
    EXPECT_FALSE(std::getline(b, lb)) << "more lines than the reference";
  }
  SetSimdPath(active);
}

}  // namespace
}  // namespace wingman::mc
