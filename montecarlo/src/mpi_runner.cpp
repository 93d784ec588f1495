// The MPI mode: rank 0 opens the store and hands out run ids one at a time; every other rank
// runs them and sends back the records. Rows are the same bits as in the threaded mode.

#include <mpi.h>

#include <chrono>
#include <iostream>

#include "wingman/mc/mpi_runner.h"

namespace wingman::mc {
namespace {

constexpr int kTagResult = 1;  // worker -> master: a serialised record (empty: first request)
constexpr int kTagWork = 2;    // master -> worker: a run id, or -1 to stop

}  // namespace

MpiSession::MpiSession() {
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() { MPI_Finalize(); }

RunnerSummary RunCampaignMpi(const CampaignSpec& c, const RunnerOptions& opt) {
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  RunnerSummary sum;
  // Every rank must hold the same campaign.
  char hash[17] = {0};
  std::copy(c.hash.begin(), c.hash.begin() + std::min<std::size_t>(16, c.hash.size()), hash);
  char root_hash[17] = {0};
  std::copy(hash, hash + 17, root_hash);
  MPI_Bcast(root_hash, 17, MPI_CHAR, 0, MPI_COMM_WORLD);
  if (std::string(root_hash) != std::string(hash)) {
    throw StoreError("rank " + std::to_string(rank) + " loaded a different campaign (hash " +
                     c.hash + ") than rank 0 (" + root_hash + ")");
  }
  if (size < 2) return RunCampaign(c, opt);  // nobody to hand work to: run threaded

  if (rank != 0) {
    const RunContext ctx = MakeRunContext(c);
    std::string out;  // the first message is an empty request
    for (;;) {
      MPI_Send(out.data(), static_cast<int>(out.size()), MPI_BYTE, 0, kTagResult, MPI_COMM_WORLD);
      long long run = -1;
      MPI_Recv(&run, 1, MPI_LONG_LONG, 0, kTagWork, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      if (run < 0) break;
      out = Serialize(ExecuteRun(c, ctx, static_cast<long>(run)));
      ++sum.executed;
    }
    return sum;
  }

  // Rank 0: the store, the schedule of run ids, the one writer.
  const auto t0 = std::chrono::steady_clock::now();
  PendingRuns p = PrepareStore(c, MakeRunContext(c), opt, &sum);
  StoreWriter writer(*p.store);
  long next = 0;  // shard index of the next run id to consider
  int active = size - 1;
  while (active > 0) {
    MPI_Status st;
    MPI_Probe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &st);
    int bytes = 0;
    MPI_Get_count(&st, MPI_BYTE, &bytes);
    std::string buf(static_cast<std::size_t>(bytes), '\0');
    MPI_Recv(buf.data(), bytes, MPI_BYTE, st.MPI_SOURCE, kTagResult, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
    if (bytes > 0) {
      RunRecord r;
      if (!Deserialize(buf, &r))
        throw StoreError("a malformed record from rank " + std::to_string(st.MPI_SOURCE));
      if (r.status != "ok") ++sum.failures;
      ++sum.executed;
      writer.Push(std::move(r));
    }
    const bool stop = opt.stop && opt.stop->load();
    long long run = -1;
    while (next < p.size() && !p.Pending(next)) ++next;
    if (!stop && next < p.size()) run = p.RunId(next++);
    if (run < 0) --active;
    MPI_Send(&run, 1, MPI_LONG_LONG, st.MPI_SOURCE, kTagWork, MPI_COMM_WORLD);
  }
  writer.Close();
  while (next < p.size() && !p.Pending(next)) ++next;
  sum.interrupted = next < p.size();
  FinishStore(p, sum);
  sum.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

}  // namespace wingman::mc
