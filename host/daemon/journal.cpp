// Journal: durable JSON lines.
#include "daemon/journal.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <fstream>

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

Journal::~Journal() {
  if (fd_ >= 0) close(fd_);
}

Status Journal::Open(const std::filesystem::path& path) {
  std::lock_guard lock(mu_);
  if (fd_ >= 0) close(fd_);
  fd_ = open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot open the journal: ") + std::strerror(errno),
                     path.string());
  }
  path_ = path;
  return OkStatus();
}

Status Journal::Append(const std::string& event, nlohmann::json fields) {
  fields["t"] = UtcNow();
  fields["event"] = event;
  // dump() with the replace handler: a job name with invalid UTF-8 must not make a state
  // change unrecordable.
  const std::string line = fields.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::lock_guard lock(mu_);
  if (fd_ < 0) return MakeError(ErrorCode::kInternal, "journal is not open", path_.string());
  // One write of the whole line: with O_APPEND concurrent writers never interleave within it.
  const ssize_t n = write(fd_, line.data(), line.size());
  if (n != static_cast<ssize_t>(line.size())) {
    return MakeError(ErrorCode::kIo, std::string("journal write failed: ") + std::strerror(errno),
                     path_.string());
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
  std::vector<std::string> lines;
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
