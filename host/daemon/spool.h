// The spool: an unattended job queue in four directories.
//   incoming/  a client drops NAME.json here (write elsewhere or as .NAME.json, then rename:
//              files starting with '.' or not ending in .json are ignored)
//   running/   the daemon claims a job by rename(2) from incoming/ — atomic, so two daemons
//              or a daemon and a client never both own a job
//   done/      NAME.json and NAME.result.json (archive, calibration version, timings)
//   failed/    NAME.json and NAME.result.json (the error, with where)
// Jobs run oldest first (modification time, then name).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/result.h"

namespace impasto::daemon {

// A job file: {"name": "...", "lamps": ["TOP", ...], "outputs": ["archive", "preview"]}.
// "lamps" absent = every lamp of the calibration bundle, in its order; "outputs" absent =
// both.  The archive is always written (it is what a job is for); "preview" adds preview.png.
struct JobSpec {
  std::string name;  // [A-Za-z0-9._-]{1,64}: it names the output folder
  std::vector<std::string> lamps;
  bool preview = true;
};

Result<JobSpec> ParseJob(const std::string& json_text, const std::string& where);

struct ClaimedJob {
  std::string file;                 // NAME.json
  std::filesystem::path path;       // in running/
};

class Spool {
 public:
  // Creates the four directories when missing.
  static Result<Spool> Open(const std::filesystem::path& root);

  // Job files waiting in incoming/, oldest first.
  std::vector<std::string> Pending() const;
  // Moves the oldest pending job to running/.  nullopt when none is waiting (or another
  // process took it first).
  Result<std::optional<ClaimedJob>> ClaimNext();
  // Jobs left in running/ (the daemon died during them).
  std::vector<ClaimedJob> Running() const;
  // Writes NAME.result.json into done/ or failed/ atomically, then moves the job file there.
  Status Finish(const ClaimedJob& job, bool ok, const nlohmann::json& result);

  std::filesystem::path dir(const std::string& sub) const { return root_ / sub; }
  const std::filesystem::path& root() const { return root_; }

 private:
  explicit Spool(std::filesystem::path root) : root_(std::move(root)) {}
  std::filesystem::path root_;
};

// "NAME.json" -> "NAME.result.json".
std::string ResultFileName(const std::string& job_file);

}  // namespace impasto::daemon
