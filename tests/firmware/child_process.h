// A child process for integration tests (the simulator, QEMU): started with fork/exec,
// always stopped by its own pid (SIGTERM, then SIGKILL after a grace period).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

namespace impasto::fw_test {

class ChildProcess {
 public:
  ChildProcess() = default;
  ~ChildProcess() { Stop(); }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // stdout and stderr go to `log` (appended) when given.
  bool Start(const std::vector<std::string>& argv, const std::filesystem::path& log = {});
  void Stop(std::chrono::milliseconds grace = std::chrono::milliseconds(2000));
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

}  // namespace impasto::fw_test
