#include "common/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <random>
#include <system_error>

namespace impasto {
namespace fs = std::filesystem;

namespace {

fs::path TempNameFor(const fs::path& target) {
  std::random_device rd;
  const unsigned tag = rd();
  fs::path dir = target.parent_path();
  std::string name = "." + target.stem().string() + ".tmp" + std::to_string(::getpid()) + "_" +
                     std::to_string(tag) + target.extension().string();
  return dir.empty() ? fs::path(name) : dir / name;
}

Status FsyncPath(const fs::path& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return MakeError(ErrorCode::kIo, std::strerror(errno), path.string());
  const int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return MakeError(ErrorCode::kIo, std::strerror(errno), path.string());
  return OkStatus();
}

}  // namespace

Status WriteFileAtomically(const fs::path& path, std::string_view bytes) {
  AtomicOutput out(path);
  int fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot create: ") + std::strerror(errno),
                     out.temp_path().string());
  }
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      return MakeError(ErrorCode::kIo, "write failed: " + why, path.string());
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    return MakeError(ErrorCode::kIo, std::string("flush failed: ") + std::strerror(errno),
                     path.string());
  }
  return out.Commit();
}

AtomicOutput::AtomicOutput(fs::path target)
    : target_(std::move(target)), temp_(TempNameFor(target_)) {}

AtomicOutput::~AtomicOutput() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

Status AtomicOutput::Commit() {
  std::error_code ec;
  if (!fs::exists(temp_, ec)) {
    return MakeError(ErrorCode::kIo, "nothing was written", target_.string());
  }
  IMPASTO_RETURN_IF_ERROR(FsyncPath(temp_));
  fs::rename(temp_, target_, ec);
  if (ec) return MakeError(ErrorCode::kIo, "rename failed: " + ec.message(), target_.string());
  committed_ = true;
  return OkStatus();
}

}  // namespace impasto
