// The shipped certified configs (configs/tuned/) fly their certification again: a sample of
// runs, taken from the certification store when the config was shipped
// (scripts/tuned-sample.py), must come out with the same status, the same metrics bit for
// bit and the same events. A change that moves them moves what was signed off.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "wingman/mc/runner.h"

namespace wingman::mc {
namespace {

// RUN NAME=VALUE lines; values as their text.
std::map<long, std::map<std::string, std::string>> ReadSample(const std::string& path) {
  std::map<long, std::map<std::string, std::string>> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream is(line);
    long run = 0;
    std::string pair;
    is >> run >> pair;
    const std::size_t eq = pair.find('=');
    out[run][pair.substr(0, eq)] = pair.substr(eq + 1);
  }
  return out;
}

bool SameDouble(double a, const std::string& text) {
  const double b = std::strtod(text.c_str(), nullptr);  // hexadecimal floats and nan
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::memcmp(&a, &b, sizeof a) == 0;
}

TEST(Tuned, ShippedCertifiedConfigsFlyTheirCertificationsBits) {
  const std::filesystem::path src = WINGMAN_SOURCE_DIR;
  int configs = 0;
  for (const auto& entry : std::filesystem::directory_iterator(src / "configs/tuned")) {
    if (entry.path().extension() != ".yaml") continue;
    const std::string name = entry.path().stem().string();
    SCOPED_TRACE(name);
    const auto sample = ReadSample((src / "tests/data/tuned" / (name + ".sample")).string());
    ASSERT_GE(sample.size(), 10u) << "no sample of " << name << " in tests/data/tuned/";
    const CampaignSpec c = LoadCampaign(entry.path().string());
    const RunContext ctx = MakeRunContext(c);
    for (const auto& [run, want] : sample) {
      SCOPED_TRACE("run " + std::to_string(run));
      const RunRecord r = ExecuteRun(c, ctx, run);
      EXPECT_EQ(r.status, want.at("status"));
      for (std::size_t k = 0; k < kMetricColumns.size(); ++k) {
        EXPECT_TRUE(SameDouble(r.metrics[k], want.at(kMetricColumns[k])))
            << kMetricColumns[k] << ": " << r.metrics[k] << " vs " << want.at(kMetricColumns[k]);
      }
      std::map<std::string, int> kinds;
      for (const EventRow& e : r.events) ++kinds["events." + e.kind];
      for (const auto& [key, value] : want) {
        if (key.rfind("events.", 0) == 0) {
          EXPECT_EQ(kinds[key], std::stoi(value)) << key;
        }
      }
      for (const auto& [key, n] : kinds) EXPECT_TRUE(want.count(key)) << key << " " << n;
    }
    ++configs;
  }
  EXPECT_GE(configs, 1);
}

}  // namespace
}  // namespace wingman::mc
