// Parsing the numbers of the renderer's command-line specs (--light, --view, --ambient).
#pragma once

#include <charconv>
#include <cmath>
#include <string>
#include <string_view>

#include "common/result.h"

namespace impasto::render {

// The whole of `text` as a finite double, or an error naming `where` (the option and key).
inline Result<double> ParseFiniteNumber(std::string_view text, const std::string& where) {
  double v = 0.0;
  const char* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end || !std::isfinite(v)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'" + std::string(text) + "' is not a finite number", where);
  }
  return v;
}

}  // namespace impasto::render
