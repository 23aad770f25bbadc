// A child process for integration tests (the lamp-controller simulator, QEMU, impastod):
// started with fork/exec, always stopped by its own pid (SIGTERM, then SIGKILL after a grace
// period), never by name, so parallel tests cannot stop each other's processes.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

namespace impasto::test_support {

class ChildProcess {
 public:
  ChildProcess() = default;
  ~ChildProcess() { Stop(); }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // stdout and stderr go to `log` (appended) when given.
  bool Start(const std::vector<std::string>& argv, const std::filesystem::path& log = {});
  void Stop(std::chrono::milliseconds grace = std::chrono::milliseconds(2000));
  void Signal(int sig) const;  // no-op when not running
  // Waits for the exit: the exit code (128 + signal when killed), or -1 on timeout (the
  // child is left running).
  int Wait(std::chrono::milliseconds timeout);
  void Kill();  // SIGKILL and reap; no-op when not running
  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
};

// A fresh private directory for one test's sockets and logs; removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Waits until `path` exists (a socket the child creates) or the timeout passes.
bool WaitForPath(const std::filesystem::path& path, std::chrono::milliseconds timeout);

}  // namespace impasto::test_support
