#include "common/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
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

fs::path DirOf(const fs::path& p) {
  const fs::path d = p.parent_path();
  return d.empty() ? fs::path(".") : d;
}

Status FsyncPath(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return MakeError(ErrorCode::kIo, std::strerror(errno), path.string());
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return MakeError(ErrorCode::kIo, std::strerror(err), path.string());
  return OkStatus();
}

// rename(2) that fails with EEXIST instead of replacing.  renameat2(RENAME_NOREPLACE) where
// the filesystem has it; otherwise link(2) + unlink(2), which is just as atomic about the
// check (link never replaces).  Returns 0 or an errno.
int RenameNoReplaceErrno(const fs::path& from, const fs::path& to) {
  if (::renameat2(AT_FDCWD, from.c_str(), AT_FDCWD, to.c_str(), RENAME_NOREPLACE) == 0) return 0;
  if (errno != EINVAL && errno != ENOSYS && errno != ENOTSUP) return errno;
  if (::link(from.c_str(), to.c_str()) != 0) return errno;
  if (::unlink(from.c_str()) != 0) {
    const int err = errno;
    ::unlink(to.c_str());  // undo: a file under both names would be two jobs
    return err;
  }
  return 0;
}

Error RenameError(int err, const fs::path& from, const fs::path& to) {
  if (err == EEXIST) {
    return MakeError(ErrorCode::kInvalidArgument, "already exists (never overwritten)",
                     to.string());
  }
  if (err == ENOENT && ::access(from.c_str(), F_OK) != 0) {
    return MakeError(ErrorCode::kNotFound, "no such file to move", from.string());
  }
  return MakeError(ErrorCode::kIo,
                   "cannot move " + from.string() + " here: " + std::strerror(err), to.string());
}

// Renames the fsync'd temporary `temp` to `target` (replacing it or not) and fsyncs the
// directory.
Status PublishFile(const fs::path& temp, const fs::path& target, bool replace) {
  if (replace) {
    if (::rename(temp.c_str(), target.c_str()) != 0) {
      return MakeError(ErrorCode::kIo, std::string("rename failed: ") + std::strerror(errno),
                       target.string());
    }
  } else if (const int err = RenameNoReplaceErrno(temp, target); err != 0) {
    return RenameError(err, temp, target);
  }
  return FsyncDir(DirOf(target));
}

Status WriteImpl(const fs::path& path, std::string_view bytes, bool replace) {
  const fs::path temp = TempNameFor(path);
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo,
                     "cannot create the temporary " + temp.filename().string() + ": " +
                         std::strerror(errno),
                     path.string());
  }
  // Every exit below closes `fd` and, unless published, removes the temporary.
  auto fail = [&](const std::string& what, int err, bool close_fd) -> Error {
    if (close_fd) ::close(fd);
    ::unlink(temp.c_str());
    return MakeError(ErrorCode::kIo, what + ": " + std::strerror(err), path.string());
  };
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail("write failed", errno, true);
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) return fail("flush failed", errno, true);
  if (::close(fd) != 0) return fail("flush failed", errno, false);
  const Status published = PublishFile(temp, path, replace);
  if (!published.ok()) ::unlink(temp.c_str());  // gone already if the rename happened
  return published;
}

}  // namespace

Status WriteFileAtomically(const fs::path& path, std::string_view bytes) {
  return WriteImpl(path, bytes, /*replace=*/true);
}

Status WriteNewFileAtomically(const fs::path& path, std::string_view bytes) {
  return WriteImpl(path, bytes, /*replace=*/false);
}

Status FsyncDir(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    return MakeError(err == ENOENT ? ErrorCode::kNotFound : ErrorCode::kIo,
                     std::string("cannot open the directory to fsync it: ") + std::strerror(err),
                     dir.string());
  }
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) {
    return MakeError(ErrorCode::kIo, std::string("directory fsync failed: ") + std::strerror(err),
                     dir.string());
  }
  return OkStatus();
}

Status RenameNoReplace(const fs::path& from, const fs::path& to) {
  if (const int err = RenameNoReplaceErrno(from, to); err != 0) return RenameError(err, from, to);
  // The new name first: if only one of the two reaches the disk, the file is not lost.
  IMPASTO_RETURN_IF_ERROR(FsyncDir(DirOf(to)));
  std::error_code ec;
  if (fs::equivalent(DirOf(to), DirOf(from), ec)) return OkStatus();
  return FsyncDir(DirOf(from));
}

namespace {

// The PID in a temporary's name (TempNameFor: "." + stem + ".tmp" + pid + "_" + tag + ext);
// 0 when the name is not one of ours.
pid_t TemporaryOwner(const std::string& name) {
  if (name.size() < 2 || name[0] != '.') return 0;
  const size_t at = name.rfind(".tmp");
  if (at == std::string::npos || at == 0) return 0;
  size_t i = at + 4;
  pid_t pid = 0;
  size_t digits = 0;
  while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i])) && digits < 9) {
    pid = pid * 10 + (name[i] - '0');
    ++i, ++digits;
  }
  if (digits == 0 || i >= name.size() || name[i] != '_') return 0;
  ++i;
  size_t tag_digits = 0;
  while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]))) ++i, ++tag_digits;
  if (tag_digits == 0 || (i < name.size() && name[i] != '.')) return 0;
  return pid;
}

}  // namespace

Result<int> RemoveAbandonedTemporaries(const fs::path& dir) {
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) {
    if (ec == std::errc::no_such_file_or_directory) return 0;
    return MakeError(ErrorCode::kIo, "cannot list: " + ec.message(), dir.string());
  }
  int removed = 0;
  for (const fs::directory_entry& e : it) {
    if (!e.is_regular_file(ec)) continue;
    const pid_t pid = TemporaryOwner(e.path().filename().string());
    if (pid <= 0) continue;
    // Alive (or not ours to signal): kept.  Only "no such process" proves it abandoned.
    if (::kill(pid, 0) == 0 || errno != ESRCH) continue;
    if (fs::remove(e.path(), ec)) ++removed;
  }
  if (removed > 0) IMPASTO_RETURN_IF_ERROR(FsyncDir(dir));
  return removed;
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
  if (::rename(temp_.c_str(), target_.c_str()) != 0) {
    return MakeError(ErrorCode::kIo, std::string("rename failed: ") + std::strerror(errno),
                     target_.string());
  }
  committed_ = true;  // the temporary is gone even if the directory fsync fails
  return FsyncDir(DirOf(target_));
}

}  // namespace impasto
