// libFuzzer target over the three config loaders, from an in-memory YAML text: no file is
// read per input and nothing is simulated. The first byte picks the loader (scenario,
// campaign, tuning job); the rest is the text. A bad input must end in a ConfigError: any
// other exception (a message without a place), a crash, a hang or a sanitizer report is a
// finding. Campaigns are parsed against the test scenario, tuning jobs against the test
// campaign (both read once at start-up).

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <string>

#include "wingman/config.h"
#include "wingman/mc/campaign.h"
#include "wingman/tune/job.h"

namespace {

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const std::string& BaseScenarioText() {
  static const std::string text = Slurp(WINGMAN_SOURCE_DIR "/tests/data/mc-scenario.yaml");
  return text;
}

const wingman::mc::CampaignSpec& BaseCampaign() {
  static const wingman::mc::CampaignSpec c =
      wingman::mc::ParseCampaign(Slurp(WINGMAN_SOURCE_DIR "/tests/data/mc-campaign.yaml"),
                                 "mc-campaign.yaml", "mc-scenario.yaml", BaseScenarioText());
  return c;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  (void)BaseCampaign();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    switch (data[0] % 3) {
      case 0:
        (void)wingman::ParseScenario(text, "fuzz-scenario.yaml");
        break;
      case 1:
        (void)wingman::mc::ParseCampaign(text, "fuzz-campaign.yaml", "mc-scenario.yaml",
                                         BaseScenarioText());
        break;
      default:
        (void)wingman::tune::ParseTuningJob(text, "fuzz-job.yaml", BaseCampaign());
        break;
    }
  } catch (const wingman::ConfigError&) {
    // refused with its place: what a bad input must do
  }
  return 0;
}
