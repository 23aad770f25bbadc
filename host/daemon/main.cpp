// impastod: the booth daemon.  `impastod --config FILE.json` (docs/daemon.md).
//   1. read and check the configuration (a bad key stops here, named: exit 2)
//   2. --check-config: check the devices and folders it names, print what would be used, exit
//      0 when every item is ok, 1 otherwise
//   3. signals: SIGTERM/SIGINT stop the loop; SIGHUP is logged and otherwise ignored (there
//      is no reload); SIGPIPE is ignored
//   4. start: spool, journal, Modbus panel, lamp controller, recovery of interrupted jobs
//   5. run the event loop until SIGTERM/SIGINT: lamps off, running job failed "stopped", exit 0
#include <fcntl.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>

#include "daemon/check_config.h"
#include "daemon/config.h"
#include "daemon/daemon.h"
#include "daemon/log.h"

namespace {

namespace dlog = impasto::daemon::log;

// The stop flag (STYLE.md rule 8): the signal that asked the daemon to stop.
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free, "signal handlers need a lock-free flag");

void OnStopSignal(int sig) { g_stop_signal.store(sig); }

// SIGHUP conventionally means "reload", and its default action would kill the daemon with a
// job in running/ and lamps possibly lit.  There is no reload (the configuration is read once),
// so the handler only wakes a thread that logs why nothing happened.  The handler may not log
// itself (spdlog is not async-signal-safe): it writes one byte to a pipe, which is.
class HangupLogger {
 public:
  HangupLogger() {
    if (::pipe2(fds_, O_CLOEXEC) != 0) {
      dlog::Warn("SIGHUP will be ignored without a log line: pipe2 failed");
      fds_[0] = fds_[1] = -1;
      Install(SIG_IGN);
      return;
    }
    // A handler must never block: with the write end non-blocking, a pipe full of unread
    // SIGHUPs drops the extra ones.
    ::fcntl(fds_[1], F_SETFL, ::fcntl(fds_[1], F_GETFL) | O_NONBLOCK);
    write_fd_.store(fds_[1]);
    thread_ = std::thread([this] { Loop(); });
    Install(OnHangup);
  }
  ~HangupLogger() {
    Install(SIG_IGN);
    write_fd_.store(-1);
    if (fds_[1] >= 0) ::close(fds_[1]);  // the thread reads end-of-file and returns
    if (thread_.joinable()) thread_.join();
    if (fds_[0] >= 0) ::close(fds_[0]);
  }
  HangupLogger(const HangupLogger&) = delete;
  HangupLogger& operator=(const HangupLogger&) = delete;

 private:
  // Set once before the handler is installed; the handler only reads it.
  static inline std::atomic<int> write_fd_{-1};

  static void OnHangup(int) {
    const int saved = errno;  // a handler must leave errno as it found it
    const char hup = 'h';
    if (const int fd = write_fd_.load(); fd >= 0) (void)!::write(fd, &hup, 1);
    errno = saved;
  }
  static void Install(void (*handler)(int)) {
    struct sigaction sa {};
    sa.sa_handler = handler;
    sa.sa_flags = SA_RESTART;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGHUP, &sa, nullptr);
  }
  void Loop() {
    char c = 0;
    while (true) {
      const ssize_t n = ::read(fds_[0], &c, 1);  // blocking: only the write end is O_NONBLOCK
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return;
      dlog::Warn(
          "SIGHUP: configuration reload is not supported while running; restart impastod to "
          "apply changes");
    }
  }

  int fds_[2] = {-1, -1};
  std::thread thread_;
};

int CheckOnly(const impasto::daemon::DaemonConfig& config) {
  const auto checks = impasto::daemon::CheckConfig(config);
  for (const auto& c : checks) std::printf("%s\n", impasto::daemon::FormatCheck(c).c_str());
  return impasto::daemon::AllOk(checks) ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"impastod: the capture booth's unattended job daemon (docs/daemon.md)"};
  std::string config_path;
  bool check_only = false;
  std::string log_level = "info";
  app.add_option("--config", config_path, "configuration JSON (docs/daemon.md)")->required();
  app.add_flag("--check-config", check_only,
               "check the configuration and the devices and folders it names, print one "
               "ok/FAIL line per item and exit (0: all ok, 1: a FAIL, 2: a bad configuration)");
  app.add_option("--log-level", log_level, "debug, info, warn or error")
      ->check(CLI::IsMember({"debug", "info", "warn", "error"}))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  dlog::SetLevel(log_level);

  auto config = impasto::daemon::LoadConfig(config_path);
  if (!config.ok()) {
    dlog::Error("configuration error: " + config.error().ToString());
    return 2;
  }
  if (check_only) return CheckOnly(*config);

  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  sa.sa_handler = SIG_IGN;  // a panel or controller socket closing must not kill us
  sigaction(SIGPIPE, &sa, nullptr);
  const HangupLogger hangup;

  impasto::daemon::Daemon daemon(std::move(config).value());
  const impasto::Status started = daemon.Start();
  if (!started.ok()) {
    dlog::Error("cannot start: " + started.error().ToString());
    return 1;
  }
  return daemon.Run(g_stop_signal);
}
