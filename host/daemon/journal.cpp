// Journal: durable JSON lines.
#include "daemon/journal.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>

#include "common/atomic_file.h"

namespace impasto::daemon {

std::string UtcNow() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                      now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%S", &tm);
  char millis[8];
  std::snprintf(millis, sizeof millis, ".%03dZ", static_cast<int>(ms % 1000));
  return std::string(date) + millis;
}

namespace {

// Truncates a file that does not end in '\n' to the end of its last whole line and fsyncs it.
// Returns the bytes dropped (0: nothing was torn).
Result<long long> RepairTornTail(int fd, const std::filesystem::path& path) {
  auto io_error = [&](const std::string& what, int err) {
    return MakeError(ErrorCode::kIo, what + ": " + std::strerror(err), path.string());
  };
  struct stat st {};
  if (fstat(fd, &st) != 0) return io_error("cannot stat the journal", errno);
  const off_t size = st.st_size;
  // Scan backwards from the end for the last '\n'; [0, keep) are then whole lines.
  char buf[4096];
  off_t keep = size;
  bool found = false;
  while (keep > 0 && !found) {
    const off_t chunk = std::min<off_t>(keep, static_cast<off_t>(sizeof buf));
    const off_t from = keep - chunk;
    const ssize_t n = pread(fd, buf, static_cast<size_t>(chunk), from);
    if (n != static_cast<ssize_t>(chunk)) {
      return io_error("cannot read the journal's tail", n < 0 ? errno : EIO);
    }
    keep = from;
    for (ssize_t i = n - 1; i >= 0 && !found; --i) {
      if (buf[i] == '\n') {
        keep = from + i + 1;
        found = true;
      }
    }
  }
  if (keep == size) return 0LL;  // empty, or ends in '\n': nothing torn
  if (ftruncate(fd, keep) != 0) return io_error("cannot truncate the journal's torn tail", errno);
  if (fsync(fd) != 0) return io_error("journal fsync failed", errno);
  return static_cast<long long>(size - keep);
}

}  // namespace

Journal::~Journal() { CloseLocked(); }

void Journal::CloseLocked() {
  if (fd_ >= 0) close(fd_);
  fd_ = -1;
}

Status Journal::Open(const std::filesystem::path& path) {
  std::lock_guard lock(mu_);
  CloseLocked();
  path_ = path;
  std::error_code ec;
  const bool existed = std::filesystem::exists(path, ec);
  const int fd = open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot open the journal: ") + std::strerror(errno),
                     path.string());
  }
  if (!existed) {
    // A new file's directory entry is only durable once its directory is fsync'd.
    const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : ".";
    if (Status s = FsyncDir(dir); !s.ok()) {
      close(fd);
      return s;
    }
  }
  Result<long long> dropped = RepairTornTail(fd, path);
  if (!dropped.ok()) {
    close(fd);
    return dropped.error();
  }
  fd_ = fd;
  if (*dropped > 0) return AppendLocked("journal_repaired", {{"bytes_dropped", *dropped}});
  return OkStatus();
}

Status Journal::Append(const std::string& event, nlohmann::json fields) {
  std::lock_guard lock(mu_);
  return AppendLocked(event, std::move(fields));
}

Status Journal::AppendLocked(const std::string& event, nlohmann::json fields) {
  fields["t"] = UtcNow();
  fields["event"] = event;
  // dump() with the replace handler: a job name with invalid UTF-8 must not make a state
  // change unrecordable.
  const std::string line = fields.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  if (fd_ < 0) return MakeError(ErrorCode::kInternal, "journal is not open", path_.string());
  struct stat st {};
  if (fstat(fd_, &st) != 0) {
    return MakeError(ErrorCode::kIo,
                     std::string("cannot stat the journal: ") + std::strerror(errno),
                     path_.string());
  }
  // One write of the whole line: with O_APPEND concurrent writers never interleave within it.
  const ssize_t n = write(fd_, line.data(), line.size());
  if (n != static_cast<ssize_t>(line.size())) {
    const std::string why = n < 0 ? std::strerror(errno) : "short write (disk full?)";
    // Cut a partial line off again, or the next line would be glued to it.
    if (n > 0 && ftruncate(fd_, st.st_size) == 0) fsync(fd_);
    return MakeError(ErrorCode::kIo, "journal write failed: " + why, path_.string());
  }
  if (fsync(fd_) != 0) {
    return MakeError(ErrorCode::kIo, std::string("journal fsync failed: ") + std::strerror(errno),
                     path_.string());
  }
  return OkStatus();
}

Result<JournalContents> ReadJournal(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open the journal", path.string());
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  JournalContents out;
  size_t start = 0;
  int line_no = 0;
  while (start < text.size()) {
    const size_t nl = text.find('\n', start);
    ++line_no;
    const bool complete = nl != std::string::npos;
    const std::string line = text.substr(start, complete ? nl - start : std::string::npos);
    start = complete ? nl + 1 : text.size();
    if (line.empty()) continue;
    auto j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || !j.is_object()) {
      if (!complete) {
        out.torn_tail = true;  // a crash between write and fsync: the last line is partial
        break;
      }
      return MakeError(ErrorCode::kParse, "journal line is not a JSON object",
                       path.string() + ":" + std::to_string(line_no));
    }
    out.entries.push_back(std::move(j));
  }
  return out;
}

}  // namespace impasto::daemon
