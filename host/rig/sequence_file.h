// Capture sequences as JSON files, e.g.
//   {"steps": [{"lamps": [0], "settle_ms": 200, "trigger_pulse_us": 500,
//               "exposure_timeout_ms": 1500}, {"lamps": [], ...}]}
// "lamps" lists lamp indices 0-8 (an empty list is a dark frame).  Limits match the
// firmware's (firmware/core/sequencer.h) so a bad file fails here, naming the step and field,
// before anything reaches the controller.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::rig {

struct SequenceStep {
  uint16_t lamp_mask = 0;
  uint16_t settle_ms = 0;
  uint32_t trigger_pulse_us = 0;
  uint16_t exposure_timeout_ms = 0;
};

Result<std::vector<SequenceStep>> ParseSequence(const std::string& json_text,
                                                const std::string& where);
Result<std::vector<SequenceStep>> LoadSequenceFile(const std::filesystem::path& path);

}  // namespace impasto::rig
