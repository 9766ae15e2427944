#include "batch/mpi_batch.hpp"

#include <mpi.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <deque>
#include <map>
#include <stdexcept>
#include <thread>

namespace rhecs {

namespace {

// The messages between the ranks: a worker's "ready" (empty) and its run's result (a row of
// results.csv); rank 0's run to do (its index in the batch, as text) and "no more".
enum Tag : int { kReady = 1, kResult = 2, kRun = 3, kNoMore = 4 };

void send(int to, Tag tag, const std::string& text) {
  MPI_Send(text.data(), static_cast<int>(text.size()), MPI_CHAR, to, tag, MPI_COMM_WORLD);
}

struct Message {
  int from = 0;
  Tag tag = kReady;
  std::string text;
};

/// The message MPI_Probe or MPI_Iprobe found.
Message receive(const MPI_Status& probed) {
  int count = 0;
  MPI_Get_count(&probed, MPI_CHAR, &count);
  Message m{probed.MPI_SOURCE, static_cast<Tag>(probed.MPI_TAG), std::string(static_cast<std::size_t>(count), '\0')};
  MPI_Recv(m.text.data(), count, MPI_CHAR, probed.MPI_SOURCE, probed.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return m;
}

bool stopping(const BatchOptions& options) { return options.stop_request && options.stop_request->load(); }

std::string inFlight(const std::map<int, std::size_t>& runs) {
  std::string out;
  for (const auto& [rank, index] : runs) out += (out.empty() ? "" : ", ") + ("run " + std::to_string(index) + " on rank " + std::to_string(rank));
  return out.empty() ? "none" : out;
}

}  // namespace

MpiSession::MpiSession() {
  int provided = 0;
  if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
    throw std::runtime_error("MPI did not start (MPI_Init_thread)");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  // The runs' threads never call MPI; only this one does.
  if (provided < MPI_THREAD_FUNNELED) abort(1);
}

MpiSession::~MpiSession() {
  if (std::uncaught_exceptions() > 0 && size_ > 1) abort(1);  // the others would wait for this rank forever
  MPI_Finalize();
}

void MpiSession::abort(int code) const {
  std::fflush(nullptr);
  MPI_Abort(MPI_COMM_WORLD, code);
  std::_Exit(code);  // MPI_Abort does not return; if it did, this rank still must not go on
}

std::string MpiSession::where() const {
  char host[256] = "";
  ::gethostname(host, sizeof host - 1);
  return "rank " + std::to_string(rank_) + " of " + std::to_string(size_) + " on " + host;
}

BatchExecutor mpiCoordinator(const MpiSession& mpi, const BatchSpec& spec, const BatchOptions& options) {
  return [&mpi, &spec, &options](const std::vector<BatchRun>& todo, const BatchRecord& record) {
    std::deque<std::size_t> queue;
    for (std::size_t i = 0; i < todo.size(); ++i) queue.push_back(i);
    std::map<int, std::size_t> in_flight;  // rank → the batch index of its run
    int finished_ranks = 0;
    bool told_stop = false;
    // A rank that is ready gets the next run, or "no more" (then it ends).
    auto handOut = [&](int rank) {
      if (queue.empty() || stopping(options)) {
        send(rank, kNoMore, "");
        ++finished_ranks;
        return;
      }
      const BatchRun& run = todo[queue.front()];
      queue.pop_front();
      in_flight[rank] = run.index;
      send(rank, kRun, std::to_string(run.index));
    };
    while (finished_ranks < mpi.size() - 1) {
      int found = 0;
      MPI_Status probed;
      MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &found, &probed);
      if (!found) {  // polled, not waited on: a stop request must be seen while the runs run
        if (stopping(options) && !told_stop && options.notice)
          options.notice("stopping: no more runs handed out; waiting for those in flight (" + inFlight(in_flight) +
                         "); if the job ends first, they are not recorded and --resume runs them"),
              told_stop = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      const Message m = receive(probed);
      if (m.tag == kResult) {
        BatchResult r = parseBatchResultRow(spec, m.text);
        r.worker = "rank " + std::to_string(m.from);
        in_flight.erase(m.from);
        record(std::move(r));
      }
      handOut(m.from);
    }
  };
}

std::size_t mpiWorker(const MpiSession& mpi, const BatchSpec& spec, const Registry& registry, const BatchOptions& options) {
  const std::vector<BatchRun> runs = expandBatch(spec);
  std::size_t ran = 0;
  send(0, kReady, "");
  for (;;) {
    MPI_Status probed;
    MPI_Probe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &probed);
    const Message m = receive(probed);
    if (m.tag != kRun) break;
    const std::size_t index = std::stoul(m.text);
    if (index >= runs.size()) throw std::runtime_error(mpi.where() + ": rank 0 sent run " + m.text + " of a batch of " + std::to_string(runs.size()) +
                               " (do the ranks read the same batch file?)");
    send(0, kResult, batchResultRow(runBatchOne(spec, runs[index], registry, options)));
    ++ran;
  }
  return ran;
}

}  // namespace rhecs
