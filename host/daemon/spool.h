// The spool: an unattended job queue in five directories.
//   incoming/     a client drops NAME.json here (write elsewhere or as .NAME.json, then
//                 rename: files starting with '.' or not ending in .json are ignored)
//   running/      the daemon claims a job by rename(2) from incoming/ — atomic, so two
//                 daemons or a daemon and a client never both own a job
//   done/         NAME.json and NAME.result.json (archive, calibration version, timings)
//   failed/       NAME.json and NAME.result.json (the error, with where); a refused job as
//                 NAME.refused-<UTC>[-k].json and its .result.json
//   interrupted/  NAME.json and NAME.result.json: a job the daemon died during (it may have
//                 exposed the painting); a person may Resume it; earlier results stay as
//                 NAME.resumed-<UTC>[-k].result.json
// Jobs run oldest first (modification time, then name).
//
// Nothing filed is ever overwritten: every move and every result file is created with a
// no-replace rename, so a second job of a name already used cannot hide the first one's
// record.  Every rename and new file is followed by an fsync of the directories concerned
// (common/atomic_file.h): once a call has returned, a power cut cannot undo it (measured:
// without it a claimed job could reappear in incoming/ and be dosed twice).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/result.h"

namespace impasto::daemon {

// A job file: {"name": "...", "artwork": "...", "lamps": ["TOP", ...],
// "outputs": ["archive", "preview"], "resume": false}.
// "name" is required; "artwork" absent = the job's name; "lamps" absent = every lamp of the
// calibration bundle, in its order; "outputs" absent = both; "resume" absent = false.  The
// archive is always written (it is what a job is for); "preview" adds preview.png.  Any other
// key is an error naming it.
struct JobSpec {
  std::string name;  // [A-Za-z0-9._-]{1,64}: it names the output folder
  // The artwork's id, for the dose history: 1-128 characters (UTF-8 code points), none of
  // them a control character (C0, DEL, C1).  Defaults to `name`.
  std::string artwork;
  std::vector<std::string> lamps;
  bool preview = true;
  // Set by Spool::Resume: a person chose to run an interrupted job again (the painting may
  // have had part of its light already).
  bool resume = false;
};

Result<JobSpec> ParseJob(const std::string& json_text, const std::string& where);

struct ClaimedJob {
  std::string file;                 // NAME.json
  std::filesystem::path path;       // in running/ (in interrupted/ from Interrupted())
};

class Spool {
 public:
  // Creates the five directories when missing (fsyncing the directories that gained them).
  static Result<Spool> Open(const std::filesystem::path& root);

  // Job files waiting in incoming/, oldest first.
  std::vector<std::string> Pending() const;
  // Moves the oldest pending job to running/ (fsyncing both directories).  nullopt when none
  // is waiting (or another process took it first).  A pending file whose name is already in
  // running/ is skipped (left in incoming/), never moved over the running one.
  Result<std::optional<ClaimedJob>> ClaimNext();
  // Jobs left in running/ (the daemon died during them).
  std::vector<ClaimedJob> Running() const;

  // True when done/, failed/ or interrupted/ already holds `job_file` (NAME.json, as Pending()
  // gives it) or its NAME.result.json: a job of that name was run (or started) before, and a
  // second one would collide with its record.  Refused jobs (NAME.refused-*) do not count.
  bool FileUsed(const std::string& job_file) const;

  // Writes NAME.result.json into done/ or failed/ atomically, then moves the job file there.
  // Never overwrites: when done/ or failed/ already holds NAME.json or NAME.result.json
  // nothing is changed and the error (kInvalidArgument, "already exists") names that file.
  // If the move fails, the result file just written is removed again.
  Status Finish(const ClaimedJob& job, bool ok, const nlohmann::json& result);

  // Files a job that may not run (e.g. FileUsed) straight into failed/ under a name that
  // collides with nothing: NAME.refused-<UTC YYYYMMDDTHHMMSSZ>[-k].json with its
  // .result.json beside it (`result`, written first).  Never overwrites anything.  The first
  // form takes it from incoming/ (`incoming_file` as Pending() gives it), without claiming
  // it; the second from running/ after ClaimNext.  `filed_as`, when given, receives the
  // job's new file name in failed/.
  Status Refuse(const std::string& incoming_file, const nlohmann::json& result,
                std::string* filed_as = nullptr);
  Status Refuse(const ClaimedJob& job, const nlohmann::json& result,
                std::string* filed_as = nullptr);

  // running/NAME.json -> interrupted/NAME.json, with `result` as interrupted/NAME.result.json
  // (written first, atomically).  Never overwrites: an error names the file that exists.
  Status Interrupt(const ClaimedJob& job, const nlohmann::json& result);
  // running/NAME.json -> incoming/NAME.json: a claimed job the booth could not start after
  // all (the controller latched between the claim and the first lamp; nothing was lit) goes
  // back to the queue untouched.  Never overwrites.
  Status Unclaim(const ClaimedJob& job);
  // Jobs in interrupted/, oldest first (path in interrupted/).
  std::vector<ClaimedJob> Interrupted() const;
  // Puts an interrupted job back in the queue: interrupted/NAME.json -> incoming/NAME.json
  // with "resume": true added (written as incoming/.NAME.json, then renamed).
  // interrupted/NAME.result.json stays, renamed NAME.resumed-<UTC>[-k].result.json, so the
  // history is kept.  `name_or_file` is NAME or NAME.json.  Errors name the file: no
  // interrupted/NAME.json (kNotFound), incoming/NAME.json already there (kInvalidArgument),
  // or the job file is not a JSON object (kParse).
  Status Resume(const std::string& name_or_file);

  std::filesystem::path dir(const std::string& sub) const { return root_ / sub; }
  const std::filesystem::path& root() const { return root_; }

 private:
  explicit Spool(std::filesystem::path root) : root_(std::move(root)) {}
  // Result file first (no replace), then the job file (no replace); undoes the first if the
  // second fails.
  Status File(const std::filesystem::path& job_path, const std::filesystem::path& dest_dir,
              const std::string& dest_file, const nlohmann::json& result);
  Status RefuseFrom(const std::filesystem::path& job_path, const std::string& job_file,
                    const nlohmann::json& result, std::string* filed_as);

  std::filesystem::path root_;
};

// "NAME.json" -> "NAME.result.json".
std::string ResultFileName(const std::string& job_file);

}  // namespace impasto::daemon
