// Spool directories and job files.
#include "daemon/spool.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"

namespace impasto::daemon {
namespace fs = std::filesystem;
namespace {

bool IsJobFile(const fs::directory_entry& e) {
  const std::string name = e.path().filename().string();
  return e.is_regular_file() && !name.empty() && name[0] != '.' && name.size() > 5 &&
         name.ends_with(".json") && !name.ends_with(".result.json");
}

std::vector<std::string> JobsIn(const fs::path& dir) {
  std::vector<std::pair<fs::file_time_type, std::string>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!IsJobFile(e)) continue;
    std::error_code tec;
    found.emplace_back(fs::last_write_time(e.path(), tec), e.path().filename().string());
  }
  std::sort(found.begin(), found.end());
  std::vector<std::string> out;
  for (auto& f : found) out.push_back(std::move(f.second));
  return out;
}

bool ValidName(const std::string& n) {
  if (n.empty() || n.size() > 64 || n == "." || n == "..") return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '.' || c == '_' || c == '-';
  });
}

// 1-128 code points of valid UTF-8, none a control character (C0, DEL, C1), not only spaces.
bool ValidArtwork(const std::string& a) {
  size_t count = 0;
  bool only_spaces = true;
  for (size_t i = 0; i < a.size(); ++count) {
    const auto b = static_cast<unsigned char>(a[i]);
    const int len = b < 0x80           ? 1
                    : (b >> 5) == 0x6  ? 2
                    : (b >> 4) == 0xE  ? 3
                    : (b >> 3) == 0x1E ? 4
                                       : 0;
    if (len == 0 || i + len > a.size()) return false;
    uint32_t cp = len == 1 ? b : b & (0x7F >> len);
    for (int k = 1; k < len; ++k) {
      const auto c = static_cast<unsigned char>(a[i + k]);
      if ((c >> 6) != 0x2) return false;
      cp = (cp << 6) | (c & 0x3F);
    }
    if (cp < 0x20 || (cp >= 0x7F && cp <= 0x9F)) return false;
    only_spaces &= cp == ' ';
    i += len;
  }
  return count >= 1 && count <= 128 && !only_spaces;
}

// A name as a directory listing gives it: no separators, not "." or "..".
bool PlainFileName(const std::string& f) {
  return !f.empty() && f != "." && f != ".." && f.find('/') == std::string::npos &&
         f.find('\0') == std::string::npos;
}

// Anything there at all (a dangling link too); an unreadable status counts as there.
bool Exists(const fs::path& p) {
  std::error_code ec;
  return fs::symlink_status(p, ec).type() != fs::file_type::not_found;
}

std::string Stem(const std::string& job_file) {
  return job_file.ends_with(".json") ? job_file.substr(0, job_file.size() - 5) : job_file;
}

// UTC now as "YYYYMMDDTHHMMSSZ": part of file names, so no ':'.
std::string CompactUtcNow() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

std::string ResultText(const nlohmann::json& result) {
  return result.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

Error AlreadyExists(const fs::path& p) {
  return MakeError(ErrorCode::kInvalidArgument,
                   "already exists: a job of this name was filed before, and a record is never "
                   "overwritten",
                   p.string());
}

// How many "-k" suffixes to try for a unique name within one second.
constexpr int kMaxSuffix = 1000;

std::string Suffixed(const std::string& base, int k) {
  return k == 0 ? base : base + "-" + std::to_string(k);
}

}  // namespace

std::string ResultFileName(const std::string& job_file) { return Stem(job_file) + ".result.json"; }

Result<JobSpec> ParseJob(const std::string& json_text, const std::string& where) {
  const auto j = nlohmann::json::parse(json_text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return MakeError(ErrorCode::kParse, "job file is not a JSON object", where);
  }
  JobSpec spec;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& key = it.key();
    const auto& v = it.value();
    if (key == "name") {
      if (!v.is_string() || !ValidName(v.get<std::string>())) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "must be 1-64 characters of A-Z a-z 0-9 . _ -", where + ": name");
      }
      spec.name = v.get<std::string>();
    } else if (key == "artwork") {
      if (!v.is_string() || !ValidArtwork(v.get<std::string>())) {
        return MakeError(ErrorCode::kInvalidArgument,
                         "must be the artwork's id: 1-128 characters, no control characters",
                         where + ": artwork");
      }
      spec.artwork = v.get<std::string>();
    } else if (key == "resume") {
      if (!v.is_boolean()) {
        return MakeError(ErrorCode::kInvalidArgument, "must be true or false", where + ": resume");
      }
      spec.resume = v.get<bool>();
    } else if (key == "lamps") {
      if (!v.is_array() || v.empty()) {
        return MakeError(ErrorCode::kInvalidArgument, "must be a non-empty list of lamp names",
                         where + ": lamps");
      }
      for (const auto& l : v) {
        if (!l.is_string() || l.get<std::string>().empty()) {
          return MakeError(ErrorCode::kInvalidArgument, "lamp names must be strings",
                           where + ": lamps");
        }
        const std::string name = l.get<std::string>();
        if (std::find(spec.lamps.begin(), spec.lamps.end(), name) != spec.lamps.end()) {
          return MakeError(ErrorCode::kInvalidArgument, "lamp \"" + name + "\" is listed twice",
                           where + ": lamps");
        }
        spec.lamps.push_back(name);
      }
    } else if (key == "outputs") {
      if (!v.is_array()) {
        return MakeError(ErrorCode::kInvalidArgument, "must be a list", where + ": outputs");
      }
      spec.preview = false;
      for (const auto& o : v) {
        const std::string s = o.is_string() ? o.get<std::string>() : "";
        if (s == "preview") {
          spec.preview = true;
        } else if (s != "archive") {
          return MakeError(ErrorCode::kInvalidArgument,
                           "unknown output \"" + o.dump() + "\" (archive, preview)",
                           where + ": outputs");
        }
      }
    } else {
      return MakeError(ErrorCode::kInvalidArgument, "unknown key \"" + key + "\"",
                       where + ": " + key);
    }
  }
  if (spec.name.empty()) return MakeError(ErrorCode::kNotFound, "required key is missing", where + ": name");
  if (spec.artwork.empty()) spec.artwork = spec.name;
  return spec;
}

