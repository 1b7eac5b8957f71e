#include "core/run/ranks.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <limits>
#include <list>
#include <stdexcept>
#include <thread>

#ifdef SHAKER_HAVE_MPI
// The C API only: without these, Open MPI's <mpi.h> drags in its deprecated C++ bindings.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace shaker::ranks {

namespace {

int rank_ = 0, size_ = 1;
[[maybe_unused]] bool initialised_ = false;

/// Ranks in the job according to the launcher's environment; 0 when not launched by one.
int launcher_size() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS"})
    if (const char* v = std::getenv(var)) return std::max(1, std::atoi(v));
  if (std::getenv("PMIX_RANK") || std::getenv("PMI_RANK")) return 1;
  return 0;
}

#ifdef SHAKER_HAVE_MPI
struct Pending {
  std::vector<char> bytes;
  MPI_Request request = MPI_REQUEST_NULL;
};
std::list<Pending> pending_;

void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) {
    char text[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(rc, text, &len);
    abort_job(std::string("MPI: ") + what + ": " + std::string(text, len), 1);
  }
}

void wait_polling(MPI_Request& r) {
  int done = 0;
  for (;;) {
    check(MPI_Test(&r, &done, MPI_STATUS_IGNORE), "waiting for a broadcast");
    if (done) return;
    pause();
  }
}
#endif

}  // namespace

Session::Session(int* argc, char*** argv) {
  const int launched = launcher_size();
#ifdef SHAKER_HAVE_MPI
  if (launched > 0) {
    int provided = 0;
    MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
    initialised_ = true;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    // Errors come back as codes (check() reports them and ends the job with a message).
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
  }
#else
  (void)argc;
  (void)argv;
  if (launched > 1)
    throw std::runtime_error(
        "started as one of " + std::to_string(launched) +
        " MPI ranks, but this shaker was built without MPI (SHAKER_MPI=OFF, or no MPI found): "
        "every rank would run the whole ensemble; install libopenmpi-dev and rebuild "
        "(cmake -DSHAKER_MPI=ON), or run without mpirun");
#endif
}

Session::~Session() {
#ifdef SHAKER_HAVE_MPI
  if (initialised_) {
    while (!sends_done()) pause();
    MPI_Finalize();
  }
#endif
}

bool compiled_with_mpi() {
#ifdef SHAKER_HAVE_MPI
  return true;
#else
  return false;
#endif
}

int rank() { return rank_; }
int size() { return size_; }

void abort_job(const std::string& message, int code) {
  if (size_ > 1)
    std::fprintf(stderr, "shaker: error: rank %d of %d: %s\n", rank_, size_, message.c_str());
  else
    std::fprintf(stderr, "shaker: error: %s\n", message.c_str());
  std::fflush(stderr);
#ifdef SHAKER_HAVE_MPI
  if (initialised_) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void pause() { std::this_thread::sleep_for(std::chrono::milliseconds(1)); }

#ifdef SHAKER_HAVE_MPI

void start_send(int dest, int tag, std::vector<char> bytes) {
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    abort_job("a realization's ensemble record of " + std::to_string(bytes.size()) +
                  " bytes is too large for one MPI message",
              1);
  Pending& p = pending_.emplace_back();
  p.bytes = std::move(bytes);
  check(MPI_Isend(p.bytes.data(), static_cast<int>(p.bytes.size()), MPI_BYTE, dest, tag,
                  MPI_COMM_WORLD, &p.request),
        "sending a result");
}

bool sends_done() {
  for (auto it = pending_.begin(); it != pending_.end();) {
    int done = 0;
    check(MPI_Test(&it->request, &done, MPI_STATUS_IGNORE), "sending a result");
    it = done ? pending_.erase(it) : std::next(it);
  }
  return pending_.empty();
}

std::optional<Message> try_receive(int tag) {
  int flag = 0;
  MPI_Message handle;
  MPI_Status status;
  check(MPI_Improbe(MPI_ANY_SOURCE, tag, MPI_COMM_WORLD, &flag, &handle, &status),
        "probing for results");
  if (!flag) return std::nullopt;
  int count = 0;
  check(MPI_Get_count(&status, MPI_BYTE, &count), "sizing a result");
  Message m;
  m.source = status.MPI_SOURCE;
  m.bytes.resize(static_cast<std::size_t>(count));
  check(MPI_Mrecv(m.bytes.data(), count, MPI_BYTE, &handle, MPI_STATUS_IGNORE), "receiving a result");
  return m;
}

std::string broadcast_from_root(const std::string& text) {
  if (size_ == 1) return text;
  long long n = static_cast<long long>(text.size());
  MPI_Request r;
  check(MPI_Ibcast(&n, 1, MPI_LONG_LONG, 0, MPI_COMM_WORLD, &r), "broadcasting");
  wait_polling(r);
  std::string out = rank_ == 0 ? text : std::string(static_cast<std::size_t>(n), '\0');
  if (n > 0) {
    check(MPI_Ibcast(out.data(), static_cast<int>(n), MPI_CHAR, 0, MPI_COMM_WORLD, &r), "broadcasting");
    wait_polling(r);
  }
  return out;
}

#else

void start_send(int, int, std::vector<char>) {
  throw std::logic_error("ranks::start_send without MPI");
}
bool sends_done() { return true; }
std::optional<Message> try_receive(int) { return std::nullopt; }
std::string broadcast_from_root(const std::string& text) { return text; }

#endif

}  // namespace shaker::ranks
