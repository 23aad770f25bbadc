// Reading and writing capture stacks (stack.h) from the three folder layouts the project
// meets: the project's own manifest (docs/manifest.md), DiLiGenT object folders and RTI
// folders with an .lp light file.  Every reader validates what it returns: all frames the
// same size and channel count, finite unit light directions, white frames matching frames.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "imaging/stack.h"

namespace impasto::imaging {

struct StackReadOptions {
  // 1-based indices into the source's own lamp list (manifest frames, DiLiGenT rows, .lp
  // lines), in the order wanted; empty = all.  Out-of-range or repeated indices are errors.
  std::vector<int> lights;
  bool load_white = true;  // manifest only: read the white-board frames
  bool load_dark = true;   // manifest only: read the dark frame
};

// "52,92,80" -> {52, 92, 80}.  Spaces around numbers are allowed; anything else is an error
// naming the offending item.
Result<std::vector<int>> ParseLightList(std::string_view text);

// Auto-detects the layout of `path`:
//   a file "*.json" or a directory with manifest.json  -> ReadManifestStack
//   a directory with light_directions.txt              -> ReadDiligentStack
//   a file "*.lp", or a directory with one .lp file    -> ReadRtiStack
Result<Stack> ReadStack(const std::filesystem::path& path, const StackReadOptions& options = {});

// `path`: the stack directory or its manifest.json.
Result<Stack> ReadManifestStack(const std::filesystem::path& path,
                                const StackReadOptions& options = {});
// A DiLiGenT object folder (e.g. ballPNG).  Lamps are named "L001".."L096" after their row.
Result<Stack> ReadDiligentStack(const std::filesystem::path& dir,
                                const StackReadOptions& options = {});
// An RTI .lp file (or a directory holding exactly one).  Frames are sRGB JPEGs decoded to
// 16-bit linear; Stack::encoding = kSrgb.  Lamps are named after their image files.
Result<Stack> ReadRtiStack(const std::filesystem::path& path,
                           const StackReadOptions& options = {});

struct StackWriteOptions {
  std::string frame_format = "png";  // "png" or "tiff": 16-bit frames
  // The camera / illuminant entries of the manifest: a name LoadCamera / LoadIlluminant
  // resolve.  When empty and the Stack carries sensitivities / an SPD, they are written as
  // CSV files (camera.csv, illuminant.csv) next to the manifest and referenced by file.
  std::string camera_name;
  std::string illuminant_name;
};

// Writes frames (frames/NNN.<ext>), white frames (white/NNN.<ext>), the dark frame
// (dark.<ext>) and, last and atomically, manifest.json into `dir` (created if missing).
// Each image is itself written atomically, so a reader never sees a manifest that names a
// half-written frame.
Status WriteStack(const Stack& stack, const std::filesystem::path& dir,
                  const StackWriteOptions& options = {});

// Checks the invariants every reader guarantees (used by the readers and by WriteStack):
// at least one frame; all frames, white frames, dark and mask the same width and height;
// frames and white frames with the same channel count (1 or 3); white count 0 or equal to
// the frame count; finite unit lamp directions; finite positive rgb_intensity.
Status ValidateStack(const Stack& stack);

}  // namespace impasto::imaging
