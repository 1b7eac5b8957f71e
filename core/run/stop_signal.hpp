#pragma once
/// \file
/// SIGTERM and SIGINT (what a batch scheduler sends before its time limit, and Ctrl-C): the
/// first one only sets a flag, which the protocol runner reads at its safe points (checkpoint
/// times and realization ends, docs/cluster.md "Checkpoints"); there it writes a checkpoint,
/// closes the output and ends the run with exit status `stopped_exit_code`. A second signal
/// ends the process at once (status 128 + signal), removing the partial output it was told of.

#include <stdexcept>
#include <string>
#include <utility>

namespace shaker {

namespace stop_signal {

/// Exit status of a run stopped by a signal after writing its checkpoint.
constexpr int stopped_exit_code = 3;

/// Installs the handlers (idempotent; the command-line driver calls it).
void install();
/// Whether a stop was asked for (a signal, or request()).
bool requested();
/// Asks for a stop as a signal would (tests).
void request();
/// Forgets a request (a new run in the same process).
void clear();
/// The partial output (NAME.h5.tmp) a second signal removes before exiting; "" for none.
void set_partial_output(const std::string& path);

}  // namespace stop_signal

/// What run_scene throws when a signal stopped it at a safe point: the checkpoint is written
/// (path()), the output closed and its partial file removed.
class RunStopped : public std::runtime_error {
 public:
  explicit RunStopped(std::string checkpoint)
      : std::runtime_error("stopped by a signal; checkpoint written: shaker resume " + checkpoint),
        path_(std::move(checkpoint)) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace shaker
