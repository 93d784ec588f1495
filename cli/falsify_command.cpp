#include "falsify_command.h"

#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "store_fault.h"
#include "wingman/analysis/falsify.h"
#include "wingman/config.h"
#include "wingman/mc/store.h"

namespace wingman::cli {
namespace {

std::string Num(double v, int precision = 4) {
  std::ostringstream s;
  s << std::setprecision(precision) << v;
  return s.str();
}

/// "1/p = 3333 runs (95 %: 1136 to 14493)", from p's Clopper-Pearson interval.
std::string ExpectedRuns(const analysis::Baseline& b) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(0);
  if (b.failures == 0) {
    s << "none in " << b.runs << "; p <= " << Num(b.p_upper, 3)
      << " (Clopper-Pearson 95 %), so on average at least 1/p = " << 1.0 / b.p_upper
      << " runs to a first failure";
  } else {
    s << "first failure after " << b.first_failure << " runs; " << b.failures << " in " << b.runs
      << ": p = " << Num(b.p, 3) << " [" << Num(b.p_lower, 3) << ", " << Num(b.p_upper, 3)
      << "], expected 1/p = " << 1.0 / b.p << " runs to a first failure (95 %: " << 1.0 / b.p_upper
      << " to " << 1.0 / b.p_lower << ")";
  }
  return s.str();
}

int Falsify(const FalsifyArgs& a) {
  const mc::CampaignSpec c = mc::LoadCampaign(a.campaign);
  analysis::FalsifyOptions opt;
  opt.requirement = a.requirement;
  opt.budget = a.runs;
  opt.seed = a.seed;
  opt.method = a.method;
  opt.top = a.top;
  opt.threads = a.threads;
  opt.progress = !a.quiet;
  opt.out_dir = a.out;
  opt.baseline_store = a.baseline;
  const analysis::FalsifyResult r = analysis::Falsify(c, opt);
  std::cout << "falsify " << c.name << ", requirement " << a.requirement << ": " << r.requirement
            << "\n";
  std::cout << "  search (" << (a.method == "cem" ? "cross-entropy" : "CMA-ES") << ", "
            << r.restarts.size() << (r.restarts.size() == 1 ? " start): " : " starts): ")
            << r.evaluations << " runs (" << r.flown << " flown, " << r.reused
            << " read back from the store); ";
  if (r.first_failure > 0) {
    std::cout << "first failure after " << r.first_failure << " runs (run " << r.first_failure - 1
              << "), " << r.failures << " failures; least margin " << Num(r.best_margin) << " (run "
              << r.best_run << ")\n";
  } else {
    std::cout << "no failure; least margin " << Num(r.best_margin) << " (run " << r.best_run
              << ")\n";
  }
  if (r.has_baseline) {
    std::cout << "  random sampling (the campaign's own runs, " << r.baseline.source
              << "): " << ExpectedRuns(r.baseline) << "\n";
    if (r.first_failure > 0 && r.baseline.failures > 0) {
      std::cout << "  runs to a first failure: falsify " << r.first_failure
                << ", random sampling on average " << Num(1.0 / r.baseline.p) << " ("
                << Num(1.0 / r.baseline.p / static_cast<double>(r.first_failure), 3)
                << " times as many)\n";
    }
  }
  if (!r.top.empty()) {
    std::cout << "  the " << r.top.size()
              << " most likely distinct failures (log density of the draws; a random run's "
                 "median "
              << Num(r.typical_log_density) << "):\n";
    for (std::size_t k = 0; k < r.top.size(); ++k) {
      const analysis::Failure& f = r.top[k];
      std::cout << "    " << k + 1 << ". run " << f.run << "  log density " << Num(f.log_density)
                << "  margin " << Num(f.margin) << "  " << f.signature << "  " << f.scenario_file
                << "\n";
    }
    std::cout << "  fly one: wingman sim " << r.top[0].scenario_file
              << "; check it: wingman replay " << a.out << "/runs.db --run " << r.top[0].run
              << "\n";
  }
  std::cout << "  wrote " << a.out << "/result.json\n";
  return r.first_failure > 0 ? 0 : 1;
}

}  // namespace

int RunFalsify(const FalsifyArgs& a) {
  try {
    return Falsify(a);
  } catch (const analysis::FalsifyInputError& e) {
    std::cerr << "wingman falsify: " << e.what() << "\n";
    return 2;
  } catch (const mc::StoreError& e) {
    return ReportStoreFault("wingman falsify", e);
  }
}

}  // namespace wingman::cli
