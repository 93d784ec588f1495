// Tuning throughput: batch evaluations per minute of the shipped 12-parameter job (64
// training runs of the 2D no-fly campaign per evaluation) at 1 and 2 threads. The parallel
// efficiency is evals_per_min at 2 threads / (2 x at 1 thread). Evaluations to converge
// come from running the job itself (docs/PERFORMANCE.md).

#include <benchmark/benchmark.h>

#include "wingman/tune/tuner.h"

namespace wingman::tune {
namespace {

void BM_TuningBatch(benchmark::State& state) {
  const TuningJob job =
      LoadTuningJob(std::string(WINGMAN_SOURCE_DIR) + "/configs/tuning/apf-2d-gains.yaml");
  const Evaluator ev(job, static_cast<int>(state.range(0)));
  std::vector<double> values;
  for (const Parameter& p : job.parameters) values.push_back(p.initial);
  long evaluations = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ev.Evaluate({values}, 0, job.training_runs).front().objective);
    ++evaluations;
  }
  state.counters["evals_per_min"] =
      benchmark::Counter(60.0 * static_cast<double>(evaluations), benchmark::Counter::kIsRate);
  state.counters["runs_per_s"] = benchmark::Counter(
      static_cast<double>(evaluations * job.training_runs), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TuningBatch)->Arg(1)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(2);

}  // namespace
}  // namespace wingman::tune
