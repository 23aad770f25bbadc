// impastod: the booth daemon.  `impastod --config FILE.json` (docs/daemon.md).
//   1. read and check the configuration (a bad key stops here, named)
//   2. start: spool, journal, Modbus panel, lamp controller, recovery of interrupted jobs
//   3. run the event loop until SIGTERM/SIGINT: lamps off, running job failed "stopped", exit 0
#include <csignal>
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "daemon/config.h"
#include "daemon/daemon.h"

namespace {

// The one mutable global (STYLE.md rule 8): the signal that asked the daemon to stop.
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "signal handlers need a lock-free flag");

void OnSignal(int sig) { g_stop_signal.store(sig); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"impastod: the capture booth's unattended job daemon"};
  std::string config_path;
  app.add_option("--config", config_path, "configuration JSON (docs/daemon.md)")->required();
  CLI11_PARSE(app, argc, argv);

  auto config = impasto::daemon::LoadConfig(config_path);
  if (!config.ok()) {
    std::fprintf(stderr, "impastod: configuration error: %s\n", config.error().ToString().c_str());
    return 2;
  }
  struct sigaction sa{};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a panel or controller socket closing must not kill us

  impasto::daemon::Daemon daemon(std::move(config).value());
  const impasto::Status started = daemon.Start();
  if (!started.ok()) {
    std::fprintf(stderr, "impastod: cannot start: %s\n", started.error().ToString().c_str());
    return 1;
  }
  return daemon.Run(g_stop_signal);
}
