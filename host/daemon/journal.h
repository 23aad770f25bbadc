// The journal: an append-only file of JSON lines, one per state change of the daemon or a job
// (claimed, capturing, frame, processing, done, failed, interrupted, started, stopped).  Each
// line is written with one write(2) on an O_APPEND descriptor and fsync'd before Append
// returns, so after a power cut the file holds every change that was acknowledged and at most
// one torn last line (ReadJournal reports it rather than failing).  Open repairs such a tail
// before appending: otherwise the next line would be glued to the torn one and the file would
// no longer read (measured).
#pragma once

#include <filesystem>
#include <mutex>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/result.h"

namespace impasto::daemon {

// UTC now as "YYYY-MM-DDTHH:MM:SS.mmmZ".
std::string UtcNow();

class Journal {
 public:
  Journal() = default;
  ~Journal();
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  // Opens (creating, and fsyncing its directory when new) the file for appending.  A file
  // that does not end in '\n' has a torn last line (a crash mid-write; never acknowledged):
  // it is truncated to the end of its last whole line (ftruncate + fsync) and the line
  // {"event": "journal_repaired", "bytes_dropped": N} is appended.
  Status Open(const std::filesystem::path& path);
  // Adds "t" (UTC) and "event" to `fields` and appends the line durably.  Thread-safe.
  Status Append(const std::string& event, nlohmann::json fields = nlohmann::json::object());
  const std::filesystem::path& path() const { return path_; }

 private:
  Status AppendLocked(const std::string& event, nlohmann::json fields);  // mu_ held
  void CloseLocked();

  std::mutex mu_;
  int fd_ = -1;
  std::filesystem::path path_;
};

struct JournalContents {
  std::vector<nlohmann::json> entries;
  bool torn_tail = false;  // the last line was incomplete (a crash mid-write) and was skipped
};

// Reads every line; a malformed line other than the last is an error naming its line number.
Result<JournalContents> ReadJournal(const std::filesystem::path& path);

}  // namespace impasto::daemon