Result<Spool> Spool::Open(const fs::path& root) {
  std::error_code ec;
  const bool made_root = fs::create_directories(root, ec);
  if (ec) {
    return MakeError(ErrorCode::kIo, "cannot create the spool directory: " + ec.message(),
                     root.string());
  }
  if (made_root) {
    IMPASTO_RETURN_IF_ERROR(FsyncDir(root.has_parent_path() ? root.parent_path() : "."));
  }
  bool made_sub = false;
  for (const char* sub : {"incoming", "running", "done", "failed", "interrupted"}) {
    made_sub |= fs::create_directories(root / sub, ec);
    if (ec) {
      return MakeError(ErrorCode::kIo, "cannot create the spool directory: " + ec.message(),
                       (root / sub).string());
    }
  }
  if (made_sub) IMPASTO_RETURN_IF_ERROR(FsyncDir(root));
  return Spool(root);
}

std::vector<std::string> Spool::Pending() const { return JobsIn(dir("incoming")); }

Result<std::optional<ClaimedJob>> Spool::ClaimNext() {
  for (const std::string& file : Pending()) {
    const fs::path from = dir("incoming") / file;
    const fs::path to = dir("running") / file;
    const Status moved = RenameNoReplace(from, to);
    if (moved.ok()) return std::optional<ClaimedJob>(ClaimedJob{file, to});
    const ErrorCode code = moved.error().code;
    if (code == ErrorCode::kNotFound) continue;  // someone else claimed it after the scan
    if (code == ErrorCode::kInvalidArgument && Exists(from)) continue;  // one of that name runs
    // Includes a claim whose directory fsync failed: the job is in running/ but not durably
    // out of incoming/, so it is not run now (the next start files it as interrupted).
    return Error{moved.error().code, "cannot claim the job: " + moved.error().message,
                 moved.error().where};
  }
  return std::optional<ClaimedJob>();
}

std::vector<ClaimedJob> Spool::Running() const {
  std::vector<ClaimedJob> out;
  for (const std::string& file : JobsIn(dir("running"))) out.push_back({file, dir("running") / file});
  return out;
}

std::vector<ClaimedJob> Spool::Interrupted() const {
  std::vector<ClaimedJob> out;
  for (const std::string& file : JobsIn(dir("interrupted"))) {
    out.push_back({file, dir("interrupted") / file});
  }
  return out;
}

bool Spool::FileUsed(const std::string& job_file) const {
  if (!PlainFileName(job_file)) return false;
  for (const char* sub : {"done", "failed", "interrupted"}) {
    if (Exists(dir(sub) / job_file) || Exists(dir(sub) / ResultFileName(job_file))) return true;
  }
  return false;
}

Status Spool::File(const fs::path& job_path, const fs::path& dest_dir,
                   const std::string& dest_file, const nlohmann::json& result) {
  const fs::path result_path = dest_dir / ResultFileName(dest_file);
  IMPASTO_RETURN_IF_ERROR(WriteNewFileAtomically(result_path, ResultText(result)));
  const Status moved = RenameNoReplace(job_path, dest_dir / dest_file);
  if (!moved.ok() && (moved.error().code != ErrorCode::kIo || Exists(job_path))) {
    // The job did not move: take the result back, or it would block this name for good.
    std::error_code ec;
    fs::remove(result_path, ec);
    (void)FsyncDir(dest_dir);
  }
  return moved;
}

Status Spool::Finish(const ClaimedJob& job, bool ok, const nlohmann::json& result) {
  for (const char* sub : {"done", "failed"}) {
    for (const std::string& f : {job.file, ResultFileName(job.file)}) {
      if (Exists(dir(sub) / f)) return AlreadyExists(dir(sub) / f);
    }
  }
  return File(job.path, dir(ok ? "done" : "failed"), job.file, result);
}

