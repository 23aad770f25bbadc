// A stand-in for imaging/image_io.cpp in the fuzz builds, so the stack, manifest and bundle
// readers are fuzzed without OpenImageIO.  The "image format" is a header line
// "FAKEIMG <width> <height> <channels> <u16|f32>\n" followed by the raw samples; a file whose
// samples are missing reads as a constant image (seeds stay tiny).  Sizes are capped so a
// fuzzed header cannot ask for gigabytes.  Errors name the file, as the real reader's do.
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "imaging/image_io.h"

namespace impasto::imaging {
namespace {

constexpr int kMaxSide = 64;
constexpr int kMaxChannels = 4;

struct Header {
  int width = 0, height = 0, channels = 0;
  std::string type;
  std::string samples;
};

Result<Header> ReadFake(const std::filesystem::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return MakeError(ErrorCode::kNotFound, "cannot open image", path.string());
  std::string line;
  std::getline(f, line);
  std::istringstream ss(line);
  Header h;
  std::string magic;
  ss >> magic >> h.width >> h.height >> h.channels >> h.type;
  if (magic != "FAKEIMG" || ss.fail() || h.width < 1 || h.height < 1 || h.width > kMaxSide ||
      h.height > kMaxSide || h.channels < 1 || h.channels > kMaxChannels ||
      (h.type != "u16" && h.type != "f32")) {
    return MakeError(ErrorCode::kParse, "not a fake test image", path.string());
  }
  std::ostringstream rest;
  rest << f.rdbuf();
  h.samples = rest.str();
  return h;
}

template <typename T>
Image<T> Fill(const Header& h, T constant) {
  Image<T> img(h.width, h.height, h.channels, constant);
  const size_t n = img.sample_count();
  const size_t sample = h.type == "u16" ? 2 : 4;
  if (h.samples.size() < n * sample) return img;
  for (size_t i = 0; i < n; ++i) {
    if (sample == 2) {
      uint16_t v;
      std::memcpy(&v, h.samples.data() + i * 2, 2);
      img.data()[i] = static_cast<T>(v);
    } else {
      float v;
      std::memcpy(&v, h.samples.data() + i * 4, 4);
      img.data()[i] = static_cast<T>(std::isfinite(v) ? v : 0.0f);
    }
  }
  return img;
}

template <typename T>
Status WriteFake(const Image<T>& image, const std::filesystem::path& path, const char* type) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << "FAKEIMG " << image.width() << ' ' << image.height() << ' ' << image.channels() << ' '
    << type << '\n';
  f.write(reinterpret_cast<const char*>(image.data()),
          static_cast<std::streamsize>(image.sample_count() * sizeof(T)));
  if (!f) return MakeError(ErrorCode::kIo, "cannot write image", path.string());
  return OkStatus();
}

}  // namespace

Result<ImageU16> ReadImageU16(const std::filesystem::path& path, const ImageReadOptions&) {
  IMPASTO_ASSIGN_OR_RETURN(const Header h, ReadFake(path));
  return Fill<uint16_t>(h, 1000);
}

Result<ImageF> ReadImageF(const std::filesystem::path& path, const ImageReadOptions&) {
  IMPASTO_ASSIGN_OR_RETURN(const Header h, ReadFake(path));
  return Fill<float>(h, 0.5f);
}

Result<ImageInfo> ReadImageInfo(const std::filesystem::path& path) {
  IMPASTO_ASSIGN_OR_RETURN(const Header h, ReadFake(path));
  ImageInfo info;
  info.width = h.width;
  info.height = h.height;
  info.channels = h.channels;
  info.bits_per_sample = h.type == "u16" ? 16 : 32;
  info.is_float = h.type == "f32";
  info.format = "fake";
  return info;
}

Status WriteImage(const ImageU16& image, const std::filesystem::path& path,
                  const ImageWriteOptions&) {
  return WriteFake(image, path, "u16");
}

Status WriteImage(const ImageF& image, const std::filesystem::path& path,
                  const ImageWriteOptions&) {
  return WriteFake(image, path, "f32");
}

// IEC 61966-2-1:1999 §5.2 / §5.3, as image_io.cpp has them.
double SrgbToLinear(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}
double LinearToSrgb(double v) {
  return v <= 0.0031308 ? v * 12.92 : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
}

}  // namespace impasto::imaging
