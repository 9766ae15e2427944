#pragma once
// `mpirun -n N rhecs batch FILE --mpi`: a batch on MPI ranks (OpenMPI from Debian). Rank 0 keeps
// results.csv and hands the runs out one at a time: a rank asks for the next when it has sent
// its last one's result (no static split, so a slow run holds up only its own rank). Ranks 1 to
// N-1 run them. Every rank loads the same batch file and writes its runs' logs into the same
// output folder (one machine, or a file system the ranks share).
//
// A rank that dies: OpenMPI 4.1 (Debian 12) has no fault tolerance (ULFM), so mpirun ends the
// whole job. Rank 0 then names the runs that were in flight and on which rank; every finished
// run is already whole in results.csv, and the same command with --resume runs the rest.
#include <string>

#include "batch/batch.hpp"

namespace rhecs {

/// MPI for the life of this object: MPI_Init_thread (only the thread that made it calls MPI),
/// then MPI_Finalize. Outside mpirun it is a single rank (OpenMPI's singleton).
class MpiSession {
 public:
  MpiSession();
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }
  /// Ends every rank of the job now (MPI_Abort) with `code`: what a rank that cannot go on does,
  /// since MPI_Finalize would wait for the others, which wait for it. The destructor does so too
  /// when an exception is leaving the rank.
  [[noreturn]] void abort(int code) const;
  /// "rank R of N on HOST", for messages.
  std::string where() const;

 private:
  int rank_ = 0, size_ = 1;
};

/// Rank 0's executor for runBatch: hands out `todo` to ranks 1..N-1 and records each result as
/// it arrives. A stop request (mpirun sends every rank SIGTERM on Ctrl-C, and when a rank dies)
/// hands out no more runs and waits for those in flight, which come back interrupted (not
/// recorded); options.notice is told which runs were in flight and where.
BatchExecutor mpiCoordinator(const MpiSession& mpi, const BatchSpec& spec, const BatchOptions& options);

/// Ranks 1..N-1: asks rank 0 for a run, runs it, sends its result and asks again, until rank 0
/// says there is none left. Returns the number of runs it ran.
std::size_t mpiWorker(const MpiSession& mpi, const BatchSpec& spec, const Registry& registry, const BatchOptions& options);

}  // namespace rhecs