Status Spool::Interrupt(const ClaimedJob& job, const nlohmann::json& result) {
  for (const std::string& f : {job.file, ResultFileName(job.file)}) {
    if (Exists(dir("interrupted") / f)) return AlreadyExists(dir("interrupted") / f);
  }
  return File(job.path, dir("interrupted"), job.file, result);
}

Status Spool::Unclaim(const ClaimedJob& job) {
  return RenameNoReplace(job.path, dir("incoming") / job.file);
}

Status Spool::Refuse(const std::string& incoming_file, const nlohmann::json& result,
                     std::string* filed_as) {
  const fs::path from = dir("incoming") / incoming_file;
  if (!PlainFileName(incoming_file) || !Exists(from)) {
    return MakeError(ErrorCode::kNotFound, "no such job waiting", from.string());
  }
  return RefuseFrom(from, incoming_file, result, filed_as);
}

Status Spool::Refuse(const ClaimedJob& job, const nlohmann::json& result, std::string* filed_as) {
  return RefuseFrom(job.path, job.file, result, filed_as);
}

Status Spool::RefuseFrom(const fs::path& job_path, const std::string& job_file,
                         const nlohmann::json& result, std::string* filed_as) {
  const fs::path failed = dir("failed");
  const std::string base = Stem(job_file) + ".refused-" + CompactUtcNow();
  for (int k = 0; k < kMaxSuffix; ++k) {
    const std::string name = Suffixed(base, k) + ".json";
    if (Exists(failed / name) || Exists(failed / ResultFileName(name))) continue;
    const Status s = File(job_path, failed, name, result);
    if (s.ok()) {
      if (filed_as != nullptr) *filed_as = name;
      return s;
    }
    // Lost a race for this name (another daemon refusing the same name this second): next k.
    if (s.error().code == ErrorCode::kInvalidArgument && Exists(job_path)) continue;
    return s;
  }
  return MakeError(ErrorCode::kIo, "no free name to file the refused job under",
                   (failed / (base + ".json")).string());
}

Status Spool::Resume(const std::string& name_or_file) {
  const std::string file = name_or_file.ends_with(".json") ? name_or_file : name_or_file + ".json";
  if (!PlainFileName(file) || file[0] == '.') {
    return MakeError(ErrorCode::kInvalidArgument, "not a job name", name_or_file);
  }
  const fs::path from = dir("interrupted") / file;
  const fs::path to = dir("incoming") / file;
  if (!Exists(from)) {
    return MakeError(ErrorCode::kNotFound, "no such interrupted job", from.string());
  }
  if (Exists(to)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "already exists: a job of this name is waiting; not resumed", to.string());
  }
  std::ifstream in(from, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  if (!in) return MakeError(ErrorCode::kIo, "cannot read the interrupted job", from.string());
  nlohmann::json job = nlohmann::json::parse(text.str(), nullptr, false);
  if (job.is_discarded() || !job.is_object()) {
    return MakeError(ErrorCode::kParse, "job file is not a JSON object", from.string());
  }
  job["resume"] = true;
  // Staged under a dot name, which Pending() ignores, so the queue never sees half a file.
  const fs::path staged = dir("incoming") / ("." + file);
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(staged, ResultText(job)));
  auto unstage = [&] {
    std::error_code ec;
    fs::remove(staged, ec);
  };

  // Keep the interrupted run's result under a name of its own.
  const fs::path old_result = dir("interrupted") / ResultFileName(file);
  fs::path kept_result;
  if (Exists(old_result)) {
    const std::string base = Stem(file) + ".resumed-" + CompactUtcNow();
    for (int k = 0; k < kMaxSuffix && kept_result.empty(); ++k) {
      const fs::path candidate = dir("interrupted") / (Suffixed(base, k) + ".result.json");
      const Status s = RenameNoReplace(old_result, candidate);
      if (s.ok()) {
        kept_result = candidate;
      } else if (s.error().code != ErrorCode::kInvalidArgument) {
        unstage();
        return s;
      }
    }
    if (kept_result.empty()) {
      unstage();
      return MakeError(ErrorCode::kIo, "no free name to keep the interrupted result under",
                       old_result.string());
    }
  }

  // Queue it.  Then drop interrupted/NAME.json: a crash in between leaves both, and the
  // daemon refuses the queued copy (FileUsed) rather than lose the job; Resume can be
  // repeated.
  if (const Status queued = RenameNoReplace(staged, to); !queued.ok()) {
    if (Exists(staged)) {
      unstage();
      if (!kept_result.empty()) (void)RenameNoReplace(kept_result, old_result);
    }
    return queued;
  }
  std::error_code ec;
  fs::remove(from, ec);
  if (ec) {
    return MakeError(ErrorCode::kIo, "job queued again, but cannot remove it here: " + ec.message(),
                     from.string());
  }
  return FsyncDir(dir("interrupted"));
}

}  // namespace impasto::daemon
