#include "wingman/mc/runner.h"

#include <fcntl.h>
#include <omp.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <thread>

#include "wingman/config.h"
#include "wingman/random.h"

#ifndef WINGMAN_VERSION
#define WINGMAN_VERSION "unknown"
#endif
#ifndef WINGMAN_GIT_REVISION
#define WINGMAN_GIT_REVISION "unknown"
#endif

namespace wingman::mc {
namespace {

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

std::string Host() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

bool SamePlantInputs(const ScenarioSpec& a, const ScenarioSpec& b) {
  const InnerLoopWeights &x = a.weights, &y = b.weights;
  return a.dt_s == b.dt_s && a.airframe.a_lon == b.airframe.a_lon &&
         a.airframe.b_lon == b.airframe.b_lon && a.airframe.a_lat == b.airframe.a_lat &&
         a.airframe.b_lat == b.airframe.b_lat && x.q_elevator == y.q_elevator &&
         x.r_elevator == y.r_elevator && x.q_throttle == y.q_throttle &&
         x.r_throttle == y.r_throttle && x.q_lateral == y.q_lateral && x.r_lateral == y.r_lateral;
}

/// Fixed-size slots (one per thread) holding the run each thread is executing, so that a
/// process that dies mid-run leaves a record of what it was doing.
class InFlight {
 public:
  InFlight(const std::string& path, int slots) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd_ < 0) throw OutputFault(path, errno);
    const std::vector<long long> zero(static_cast<std::size_t>(slots), 0);
    const auto bytes = static_cast<ssize_t>(zero.size() * sizeof(long long));
    if (::pwrite(fd_, zero.data(), static_cast<std::size_t>(bytes), 0) != bytes) {
      const int err = errno;
      ::close(fd_);
      throw OutputFault(path, err ? err : ENOSPC);
    }
  }
  ~InFlight() {
    if (fd_ >= 0) ::close(fd_);
  }
  void Set(int slot, long run) {
    const long long v = run + 1;
    (void)!::pwrite(fd_, &v, sizeof v, static_cast<off_t>(slot) * static_cast<off_t>(sizeof v));
  }
  void Clear(int slot) { Set(slot, -1); }

  /// Runs a previous process left in flight.
  static std::vector<long> Left(const std::string& path) {
    std::vector<long> out;
    std::ifstream in(path, std::ios::binary);
    long long v;
    while (in.read(reinterpret_cast<char*>(&v), sizeof v)) {
      if (v > 0) out.push_back(static_cast<long>(v - 1));
    }
    return out;
  }

 private:
  int fd_{-1};
};

/// Runs one run in a forked child and returns its record, or a `crashed` record when the
/// child dies. Called only while the process has a single thread.
RunRecord RunIsolated(const CampaignSpec& c, const RunContext& ctx, long run, const Store& store) {
  int fds[2];
  if (::pipe(fds) != 0) throw StoreError("cannot create a pipe for an isolated run");
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw StoreError("cannot fork an isolated run");
  if (pid == 0) {
    store.CloseLockInChild();  // a SIGKILLed parent's lock must go with it
    ::close(fds[0]);
    const std::string bytes = Serialize(ExecuteRun(c, ctx, run));
    std::size_t at = 0;
    while (at < bytes.size()) {
      const ssize_t w = ::write(fds[1], bytes.data() + at, bytes.size() - at);
      if (w <= 0) ::_exit(3);
      at += static_cast<std::size_t>(w);
    }
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string bytes;
  char buf[4096];
  for (;;) {
    const ssize_t r = ::read(fds[0], buf, sizeof buf);
    if (r <= 0) break;
    bytes.append(buf, static_cast<std::size_t>(r));
  }
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  RunRecord rec;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0 && Deserialize(bytes, &rec)) return rec;
  std::string how = WIFSIGNALED(status) ? "signal " + std::to_string(WTERMSIG(status))
                                        : "exit status " + std::to_string(WEXITSTATUS(status));
  return FailedRecord(run, "crashed",
                      "the run killed its process (" + how +
                          "): found in flight at a restart and confirmed in a separate process",
                      0.0, "{}");
}

}  // namespace

std::map<std::string, std::string> CampaignMeta(const CampaignSpec& c, int shard_k, int shard_n) {
  std::string columns;
  for (const char* col : kMetricColumns) columns += std::string(columns.empty() ? "" : ",") + col;
  return {{"format", "wingman-campaign 1"},
          {"campaign_name", c.name},
          {"campaign_file", c.file},
          {"campaign_text", c.text},
          {"scenario_file", c.scenario_file},
          {"scenario_text", c.scenario_text},
          {"config_hash", c.hash},
          {"seed", std::to_string(c.seed)},
          {"runs", std::to_string(c.runs)},
          {"shard", std::to_string(shard_k) + "/" + std::to_string(shard_n)},
          {"random_generator", kRandomAlgorithm},
          {"wingman_version", WINGMAN_VERSION},
          {"git_revision", WINGMAN_GIT_REVISION},
          {"host", Host()},
          {"created_utc", UtcNow()},
          {"metric_columns", columns}};
}

