// Loads a scenario, flies it, and prints the closest approach: the library used on its own.
// With a tuning job as a second argument, also loads it and evaluates its initial candidate
// on its first training run (wingman::montecarlo and wingman::tuner from the installed package).
#include <cstdio>

#include "wingman/config.h"
#include "wingman/sim.h"
#include "wingman/tune/tuner.h"

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr, "usage: %s SCENARIO.yaml [TUNING_JOB.yaml]\n", argv[0]);
    return 2;
  }
  try {
    const wingman::ScenarioSpec spec = wingman::LoadScenarioFile(argv[1]);
    const wingman::RunResult r = wingman::Simulate(spec, wingman::Prepare(spec));
    std::printf("%s: %s, min separation %.2f m\n", spec.name.c_str(),
                wingman::RunStatusName(r.status), r.metrics.min_separation.min_m);
    if (argc == 3) {
      const wingman::tune::TuningJob job = wingman::tune::LoadTuningJob(argv[2]);
      std::vector<double> initial;
      for (const auto& p : job.parameters) initial.push_back(p.initial);
      const auto b = wingman::tune::Evaluator(job, 1).Evaluate({initial}, 0, 1);
      std::printf("%s: %zu parameters, run 0 objective %.6g\n", job.name.c_str(),
                  job.parameters.size(), b[0].objective);
    }
    return r.status == wingman::RunStatus::kOk ? 0 : 1;
  } catch (const wingman::ConfigError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
}
