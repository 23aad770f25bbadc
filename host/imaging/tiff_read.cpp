#include "imaging/tiff_read.h"

#include <tiffio.h>

#include <cstring>
#include <memory>
#include <string>
#include <system_error>

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace {

// libtiff's messages for one open file, kept per handle (no global handler: OpenImageIO
// installs its own, and two readers may run at once).
struct Messages {
  std::string first_error;
};

int OnError(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* m = static_cast<Messages*>(user);
  if (m->first_error.empty()) {
    char buf[512];
    vsnprintf(buf, sizeof buf, fmt, ap);
    m->first_error = std::string(module ? module : "libtiff") + ": " + buf;
  }
  return 1;  // handled: nothing printed
}

int OnWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

Result<TiffPtr> Open(const fs::path& path, Messages* messages) {
  TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
  TIFFOpenOptionsSetErrorHandlerExtR(opts, OnError, messages);
  TIFFOpenOptionsSetWarningHandlerExtR(opts, OnWarning, nullptr);
  TIFF* t = TIFFOpenExt(path.c_str(), "r", opts);
  TIFFOpenOptionsFree(opts);
  if (t == nullptr) {
    return MakeError(ErrorCode::kParse,
                     "cannot open as a TIFF: " +
                         (messages->first_error.empty() ? std::string("unknown error") : messages->first_error),
                     path.string());
  }
  return TiffPtr(t);
}

// Every strip's or tile's stored bytes inside the file.
Status CheckExtent(TIFF* t, const fs::path& path) {
  std::error_code ec;
  const uint64_t file_bytes = fs::file_size(path, ec);
  if (ec) return MakeError(ErrorCode::kIo, "cannot stat: " + ec.message(), path.string());
  const bool tiled = TIFFIsTiled(t) != 0;
  const uint32_t n = tiled ? TIFFNumberOfTiles(t) : TIFFNumberOfStrips(t);
  const char* what = tiled ? "tile" : "strip";
  for (uint32_t i = 0; i < n; ++i) {
    int err = 0;
    const uint64_t offset = TIFFGetStrileOffsetWithErr(t, i, &err);
    const uint64_t bytes = err == 0 ? TIFFGetStrileByteCountWithErr(t, i, &err) : 0;
    if (err != 0) {
      return MakeError(ErrorCode::kParse,
                       std::string("the directory has no offset for ") + what + " " +
                           std::to_string(i + 1) + " of " + std::to_string(n),
                       path.string());
    }
    if (offset + bytes > file_bytes) {
      return MakeError(ErrorCode::kParse,
                       std::string(what) + " " + std::to_string(i + 1) + " of " + std::to_string(n) +
                           " ends at byte " + std::to_string(offset + bytes) + ", past the end of the " +
                           std::to_string(file_bytes) + "-byte file: the file is truncated",
                       path.string());
    }
  }
  return OkStatus();
}

template <typename T>
T Field(TIFF* t, uint32_t tag, T fallback) {
  T v = fallback;
  if (TIFFGetFieldDefaulted(t, tag, &v) != 1) return fallback;
  return v;
}

}  // namespace

Status CheckTiffExtent(const fs::path& path) {
  Messages m;
  IMPASTO_ASSIGN_OR_RETURN(TiffPtr t, Open(path, &m));
  return CheckExtent(t.get(), path);
}