RunContext MakeRunContext(const CampaignSpec& c) {
  RunContext ctx;
  ctx.lhs = MakeLatinHypercube(c);
  ctx.base = SampleRun(c, ctx.lhs, 0).scenario;
  ctx.plant = Prepare(ctx.base);
  return ctx;
}

RunRecord ExecuteRun(const CampaignSpec& c, const RunContext& ctx, long run,
                     const std::string& trace_path, const std::vector<Override>& overrides,
                     std::span<const double> unit) {
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  std::string dispersed = "{}";
  try {
    if (c.faults.crash_runs.count(run)) std::abort();  // test hook: the process dies
    SampledRun s = SampleRun(c, ctx.lhs, run, overrides, unit);
    dispersed = s.dispersed_json;
    if (c.faults.hang_runs.count(run)) s.scenario.duration_s = 1e6;  // test hook: far too long
    PreparedPlant plant = SamePlantInputs(s.scenario, ctx.base) ? ctx.plant : Prepare(s.scenario);
    if (c.faults.nan_runs.count(run)) {
      plant.discrete.phi_lat(0, 0) = std::numeric_limits<double>::quiet_NaN();
    }
    SimOptions opt;
    opt.wall_budget_s = c.wall_budget_s;
    opt.max_steps = c.max_steps;
    CommandSource source;
    if (c.faults.throw_runs.count(run)) {
      source = []() -> std::optional<ScheduleEntry> {
        throw std::runtime_error("injected fault: this run throws");
      };
    }
    std::ofstream trace_file;
    TraceSink sink;
    if (!trace_path.empty()) {
      trace_file.open(trace_path, std::ios::trunc);
      if (!trace_file) throw std::runtime_error("cannot write the trace " + trace_path);
      sink = TraceCsvWriter(trace_file, s.scenario.followers + 1);
      opt.trace_every = 10;
    }
    const RunResult r = Simulate(s.scenario, plant, opt, sink, source);
    return MakeRecord(run, s.scenario, r, wall(), dispersed);
  } catch (const ConfigError& e) {
    return FailedRecord(run, "error", std::string("invalid sampled scenario: ") + e.what(), wall(),
                        dispersed);
  } catch (const std::exception& e) {
    return FailedRecord(run, "error", e.what(), wall(), dispersed);
  } catch (...) {
    return FailedRecord(run, "error", "unknown exception", wall(), dispersed);
  }
}

std::vector<RunRecord> ExecuteRuns(const CampaignSpec& c, const RunContext& ctx,
                                   std::span<const long> runs,
                                   const std::vector<Override>& overrides,
                                   std::span<const std::vector<double>> units) {
  auto unit = [&](std::size_t i) {
    return units.empty() ? std::span<const double>() : std::span<const double>(units[i]);
  };
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<RunRecord> out(runs.size());
  const TestFaults& f = c.faults;
  // The batch: runs sampled without error that fly together with its first on the shared plant.
  std::vector<SampledRun> sampled;
  std::vector<std::size_t> index;  // into `runs`, per sampled run
  std::vector<std::size_t> alone;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const long run = runs[i];
    if (f.crash_runs.count(run) || f.hang_runs.count(run) || f.nan_runs.count(run) ||
        f.throw_runs.count(run)) {
      alone.push_back(i);
      continue;
    }
    try {
      SampledRun s = SampleRun(c, ctx.lhs, run, overrides, unit(i));
      if (!SamePlantInputs(s.scenario, ctx.base) ||
          (!sampled.empty() && !FlyTogether(sampled.front().scenario, s.scenario, ctx.plant))) {
        alone.push_back(i);
        continue;
      }
      sampled.push_back(std::move(s));
      index.push_back(i);
    } catch (const std::exception&) {
      alone.push_back(i);  // ExecuteRun records the error
    }
  }
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<BatchRun> batch(sampled.size());
  for (std::size_t k = 0; k < batch.size(); ++k) {
    batch[k].spec = &sampled[k].scenario;
    batch[k].options.wall_budget_s = c.wall_budget_s;  // times the batch's size (SimulateBatch)
    batch[k].options.max_steps = c.max_steps;
  }
  try {
    if (!batch.empty()) SimulateBatch(batch, ctx.plant);
  } catch (...) {
    // Not one run's failure (its own are in its BatchRun): each flies alone, as ExecuteRun
    // contains its failures.
    alone.insert(alone.end(), index.begin(), index.end());
    batch.clear();
  }
  const auto t2 = std::chrono::steady_clock::now();
  // The sampling before the batch is each run's own; the flight is shared.
  const double share = std::chrono::duration<double>(t2 - t1).count() /
                           static_cast<double>(std::max<std::size_t>(1, batch.size())) +
                       std::chrono::duration<double>(t1 - t0).count() / runs.size();
  for (std::size_t k = 0; k < batch.size(); ++k) {
    const long run = runs[index[k]];
    out[index[k]] = batch[k].result ? MakeRecord(run, sampled[k].scenario, *batch[k].result, share,
                                                 sampled[k].dispersed_json)
                                    : FailedRecord(run, "error", batch[k].error, share,
                                                   sampled[k].dispersed_json);
  }
  for (std::size_t i : alone) out[i] = ExecuteRun(c, ctx, runs[i], "", overrides, unit(i));
  return out;
}

