// Spool directories and job files.
#include "daemon/spool.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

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

}  // namespace

std::string ResultFileName(const std::string& job_file) {
  const std::string stem = job_file.ends_with(".json") ? job_file.substr(0, job_file.size() - 5)
                                                        : job_file;
  return stem + ".result.json";
}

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
  return spec;
}

Result<Spool> Spool::Open(const fs::path& root) {
  for (const char* sub : {"incoming", "running", "done", "failed"}) {
    std::error_code ec;
    fs::create_directories(root / sub, ec);
    if (ec) {
      return MakeError(ErrorCode::kIo, "cannot create the spool directory: " + ec.message(),
                       (root / sub).string());
    }
  }
  return Spool(root);
}

std::vector<std::string> Spool::Pending() const { return JobsIn(dir("incoming")); }

Result<std::optional<ClaimedJob>> Spool::ClaimNext() {
  for (const std::string& file : Pending()) {
    const fs::path from = dir("incoming") / file;
    const fs::path to = dir("running") / file;
    if (std::rename(from.c_str(), to.c_str()) == 0) return std::optional<ClaimedJob>(ClaimedJob{file, to});
    if (errno == ENOENT) continue;  // someone else claimed it between the scan and the rename
    return MakeError(ErrorCode::kIo, std::string("cannot claim the job: ") + std::strerror(errno),
                     from.string());
  }
  return std::optional<ClaimedJob>();
}

std::vector<ClaimedJob> Spool::Running() const {
  std::vector<ClaimedJob> out;
  for (const std::string& file : JobsIn(dir("running"))) out.push_back({file, dir("running") / file});
  return out;
}

Status Spool::Finish(const ClaimedJob& job, bool ok, const nlohmann::json& result) {
  const fs::path dest = dir(ok ? "done" : "failed");
  IMPASTO_RETURN_IF_ERROR(WriteFileAtomically(
      dest / ResultFileName(job.file),
      result.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n"));
  const fs::path to = dest / job.file;
  if (std::rename(job.path.c_str(), to.c_str()) != 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot move the job: ") + std::strerror(errno),
                     job.path.string());
  }
  return OkStatus();
}

}  // namespace impasto::daemon
