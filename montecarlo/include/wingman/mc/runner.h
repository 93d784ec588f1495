#pragma once
/// The campaign runner: run ids over OpenMP threads (dynamic scheduling), each run isolated,
/// results streamed to one writer. Resumable: finished runs are skipped.

#include <atomic>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "wingman/mc/campaign.h"
#include "wingman/mc/store.h"

namespace wingman::mc {

struct RunnerOptions {
  std::string out_path;
  int threads{0};  ///< 0: OpenMP's default (all cores)
  int shard_k{1}, shard_n{1};
  bool rerun_failed{false};  ///< re-run rows whose status is error, crashed or timeout
  double progress_period_s{2.0};
  bool progress{true};
  const std::atomic<bool>* stop{nullptr};  ///< set by a signal: stop dispatching
};

struct RunnerSummary {
  long planned{0};  ///< run ids of this shard
  long skipped{0};  ///< already stored
  long executed{0};
  long failures{0};       ///< executed runs with a status other than ok
  long crashed_found{0};  ///< in-flight runs of a dead process, recorded as crashed
  bool interrupted{false};
  /// MPI mode: run ids handed to a rank whose result never came back because the job was
  /// stopped (a rank died, mpirun was interrupted); not stored, run again by a resume.
  std::vector<long> abandoned;
  double wall_s{0};
};

/// The store metadata of a campaign (and shard).
[[nodiscard]] std::map<std::string, std::string> CampaignMeta(const CampaignSpec& c, int shard_k,
                                                              int shard_n);

/// Opens or creates the store for `c` and runs every run id of the shard that is not stored
/// yet. Throws StoreError when the file holds a different campaign or shard or has another
/// writer, and StoreWriteError (what is stored and how to resume) as soon as the store cannot
/// take a write: no run is flown after that.
RunnerSummary RunCampaign(const CampaignSpec& c, const RunnerOptions& opt);

/// Throws `e` again with StoreFaultMessage's words: how many runs the store at `path` holds
/// (or that none was created), and how to resume.
[[noreturn]] void RethrowStoreFault(const StoreWriteError& e, const std::string& path);

/// What every run of a campaign shares, built once: the Latin-hypercube strata, run 0's
/// scenario and its LQR/ZOH plant (reused by every run whose dispersions leave the plant's
/// inputs alone).
struct RunContext {
  LatinHypercube lhs;
  ScenarioSpec base;
  PreparedPlant plant;
};
[[nodiscard]] RunContext MakeRunContext(const CampaignSpec& c);

/// The store side of a campaign start, shared by the threaded and the MPI runners: opens or
/// creates the store (refusing a different campaign or shard), re-runs in a child process
/// the runs a dead process left in flight, and marks the run ids still to do.
///
/// The shard's run ids are `first + i * stride` for i in [0, size()); one bit per id says
/// whether it is done (stored, or re-run during the start), so memory is 1 bit a run
/// (12.5 kB for 100 000 runs) rather than a list of ids. Read-only once built: runner
/// threads may query it concurrently.
struct PendingRuns {
  std::unique_ptr<Store> store;
  std::string inflight_path;
  long first{0};           ///< the shard's first run id (shard_k - 1)
  long stride{1};          ///< shard_n
  std::vector<bool> done;  ///< [shard index] true: nothing to do for that run id
  long count{0};           ///< run ids still to do (false bits)
  [[nodiscard]] long size() const { return static_cast<long>(done.size()); }
  [[nodiscard]] long RunId(long i) const { return first + i * stride; }
  [[nodiscard]] bool Pending(long i) const { return !done[static_cast<std::size_t>(i)]; }
};
[[nodiscard]] PendingRuns PrepareStore(const CampaignSpec& c, const RunContext& ctx,
                                       const RunnerOptions& opt, RunnerSummary* sum);
/// Stamps the finish time; removes the in-flight file when the campaign was not interrupted.
void FinishStore(PendingRuns& p, const RunnerSummary& sum);

/// One run, isolated: exceptions become status `error`; test faults are applied. The campaign's
/// wall-clock budget cuts a run that takes too long (status timeout). `overrides` are applied
/// to the sampled scenario (SampleRun); with `unit`, the run is sampled at that point of the
/// unit cube (SampleRun), its run id keying only its disturbances.
[[nodiscard]] RunRecord ExecuteRun(const CampaignSpec& c, const RunContext& ctx, long run,
                                   const std::string& trace_path = "",
                                   const std::vector<Override>& overrides = {},
                                   std::span<const double> unit = {});

/// How many runs a thread flies side by side (ExecuteRuns): enough for the paper's five
/// aircraft and four followers to fill AVX-512's eight lanes.
inline constexpr int kRunsPerBatch = 8;

/// ExecuteRun for each of `runs`, the same records bit for bit, flown side by side
/// (SimulateBatch) where they can fly together on the campaign's shared plant: runs with their
/// own plant or a test fault fly alone. A batched run's `wall_s` is its share of the batch's
/// wall time, and its wall-clock budget is the campaign's times the batch's size. With `units`
/// (one per run), each run is sampled at its point of the unit cube.
[[nodiscard]] std::vector<RunRecord> ExecuteRuns(const CampaignSpec& c, const RunContext& ctx,
                                                 std::span<const long> runs,
                                                 const std::vector<Override>& overrides = {},
                                                 std::span<const std::vector<double>> units = {});

/// True when shard k of n (1-based) owns run id `run`.
[[nodiscard]] inline bool InShard(long run, int k, int n) { return run % n == k - 1; }

}  // namespace wingman::mc