[[noreturn]] void RethrowStoreFault(const StoreWriteError& e, const std::string& path) {
  if (e.explained()) throw e;
  struct stat st;
  if (e.cause() != StoreWriteError::Cause::kRemoved && ::stat(path.c_str(), &st) != 0) {
    throw StoreWriteError(e.cause(),
                          std::string(e.what()) + ": no store was created at " + path +
                              "; free space (or make it writable) and run the same command",
                          true);
  }
  long stored = -1;
  try {
    stored = Store::Open(path, true).Count();
  } catch (const StoreError&) {  // said as "the runs committed before it"
  }
  throw StoreWriteError(e.cause(), StoreFaultMessage(e, path, stored), true);
}

PendingRuns PrepareStore(const CampaignSpec& c, const RunContext& ctx, const RunnerOptions& opt,
                         RunnerSummary* sum) {
  PendingRuns p;
  const auto meta = CampaignMeta(c, opt.shard_k, opt.shard_n);
  WriterLock lock(opt.out_path);  // first: a second writer is refused before it touches a file
  struct stat st;
  if (::stat(opt.out_path.c_str(), &st) == 0 && Store::HoldsNothing(opt.out_path)) {
    // Nothing to lose: finish what a killed creation began.
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((opt.out_path + suffix).c_str());
  }
  const bool exists = ::stat(opt.out_path.c_str(), &st) == 0;
  p.store = std::make_unique<Store>(exists ? Store::Open(opt.out_path, std::move(lock))
                                           : Store::Create(opt.out_path, meta, std::move(lock)));
  Store& store = *p.store;
  if (exists) {
    (void)store.Verify();  // a resume adds to rows it can trust, or refuses
    const auto have = store.Meta();
    if (have.at("config_hash") != c.hash) {
      throw StoreError(opt.out_path + " holds campaign '" + have.at("campaign_name") + "' (" +
                       have.at("campaign_file") + ", hash " + have.at("config_hash") +
                       "); this campaign hashes to " + c.hash +
                       ". Use a new --out file; wingman never overwrites a store.");
    }
    if (have.at("shard") != meta.at("shard")) {
      throw StoreError(opt.out_path + " holds shard " + have.at("shard") + ", not " +
                       meta.at("shard"));
    }
  }
  store.SetMeta("last_started_utc", UtcNow());
  p.inflight_path = opt.out_path + "-inflight";
  // Runs a previous process had in flight (it was killed, or one of them crashed it) are
  // re-run first, each in a child process: a killed campaign resumes with the same rows, and a
  // run that crashes the process is recorded as crashed instead of crashing this one too.
  std::vector<RunRecord> recovered;
  for (long run : InFlight::Left(p.inflight_path)) {
    if (!InShard(run, opt.shard_k, opt.shard_n) || store.Has(run)) continue;
    bool twice = false;
    for (const RunRecord& r : recovered) twice = twice || r.run_id == run;
    if (twice) continue;
    recovered.push_back(RunIsolated(c, ctx, run, store));
    if (recovered.back().status == "crashed") ++sum->crashed_found;
  }
  store.Write(recovered);
  // One pass over the stored statuses (in run-id order, streamed) marks what is done.
  p.first = opt.shard_k - 1;
  p.stride = opt.shard_n;
  const long size = c.runs > p.first ? (c.runs - p.first + p.stride - 1) / p.stride : 0;
  p.done.assign(static_cast<std::size_t>(size), false);
  sum->planned += size;
  long skipped = 0;
  std::vector<long> isolated;  // stored as crashed and to be re-run: rare, so a list
  store.ForEachStatus([&](long run, const std::string& status) {
    if (run < 0 || run >= c.runs || !InShard(run, opt.shard_k, opt.shard_n)) return;
    const auto i = static_cast<std::size_t>((run - p.first) / p.stride);
    const bool redo =
        opt.rerun_failed && (status == "error" || status == "crashed" || status == "timeout");
    if (!redo) {
      p.done[i] = true;
      ++skipped;
    } else if (status == "crashed") {
      p.done[i] = true;
      isolated.push_back(run);  // it may crash again: never inside this process
    }
  });
  sum->skipped += skipped;
  p.count = size - skipped - static_cast<long>(isolated.size());
  std::vector<RunRecord> again;
  for (long run : isolated) again.push_back(RunIsolated(c, ctx, run, store));
  store.Write(again);
  sum->executed += static_cast<long>(again.size());
  return p;
}

