// Reading and writing single images through OpenImageIO.  OIIO types never leave this
// library (ARCHITECTURE.md rule 4): callers see Image<T>, Result and Status only.
//
// Frames are uint16 as captured.  Integer files of other depths are widened exactly:
// 8-bit v -> v × 257 (maps 255 to 65535, so full scale stays full scale).  Float files read
// through ReadImageF keep their values; integer files read as float are normalised to [0, 1]
// (v / 255 or v / 65535), which is OIIO's convention too.
#pragma once

#include <filesystem>
#include <string>

#include "common/result.h"
#include "imaging/image.h"

namespace impasto::imaging {

// How stored code values relate to light.  Written as metadata where the format allows it
// (OIIO's "oiio:ColorSpace"; for PNG the sRGB chunk or gAMA 1.0), never applied silently.
enum class ColorTag {
  kLinear,  // values proportional to light (camera frames, simulator output, EXR archives)
  kSrgb,    // values carry the sRGB transfer (IEC 61966-2-1): display renders, RTI JPEGs
};

struct ImageReadOptions {
  // Apply the sRGB decoding (IEC 61966-2-1 §5.2) to integer files so that the result is
  // linear: each code v/max -> SrgbDecode(v/max), then quantised back to 16 bits (U16) or
  // kept as float (F).  For 8-bit sRGB JPEGs this is a 256-entry table, exact per code.
  bool srgb_decode = false;
};

// Reads the first subimage, all channels, interleaved.  Errors (kNotFound, kParse, kIo)
// name the file.
Result<ImageU16> ReadImageU16(const std::filesystem::path& path,
                              const ImageReadOptions& options = {});
Result<ImageF> ReadImageF(const std::filesystem::path& path,
                          const ImageReadOptions& options = {});

// What a file on disk holds, without reading the pixels.
struct ImageInfo {
  int width = 0;
  int height = 0;
  int channels = 0;
  int bits_per_sample = 0;  // 8, 16, 32 ...
  bool is_float = false;
  std::string format;       // OIIO's format name: "png", "tiff", "openexr", "jpeg"
  std::string color_space;  // "oiio:ColorSpace" as OIIO reports it ("" when absent)
};
Result<ImageInfo> ReadImageInfo(const std::filesystem::path& path);

struct ImageWriteOptions {
  // Sample depth in the file for integer formats: 16 (default) or 8 (PNG only: 8-bit PNG
  // for previews; a U16 value v is stored as round(v / 257)).
  int bit_depth = 16;
  ColorTag color = ColorTag::kLinear;
};

// The format follows the extension: .png, .tif/.tiff (16-bit, zip-compressed) for U16;
// for float images additionally .exr (32-bit float, zip).  A float image written to an
// integer format is clamped to [0, 1] and scaled by the format's maximum (65535 or 255),
// rounded to nearest; NaN or Inf in a float image is an error (no file is written).
// Written atomically: to a temporary file beside the target, then renamed (AtomicOutput).
Status WriteImage(const ImageU16& image, const std::filesystem::path& path,
                  const ImageWriteOptions& options = {});
Status WriteImage(const ImageF& image, const std::filesystem::path& path,
                  const ImageWriteOptions& options = {});

// The sRGB transfer (IEC 61966-2-1:1999 §5.2 / §5.3), on [0, 1].  Also exported by
// spectral/colour.h; kept here so the decoding table does not depend on colour code.
double SrgbToLinear(double encoded);
double LinearToSrgb(double linear);

}  // namespace impasto::imaging