Result<TiffSamples> ReadTiffSamples(const fs::path& path) {
  Messages m;
  IMPASTO_ASSIGN_OR_RETURN(TiffPtr tp, Open(path, &m));
  TIFF* t = tp.get();
  uint32_t width = 0, height = 0;
  TIFFGetField(t, TIFFTAG_IMAGEWIDTH, &width);
  TIFFGetField(t, TIFFTAG_IMAGELENGTH, &height);
  const auto bits = Field<uint16_t>(t, TIFFTAG_BITSPERSAMPLE, 1);
  const auto spp = Field<uint16_t>(t, TIFFTAG_SAMPLESPERPIXEL, 1);
  const auto format = Field<uint16_t>(t, TIFFTAG_SAMPLEFORMAT, SAMPLEFORMAT_UINT);
  const auto planar = Field<uint16_t>(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  const auto photometric = Field<uint16_t>(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  const auto orientation = Field<uint16_t>(t, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT);
  const bool layout_ok = width > 0 && height > 0 && (bits == 8 || bits == 16) &&
                         spp >= 1 && spp <= 4 && format == SAMPLEFORMAT_UINT &&
                         planar == PLANARCONFIG_CONTIG && orientation == ORIENTATION_TOPLEFT &&
                         (photometric == PHOTOMETRIC_MINISBLACK || photometric == PHOTOMETRIC_RGB);
  if (!layout_ok) {
    return MakeError(ErrorCode::kUnsupported, "TIFF layout read through OpenImageIO instead",
                     path.string());
  }
  IMPASTO_RETURN_IF_ERROR(CheckExtent(t, path));

  TiffSamples s;
  s.width = static_cast<int>(width);
  s.height = static_cast<int>(height);
  s.channels = spp;
  s.bits = bits;
  const size_t sample_bytes = bits / 8;
  const size_t row_bytes = static_cast<size_t>(width) * spp * sample_bytes;
  const size_t total = row_bytes * height;
  uint8_t* dst = nullptr;
  if (bits == 8) {
    s.bytes.resize(total);
    dst = s.bytes.data();
  } else {
    s.words.resize(total / 2);
    dst = reinterpret_cast<uint8_t*>(s.words.data());
  }
  auto decode_failed = [&](const char* what, uint32_t i, uint32_t n) -> Error {
    return MakeError(ErrorCode::kParse,
                     std::string("cannot decode ") + what + " " + std::to_string(i + 1) + " of " +
                         std::to_string(n) + (m.first_error.empty() ? "" : ": " + m.first_error),
                     path.string());
  };
  if (!TIFFIsTiled(t)) {
    const uint32_t rows_per_strip = Field<uint32_t>(t, TIFFTAG_ROWSPERSTRIP, height);
    const uint32_t n = TIFFNumberOfStrips(t);
    for (uint32_t i = 0; i < n; ++i) {
      const uint32_t row0 = i * rows_per_strip;
      if (row0 >= height) break;
      const uint32_t rows = std::min(rows_per_strip, height - row0);
      const tmsize_t want = static_cast<tmsize_t>(rows * row_bytes);
      const tmsize_t got = TIFFReadEncodedStrip(t, i, dst + row0 * row_bytes, want);
      // A short strip is as bad as a failed one: its rows would keep whatever was there.
      if (got != want || !m.first_error.empty()) return decode_failed("strip", i, n);
    }
  } else {
    uint32_t tw = 0, th = 0;
    TIFFGetField(t, TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(t, TIFFTAG_TILELENGTH, &th);
    const tmsize_t tile_bytes = TIFFTileSize(t);
    std::vector<uint8_t> tile(static_cast<size_t>(tile_bytes));
    const uint32_t n = TIFFNumberOfTiles(t);
    const size_t px_bytes = spp * sample_bytes;
    for (uint32_t y = 0; y < height; y += th) {
      for (uint32_t x = 0; x < width; x += tw) {
        const uint32_t i = TIFFComputeTile(t, x, y, 0, 0);
        if (TIFFReadEncodedTile(t, i, tile.data(), tile_bytes) != tile_bytes || !m.first_error.empty()) {
          return decode_failed("tile", i, n);
        }
        const uint32_t w = std::min(tw, width - x), h = std::min(th, height - y);
        for (uint32_t r = 0; r < h; ++r) {
          std::memcpy(dst + (y + r) * row_bytes + x * px_bytes, tile.data() + r * tw * px_bytes,
                      w * px_bytes);
        }
      }
    }
  }
  return s;
}

}  // namespace impasto::imaging
