#pragma once
/// \file
/// The MPI job this process belongs to (docs/cluster.md): one rank of `size()`, or a job of
/// one when shaker runs without an MPI launcher or was built without MPI (-DSHAKER_MPI=OFF).
///
/// MPI is initialised only when an MPI launcher started the process (mpirun, mpiexec, srun
/// with PMI/PMIx set the environment this checks), so a plain `shaker run` never touches MPI.
/// Only the thread that constructed the Session calls MPI (MPI_THREAD_FUNNELED); the worker
/// threads of an ensemble hand their results to it. Waiting is done by polling with short
/// sleeps, never in a blocking MPI call, because Open MPI's blocking calls spin on a core
/// that the rank's own simulation threads need.

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace shaker::ranks {

/// MPI_Init_thread when launched by an MPI launcher, MPI_Finalize at destruction. Throws
/// std::runtime_error when launched as one of several ranks by a shaker built without MPI
/// (each rank would otherwise run the whole ensemble and write the same file).
class Session {
 public:
  Session(int* argc, char*** argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
};

bool compiled_with_mpi();
int rank();  ///< 0 without MPI
int size();  ///< 1 without MPI
inline bool root() { return rank() == 0; }
inline bool distributed() { return size() > 1; }

/// Prints "shaker: error: rank r of n: message" on stderr and ends the whole job with `code`
/// (MPI_Abort); without MPI, std::exit(code).
[[noreturn]] void abort_job(const std::string& message, int code);

/// Point-to-point messages of bytes (the session's thread only).
struct Message {
  int source = 0;
  std::vector<char> bytes;
};
/// Starts sending `bytes` to rank `dest`; the buffer is kept until the send completes.
void start_send(int dest, int tag, std::vector<char> bytes);
/// Progresses the pending sends; true when none is left.
bool sends_done();
/// A message with `tag` from any rank, if one has arrived.
std::optional<Message> try_receive(int tag);

/// Rank 0's `text` on every rank (the argument is ignored elsewhere), waiting by polling.
std::string broadcast_from_root(const std::string& text);

/// Sleeps a little between polls (1 ms).
void pause();

}  // namespace shaker::ranks
