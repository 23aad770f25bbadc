#include "rig/sequence_file.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "protocol/messages.h"

namespace impasto::rig {
namespace {

Result<uint32_t> Field(const nlohmann::json& step, const char* name, uint32_t min, uint32_t max,
                       const std::string& where) {
  std::string at = where + ": " + name;
  if (!step.contains(name)) return MakeError(ErrorCode::kParse, "missing field", at);
  const auto& v = step[name];
  if (!v.is_number_integer()) return MakeError(ErrorCode::kParse, "must be an integer", at);
  int64_t x = v.get<int64_t>();
  if (x < min || x > max) {
    return MakeError(ErrorCode::kOutOfRange, std::to_string(x) + " outside " +
                     std::to_string(min) + ".." + std::to_string(max), at);
  }
  return static_cast<uint32_t>(x);
}

}  // namespace

Result<std::vector<SequenceStep>> ParseSequence(const std::string& json_text,
                                                const std::string& where) {
  nlohmann::json doc = nlohmann::json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded()) return MakeError(ErrorCode::kParse, "not valid JSON", where);
  if (!doc.is_object() || !doc.contains("steps") || !doc["steps"].is_array()) {
    return MakeError(ErrorCode::kParse, "expected an object with a \"steps\" array", where);
  }
  const auto& steps = doc["steps"];
  if (steps.empty() || steps.size() > IMPASTO_MAX_STEPS) {
    return MakeError(ErrorCode::kOutOfRange, "a sequence has 1-" +
                     std::to_string(IMPASTO_MAX_STEPS) + " steps, not " +
                     std::to_string(steps.size()), where + ": steps");
  }
  std::vector<SequenceStep> out;
  for (size_t i = 0; i < steps.size(); ++i) {
    std::string at = where + ": steps[" + std::to_string(i) + "]";
    const auto& s = steps[i];
    if (!s.is_object()) return MakeError(ErrorCode::kParse, "a step must be an object", at);
    SequenceStep step;
    if (!s.contains("lamps") || !s["lamps"].is_array()) {
      return MakeError(ErrorCode::kParse, "missing \"lamps\" array", at + ": lamps");
    }
    for (const auto& lamp : s["lamps"]) {
      if (!lamp.is_number_integer() || lamp.get<int64_t>() < 0 ||
          lamp.get<int64_t>() >= IMPASTO_LAMP_COUNT) {
        return MakeError(ErrorCode::kOutOfRange, "lamp index must be 0-8, got " + lamp.dump(),
                         at + ": lamps");
      }
      step.lamp_mask |= static_cast<uint16_t>(1u << lamp.get<int>());
    }
    IMPASTO_ASSIGN_OR_RETURN(uint32_t settle, Field(s, "settle_ms", 0, IMPASTO_MAX_SETTLE_MS, at));
    IMPASTO_ASSIGN_OR_RETURN(uint32_t pulse,
                             Field(s, "trigger_pulse_us", 1, IMPASTO_MAX_TRIGGER_PULSE_US, at));
    IMPASTO_ASSIGN_OR_RETURN(uint32_t timeout, Field(s, "exposure_timeout_ms", 1,
                                                     IMPASTO_MAX_EXPOSURE_TIMEOUT_MS, at));
    if (step.lamp_mask != 0 && settle + timeout >= IMPASTO_MAX_ON_MS) {
      return MakeError(ErrorCode::kOutOfRange,
                       "settle_ms + exposure_timeout_ms reaches the lamps' maximum on-time of " +
                       std::to_string(IMPASTO_MAX_ON_MS) + " ms", at);
    }
    step.settle_ms = static_cast<uint16_t>(settle);
    step.trigger_pulse_us = pulse;
    step.exposure_timeout_ms = static_cast<uint16_t>(timeout);
    out.push_back(step);
  }
  return out;
}

Result<std::vector<SequenceStep>> LoadSequenceFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open sequence file", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseSequence(ss.str(), path.string());
}

}  // namespace impasto::rig
