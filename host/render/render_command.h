// `impasto render` as a library call (the CLI only parses into this struct), so tests can
// prove that every bad input gives a clear error and leaves no output file (issue item 9).
#pragma once

#include <string>
#include <vector>

#include "common/result.h"

namespace impasto::render {

struct RenderCommand {
  std::string archive;
  std::string out;
  std::string illuminant = "D65";
  std::vector<std::string> lights;  // empty = one lamp at az=135, el=45 (upper left)
  std::string ambient;              // "" = none
  std::string view = "ortho";
  std::string size;                 // "" = the archive's size
  std::string space = "srgb";
  std::string adapt = "none";
  double exposure_ev = 0.0;
  int supersample = 1;
  int bits = 8;
  std::string path = "fast";
  std::string sweep;    // "" or light:N / view:N
  std::string animate;  // with a sweep: .gif
  int threads = 0;
};

// Parses and loads everything (SPDs, observer, archive) before rendering; writes only when
// all of it succeeded.  `summary` (optional) receives a one-line description of the output.
Status RunRenderCommand(const RenderCommand& command, std::string* summary = nullptr);

}  // namespace impasto::render
