#include "sensitivity_command.h"

#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "store_fault.h"
#include "wingman/analysis/sensitivity.h"
#include "wingman/mc/store.h"

namespace wingman::cli {

int RunSensitivity(const SensitivityArgs& a) {
  namespace fs = std::filesystem;
  analysis::SensitivityOptions o;
  o.out = a.out;
  o.metric = a.metric;
  o.requirement = a.requirement;
  o.n = a.runs;
  o.seed = a.seed;
  o.threads = a.threads;
  o.progress = !a.quiet;
  o.sobol.first = analysis::ParseEstimator(a.first);
  o.sobol.total = analysis::ParseEstimator(a.total);
  o.sobol.bootstrap = a.bootstrap;
  nlohmann::json result;
  try {
    const mc::CampaignSpec c = mc::LoadCampaign(a.campaign);
    result = analysis::RunSensitivity(c, o);
  } catch (const mc::StoreWriteError& e) {
    return ReportStoreFault("wingman sensitivity", e);
  } catch (const std::invalid_argument& e) {
    std::cerr << "wingman sensitivity: " << e.what() << "\n";
    return 2;
  } catch (const analysis::UndefinedOutput& e) {
    std::cerr << "wingman " << e.what() << "\n";
    return 2;
  }
  // Written whole, then renamed: a reader sees the last result or this one.
  const fs::path path = fs::path(a.out) / "result.json";
  const fs::path tmp = fs::path(a.out) / "result.json.tmp";
  {
    std::ofstream f(tmp, std::ios::trunc);
    f << result.dump(1) << "\n";
    f.close();
    if (!f) return ReportStoreFault("wingman sensitivity", mc::OutputFault(tmp.string(), errno));
  }
  fs::rename(tmp, path);
  std::printf("Sobol indices of %s over %zu inputs: N = %ld, %ld runs; %s 95 %% intervals\n",
              result["what"].get<std::string>().c_str(), result["inputs"].size(), a.runs,
              result["runs"].get<long>(), result["interval"].get<std::string>().c_str());
  std::printf("first order: %s, total order: %s\n", a.first.c_str(), a.total.c_str());
  std::printf("%-34s %-23s %-23s\n", "input", "S1 [95 %]", "ST [95 %]");
  for (const auto& x : result["inputs"]) {
    std::printf(
        "%-34s %6.3f [%6.3f, %6.3f] %6.3f [%6.3f, %6.3f]\n", x["input"].get<std::string>().c_str(),
        x["first"].get<double>(), x["first_lower"].get<double>(), x["first_upper"].get<double>(),
        x["total"].get<double>(), x["total_lower"].get<double>(), x["total_upper"].get<double>());
  }
  std::printf("sum of S1 %.3f; mean %.6g, variance %.6g\n%s\n", result["sum_first"].get<double>(),
              result["mean"].get<double>(), result["variance"].get<double>(),
              path.string().c_str());
  return 0;
}

}  // namespace wingman::cli
