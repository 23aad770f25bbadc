// TIFF frames read with libtiff itself, every strip or tile decoded and checked.
//
// Why not OpenImageIO here: OIIO 2.4 returns success for a TIFF cut to half its bytes, or
// with a corrupt zip strip, and hands back pixels it never decoded (measured on a simulated
// frame: 0 % of the pixels flagged, an archive written, exit status 0).  A frame that is not
// whole must be an error naming the frame and the strip, before any of it is used.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "common/result.h"

namespace impasto::imaging {

// Samples as stored: 8- or 16-bit unsigned, interleaved, rows top to bottom.
struct TiffSamples {
  int width = 0;
  int height = 0;
  int channels = 0;
  int bits = 0;                // 8 or 16
  std::vector<uint8_t> bytes;  // 8-bit samples (bits == 8)
  std::vector<uint16_t> words; // 16-bit samples, native byte order (bits == 16)
};

// Whether ReadTiffSamples reads this layout: unsigned 8/16-bit, contiguous planes, 1-4
// channels, grey or RGB, top-left orientation, strips or tiles, any compression this libtiff
// decodes.  Others (float, palette, separate planes, JPEG-YCbCr) go to OpenImageIO, after
// CheckTiffExtent.
// Reads every strip or tile.  Errors name the file and say what failed: kParse for a
// truncated file ("strip 3 of 5 ends at byte 115299, past the end of the 72261-byte file"),
// an undecodable strip (libtiff's own message) or a layout not read here (kUnsupported).
Result<TiffSamples> ReadTiffSamples(const std::filesystem::path& path);

// For layouts ReadTiffSamples leaves to OpenImageIO: every strip's or tile's bytes lie
// inside the file (a truncated file is an error naming it).  Cheap: reads only the directory.
Status CheckTiffExtent(const std::filesystem::path& path);

}  // namespace impasto::imaging
