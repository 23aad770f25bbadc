// Fuzzes daemon::ParseJob, which reads the job files clients drop into the spool.
// Invariants beyond "no crash":
//   - a refusal names the job file, and a field ("<file>: lamps") unless the whole file is
//     not a JSON object;
//   - an accepted job is what spool.h promises: a valid name, an artwork, distinct lamps;
//   - round trip: the job written back as a job file parses to the same JobSpec.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "daemon/spool.h"
#include "fuzz_util.h"

namespace {
using impasto::daemon::JobSpec;

constexpr const char* kWhere = "incoming/job.json";

nlohmann::json ToJson(const JobSpec& s) {
  nlohmann::json j = {{"name", s.name}, {"artwork", s.artwork}, {"resume", s.resume}};
  if (!s.lamps.empty()) j["lamps"] = s.lamps;
  j["outputs"] = s.preview ? nlohmann::json{"archive", "preview"} : nlohmann::json{"archive"};
  return j;
}

bool Same(const JobSpec& a, const JobSpec& b) {
  return a.name == b.name && a.artwork == b.artwork && a.lamps == b.lamps &&
         a.preview == b.preview && a.resume == b.resume;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const auto spec = impasto::daemon::ParseJob(text, kWhere);
  if (!spec.ok()) {
    const impasto::Error& e = spec.error();
    impasto::fuzz::CheckErrorNames(e, kWhere);
    FUZZ_CHECK(e.code == impasto::ErrorCode::kParse || e.where.size() >= std::string(kWhere).size() + 2,
               "a field error names the field: " + e.ToString());
    return 0;
  }
  const JobSpec& s = spec.value();
  FUZZ_CHECK(!s.name.empty() && s.name.size() <= 64, "name length");
  FUZZ_CHECK(!s.artwork.empty(), "artwork defaults to the name");
  for (size_t i = 0; i < s.lamps.size(); ++i) {
    FUZZ_CHECK(!s.lamps[i].empty(), "lamp name");
    FUZZ_CHECK(std::find(s.lamps.begin() + static_cast<std::ptrdiff_t>(i) + 1, s.lamps.end(),
                         s.lamps[i]) == s.lamps.end(),
               "lamps are distinct");
  }
  const auto again = impasto::daemon::ParseJob(ToJson(s).dump(), kWhere);
  FUZZ_CHECK(again.ok(), "re-encoded job parses: " + (again.ok() ? "" : again.error().ToString()));
  FUZZ_CHECK(Same(s, again.value()), "job round trip");
  return 0;
}