void FinishStore(PendingRuns& p, const RunnerSummary& sum) {
  p.store->SetMeta("last_finished_utc", UtcNow());
  if (!sum.interrupted) ::unlink(p.inflight_path.c_str());
}

namespace {

RunnerSummary FlyCampaign(const CampaignSpec& c, const RunnerOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  RunnerSummary sum;
  const RunContext ctx = MakeRunContext(c);
  PendingRuns p = PrepareStore(c, ctx, opt, &sum);
  const long n = p.count;
  const int threads = opt.threads > 0 ? opt.threads : omp_get_max_threads();
  InFlight inflight(p.inflight_path, threads * kRunsPerBatch);
  StoreWriter writer(*p.store);
  std::atomic<long> done{0}, failures{0};
  std::atomic<bool> finished{false};

  std::thread progress;
  if (opt.progress && n > 0) {
    progress = std::thread([&] {
      const bool tty = ::isatty(STDERR_FILENO);
      auto last = std::chrono::steady_clock::now();
      while (!finished.load()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        const auto now = std::chrono::steady_clock::now();
        if (std::chrono::duration<double>(now - last).count() <
                (tty ? 0.5 : opt.progress_period_s) &&
            !finished.load()) {
          continue;
        }
        last = now;
        const double el = std::chrono::duration<double>(now - t0).count();
        const long d = done.load();
        const double rate = el > 0 ? d / el : 0;
        const double eta = rate > 0 ? (static_cast<double>(n) - d) / rate : 0;
        std::ostringstream line;
        line << std::fixed << std::setprecision(1) << "[mc] " << d << "/" << n << " runs ("
             << 100.0 * d / static_cast<double>(n) << " %), " << rate << " runs/s, ETA " << eta
             << " s, " << failures.load() << " not ok";
        if (tty) {
          std::fprintf(stderr, "\r%s   ", line.str().c_str());
        } else {
          std::fprintf(stderr, "%s\n", line.str().c_str());
        }
        std::fflush(stderr);
      }
      if (tty) std::fprintf(stderr, "\n");
    });
  }

  // Over the shard's run ids in order, skipping the done ones (the bitmap is read-only here).
  // Batches of kRunsPerBatch consecutive ids, each flown side by side by one thread.
  const long size = p.size();
  const long batches = (size + kRunsPerBatch - 1) / kRunsPerBatch;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (long b = 0; b < batches; ++b) {
    // Stop dispatching on a signal, or as soon as the store cannot take a write: finished runs
    // are kept.
    if ((opt.stop && opt.stop->load()) || writer.failed()) continue;
    const int slot = omp_get_thread_num() * kRunsPerBatch;
    std::vector<long> runs;
    for (long i = b * kRunsPerBatch; i < std::min(size, (b + 1) * kRunsPerBatch); ++i) {
      if (!p.Pending(i)) continue;
      inflight.Set(slot + static_cast<int>(runs.size()), p.RunId(i));
      runs.push_back(p.RunId(i));
    }
    if (runs.empty()) continue;
    std::vector<RunRecord> records = ExecuteRuns(c, ctx, runs);
    for (std::size_t k = 0; k < records.size(); ++k) {
      if (records[k].status != "ok") ++failures;
      writer.Push(std::move(records[k]));
      inflight.Clear(slot + static_cast<int>(k));
      ++done;
    }
  }
  finished = true;
  if (progress.joinable()) progress.join();
  writer.Close();
  sum.executed += done.load();
  sum.failures = failures.load();
  sum.interrupted = opt.stop && opt.stop->load() && done.load() < n;
  FinishStore(p, sum);
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace

RunnerSummary RunCampaign(const CampaignSpec& c, const RunnerOptions& opt) {
  try {
    return FlyCampaign(c, opt);
  } catch (const StoreWriteError& e) {
    RethrowStoreFault(e, opt.out_path);
  }
}

}  // namespace wingman::mc
