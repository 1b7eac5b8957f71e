#include "core/run/stop_signal.hpp"

#include <atomic>
#include <csignal>
#include <cstring>
#include <mutex>
#include <unistd.h>

namespace shaker::stop_signal {

namespace {

std::atomic<int> signals_seen{0};
// The path a second signal unlinks: a fixed buffer, since a handler may not allocate.
char partial[4096] = "";
std::mutex partial_mutex;

void say(const char* text) { (void)!::write(STDERR_FILENO, text, std::strlen(text)); }

extern "C" void on_signal(int sig) {
  if (signals_seen.fetch_add(1) == 0) {
    say("\nshaker: stop requested: a checkpoint is written at the next safe point (a second "
        "signal ends at once, without one)\n");
    return;
  }
  // Only async-signal-safe calls from here on: unlink, write, _exit.
  if (partial[0] != '\0') {
    ::unlink(partial);
    say("shaker: second signal: stopped at once; removed the partial output ");
    say(partial);
    say("\n");
  } else {
    say("shaker: second signal: stopped at once\n");
  }
  ::_exit(128 + sig);
}

}  // namespace

void install() {
  static std::once_flag once;
  std::call_once(once, [] {
    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGINT, &sa, nullptr);
  });
}

bool requested() { return signals_seen.load(std::memory_order_relaxed) > 0; }
void request() { signals_seen.fetch_add(1); }
void clear() { signals_seen.store(0); }

void set_partial_output(const std::string& path) {
  std::lock_guard<std::mutex> lock(partial_mutex);
  // Written while no signal is being handled, in order: the handler sees "" or a whole path.
  partial[0] = '\0';
  if (path.size() + 1 > sizeof partial) return;
  std::memcpy(partial + 1, path.data() + 1, path.size() > 0 ? path.size() - 1 : 0);
  partial[path.size()] = '\0';
  if (!path.empty()) partial[0] = path[0];
}

}  // namespace shaker::stop_signal
