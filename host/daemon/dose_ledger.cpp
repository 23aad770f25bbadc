// Dose ledger lines.
#include "daemon/dose_ledger.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include <nlohmann/json.hpp>

#include "daemon/journal.h"

namespace impasto::daemon {

std::optional<double> LuxSeconds(const LampExposure& e) {
  if (!e.illuminance_lux) return std::nullopt;
  // The longer of the two counts: a ledger of light damage may over-count, never under-count
  // (the controller's count can be short when its poll loop is late, the host's includes
  // command transit).
  const double ms = e.controller_on_ms ? std::max(*e.controller_on_ms, e.on_ms) : e.on_ms;
  return *e.illuminance_lux * ms / 1000.0;
}

Status AppendDose(const std::filesystem::path& ledger, const std::string& job,
                  const std::string& calibration_version,
                  const std::vector<LampExposure>& exposures) {
  std::string text;
  for (const LampExposure& e : exposures) {
    nlohmann::json j;
    j["t"] = UtcNow();
    j["job"] = job;
    j["calibration_version"] = calibration_version;
    j["lamp"] = e.lamp;
    j["rig_lamp"] = e.rig_lamp;
    j["on_ms"] = e.on_ms;
    j["controller_on_ms"] = e.controller_on_ms ? nlohmann::json(*e.controller_on_ms) : nlohmann::json();
    j["illuminance_lux"] = e.illuminance_lux ? nlohmann::json(*e.illuminance_lux) : nlohmann::json();
    const auto lux_s = LuxSeconds(e);
    j["lux_s"] = lux_s ? nlohmann::json(*lux_s) : nlohmann::json();
    text += j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  }
  const int fd = open(ledger.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot open the dose ledger: ") + std::strerror(errno),
                     ledger.string());
  }
  const bool ok = write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) &&
                  fsync(fd) == 0;
  const int err = errno;
  close(fd);
  if (!ok) {
    return MakeError(ErrorCode::kIo, std::string("dose ledger write failed: ") + std::strerror(err),
                     ledger.string());
  }
  return OkStatus();
}

}  // namespace impasto::daemon
