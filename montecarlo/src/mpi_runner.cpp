// The MPI mode: rank 0 opens the store and hands out batches of run ids; every other rank
// flies them side by side (ExecuteRuns, as a thread of the threaded mode does) and sends back
// their records in one message. Rows are the same bits as in the threaded mode.
//
// A rank that dies: Open MPI (without its fault-tolerance extension) then ends the whole job:
// mpirun sends every other rank SIGCONT, SIGTERM a second later, then SIGKILL. Rank 0 never
// blocks inside MPI, so it sees the first of these signals (opt.stop, set by the CLI's
// handler) within milliseconds, commits what it has, names the runs that were in flight and
// returns `interrupted`; the CLI says how to resume and exits 3 (docs/RELIABILITY.md). No row
// is half written (one transaction a batch) and no result is lost but those in flight.

#include <mpi.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "wingman/mc/mpi_runner.h"

namespace wingman::mc {
namespace {

constexpr int kTagResult = 1;  // worker -> master: a batch's records, framed (empty: a request)
constexpr int kTagWork = 2;    // master -> worker: up to kRunsPerBatch run ids; none: stop

/// Test hook (docs/RELIABILITY.md): WINGMAN_TEST_MPI_KILL=R:K makes rank R raise SIGKILL when
/// it is handed its (K+1)-th batch, after sending the records of K: a rank dying with a batch in
/// flight. Returns -1 when unset or meant for another rank.
long KillAfter(int rank) {
  const char* v = std::getenv("WINGMAN_TEST_MPI_KILL");
  if (!v) return -1;
  const std::string s(v);
  const auto colon = s.find(':');
  if (colon == std::string::npos) return -1;
  try {
    if (std::stoi(s.substr(0, colon)) != rank) return -1;
    return std::stol(s.substr(colon + 1));
  } catch (const std::exception&) {
    return -1;
  }
}

}  // namespace

MpiSession::MpiSession() {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  if (finalize_) MPI_Finalize();
}

namespace {
RunnerSummary RunMpi(const CampaignSpec& c, const RunnerOptions& opt);
}  // namespace

RunnerSummary RunCampaignMpi(const CampaignSpec& c, const RunnerOptions& opt) {
  try {
    return RunMpi(c, opt);
  } catch (const StoreWriteError& e) {
    RethrowStoreFault(e, opt.out_path);  // rank 0's: how many runs are stored, how to resume
  }
}

namespace {

/// Every rank must hold the same campaign: rank 0's hash, broadcast, against this one's.
void CheckSameCampaign(const CampaignSpec& c, int rank) {
  char hash[17] = {0};
  std::copy(c.hash.begin(), c.hash.begin() + std::min<std::size_t>(16, c.hash.size()), hash);
  char root_hash[17] = {0};
  std::copy(hash, hash + 17, root_hash);
  MPI_Bcast(root_hash, 17, MPI_CHAR, 0, MPI_COMM_WORLD);
  if (std::string(root_hash) != std::string(hash)) {
    throw StoreError("rank " + std::to_string(rank) + " loaded a different campaign (hash " +
                     c.hash + ") than rank 0 (" + root_hash + ")");
  }
}

/// A worker: asks for a batch of run ids (the first message is an empty request), flies it,
/// sends back its records with the next request, until an empty batch.
RunnerSummary Work(const CampaignSpec& c, int rank) {
  RunnerSummary sum;
  const RunContext ctx = MakeRunContext(c);
  const long kill_after = KillAfter(rank);
  long batches = 0;
  std::string out;
  for (;;) {
    MPI_Send(out.data(), static_cast<int>(out.size()), MPI_BYTE, 0, kTagResult, MPI_COMM_WORLD);
    long long ids[kRunsPerBatch];
    MPI_Status st;
    MPI_Recv(ids, kRunsPerBatch, MPI_LONG_LONG, 0, kTagWork, MPI_COMM_WORLD, &st);
    int count = 0;
    MPI_Get_count(&st, MPI_LONG_LONG, &count);
    if (count <= 0) break;
    if (batches == kill_after) std::raise(SIGKILL);
    const std::vector<long> runs(ids, ids + count);
    out = SerializeBatch(ExecuteRuns(c, ctx, runs));
    sum.executed += count;
    ++batches;
  }
  return sum;
}

/// The message of records (or the request) that `st` probed, received.
std::string ReceiveResult(const MPI_Status& st) {
  int bytes = 0;
  MPI_Get_count(&st, MPI_BYTE, &bytes);
  std::string buf(static_cast<std::size_t>(bytes), '\0');
  MPI_Recv(buf.data(), bytes, MPI_BYTE, st.MPI_SOURCE, kTagResult, MPI_COMM_WORLD,
           MPI_STATUS_IGNORE);
  return buf;
}

/// A store refused (another writer, another campaign, a full disk): every worker has asked
/// for work and waits; an empty batch ends it, so that the job ends with rank 0's error.
void DismissWorkers(int size) {
  for (int r = 1; r < size; ++r) {
    MPI_Status st;
    MPI_Probe(r, kTagResult, MPI_COMM_WORLD, &st);
    (void)ReceiveResult(st);
    MPI_Send(nullptr, 0, MPI_LONG_LONG, r, kTagWork, MPI_COMM_WORLD);
  }
}

bool Stopped(const RunnerOptions& opt) { return opt.stop && opt.stop->load(); }

/// Waits for the next result without blocking in MPI, so that a stop is seen at once: a
/// blocked MPI_Probe would never return once a rank has died. False on a stop.
bool AwaitResult(const RunnerOptions& opt, MPI_Status* st) {
  int flag = 0;
  auto pause = std::chrono::microseconds(20);
  for (;;) {
    MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, st);
    if (flag || Stopped(opt)) break;
    std::this_thread::sleep_for(pause);
    pause = std::min(pause * 2, std::chrono::microseconds(2000));
  }
  return flag != 0;
}

/// Rank 0: the store, the schedule of run ids, the one writer.
RunnerSummary Coordinate(const CampaignSpec& c, const RunnerOptions& opt, int size) {
  RunnerSummary sum;
  const auto t0 = std::chrono::steady_clock::now();
  PendingRuns p;
  try {
    p = PrepareStore(c, MakeRunContext(c), opt, &sum);
  } catch (...) {
    DismissWorkers(size);
    throw;
  }
  StoreWriter writer(*p.store);
  long next = 0;        // shard index of the next run id to consider
  long left = p.count;  // pending run ids not handed out yet
  const long workers = size - 1;
  int active = size - 1;
  std::map<int, std::vector<long>> in_flight;  // rank -> the run ids it holds
  bool abandoned = false;
  while (active > 0) {
    MPI_Status st;
    if (!AwaitResult(opt, &st)) {
      abandoned = true;
      break;
    }
    std::vector<RunRecord> records;
    if (!DeserializeBatch(ReceiveResult(st), &records)) {
      throw StoreError("a malformed message of records from rank " + std::to_string(st.MPI_SOURCE));
    }
    for (RunRecord& r : records) {
      if (r.status != "ok") ++sum.failures;
      ++sum.executed;
      writer.Push(std::move(r));
    }
    in_flight.erase(st.MPI_SOURCE);
    // The next batch: kRunsPerBatch pending ids, fewer towards the end (a share of what is
    // left, so that the ranks finish together), none to stop.
    std::vector<long long> batch;
    if (!Stopped(opt) && !writer.failed()) {
      const long want =
          std::clamp<long>((left + 2 * workers - 1) / (2 * workers), 1, kRunsPerBatch);
      for (; next < p.size() && static_cast<long>(batch.size()) < want; ++next) {
        if (p.Pending(next)) batch.push_back(p.RunId(next));
      }
    }
    left -= static_cast<long>(batch.size());
    if (batch.empty()) {
      --active;
    } else {
      in_flight[st.MPI_SOURCE].assign(batch.begin(), batch.end());
    }
    MPI_Send(batch.data(), static_cast<int>(batch.size()), MPI_LONG_LONG, st.MPI_SOURCE, kTagWork,
             MPI_COMM_WORLD);
  }
  writer.Close();  // every result received is committed; the workers have their empty batches
  while (next < p.size() && !p.Pending(next)) ++next;
  sum.interrupted = abandoned || next < p.size();
  for (const auto& [r, runs] : in_flight) {
    sum.abandoned.insert(sum.abandoned.end(), runs.begin(), runs.end());
  }
  std::sort(sum.abandoned.begin(), sum.abandoned.end());
  FinishStore(p, sum);
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

RunnerSummary RunMpi(const CampaignSpec& c, const RunnerOptions& opt) {
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  CheckSameCampaign(c, rank);
  if (size < 2) return RunCampaign(c, opt);  // nobody to hand work to: run threaded
  return rank == 0 ? Coordinate(c, opt, size) : Work(c, rank);
}

}  // namespace

}  // namespace wingman::mc
