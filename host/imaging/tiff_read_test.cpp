// TIFF frames that are not whole are errors naming the file and the strip; whole ones read
// exactly as written, in every layout the booth and common tools write.  The bad files are
// made here from good ones: cut to half their bytes (OpenImageIO 2.4 read such a frame as
// whole: tiff_read.h) and with a run of bytes flipped inside a compressed strip.
#include "imaging/tiff_read.h"

#include <gtest/gtest.h>
#include <tiffio.h>

#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <vector>

#include "imaging/image_io.h"
#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;

ImageU16 Noise(int w, int h, int c, unsigned seed) {
  ImageU16 img(w, h, c);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> dist(0, 65535);
  for (uint16_t& v : img.samples()) v = static_cast<uint16_t>(dist(rng));
  return img;
}

// A frame as the booth writes it (OpenImageIO, zip, several strips), then `edit`ed.
fs::path Frame(const testing_util::TempDir& dir, const std::string& name,
               const std::function<void(std::vector<char>&)>& edit) {
  const fs::path p = dir.path() / name;
  EXPECT_TRUE(WriteImage(Noise(200, 160, 3, 7), p).ok());
  std::vector<char> bytes;
  {
    std::ifstream in(p, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  edit(bytes);
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p;
}

TEST(TiffRead, AFrameCutShortIsAnErrorNamingTheFileAndTheStrip) {
  testing_util::TempDir dir("tiff_cut");
  const fs::path p = Frame(dir, "003.tif", [](std::vector<char>& b) { b.resize(b.size() / 2); });
  auto u16 = ReadImageU16(p);
  auto f32 = ReadImageF(p);
  ASSERT_FALSE(u16.ok());
  ASSERT_FALSE(f32.ok());
  for (const Error& e : {u16.error(), f32.error()}) {
    EXPECT_EQ(e.code, ErrorCode::kParse);
    EXPECT_NE(e.where.find("003.tif"), std::string::npos);
    EXPECT_NE(e.message.find("truncated"), std::string::npos) << e.message;
    EXPECT_NE(e.message.find("strip"), std::string::npos) << e.message;
  }
}

TEST(TiffRead, ACorruptCompressedStripIsAnErrorNamingIt) {
  testing_util::TempDir dir("tiff_flip");
  // Incompressible noise: the strips are about 38 kB each, so byte 60000 is well inside one.
  const fs::path p = Frame(dir, "005.tif", [](std::vector<char>& b) {
    for (size_t i = 60000; i < 60040; ++i) b[i] = static_cast<char>(b[i] ^ 0x5A);
  });
  auto r = ReadImageU16(p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kParse);
  EXPECT_NE(r.error().where.find("005.tif"), std::string::npos);
  EXPECT_NE(r.error().message.find("cannot decode strip"), std::string::npos) << r.error().message;
}

// Written with libtiff itself: tiles, 8 bits, grey, no compression and LZW.
void WriteTiff(const fs::path& p, int w, int h, int spp, int bits, bool tiled, uint16_t compression,
               const std::vector<uint8_t>& data, uint16_t sample_format = SAMPLEFORMAT_UINT) {
  TIFF* t = TIFFOpen(p.c_str(), "w");
  ASSERT_NE(t, nullptr);
  TIFFSetField(t, TIFFTAG_IMAGEWIDTH, w);
  TIFFSetField(t, TIFFTAG_IMAGELENGTH, h);
  TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
  TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bits);
  TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(t, TIFFTAG_PHOTOMETRIC, spp >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
  TIFFSetField(t, TIFFTAG_COMPRESSION, compression);
  TIFFSetField(t, TIFFTAG_SAMPLEFORMAT, sample_format);
  const size_t px = static_cast<size_t>(spp) * bits / 8;
  if (tiled) {
    const int tw = 16, th = 16;
    TIFFSetField(t, TIFFTAG_TILEWIDTH, tw);
    TIFFSetField(t, TIFFTAG_TILELENGTH, th);
    std::vector<uint8_t> tile(tw * th * px);
    for (int y = 0; y < h; y += th) {
      for (int x = 0; x < w; x += tw) {
        std::fill(tile.begin(), tile.end(), 0);
        for (int r = 0; r < th && y + r < h; ++r) {
          const int n = std::min(tw, w - x);
          std::copy_n(data.data() + ((y + r) * w + x) * px, n * px, tile.data() + r * tw * px);
        }
        ASSERT_GE(TIFFWriteTile(t, tile.data(), x, y, 0, 0), 0);
      }
    }
  } else {
    TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, 7);
    for (int y = 0; y < h; ++y) {
      ASSERT_EQ(TIFFWriteScanline(t, const_cast<uint8_t*>(data.data() + y * w * px), y, 0), 1);
    }
  }
  TIFFClose(t);
}

TEST(TiffRead, TiledStrippedGreyAndEightBitLayoutsReadExactly) {
  testing_util::TempDir dir("tiff_layouts");
  std::mt19937 rng(3);
  struct Case { int spp, bits; bool tiled; uint16_t compression; };
  for (const Case c : {Case{3, 16, true, COMPRESSION_ADOBE_DEFLATE}, Case{1, 16, false, COMPRESSION_LZW},
                       Case{3, 8, true, COMPRESSION_NONE}, Case{4, 8, false, COMPRESSION_PACKBITS}}) {
    const int w = 37, h = 29;  // not multiples of the tile or strip size
    std::vector<uint8_t> data(static_cast<size_t>(w) * h * c.spp * c.bits / 8);
    for (uint8_t& b : data) b = static_cast<uint8_t>(rng());
    const fs::path p = dir.path() / ("l" + std::to_string(c.spp) + "_" + std::to_string(c.bits) + ".tif");
    WriteTiff(p, w, h, c.spp, c.bits, c.tiled, c.compression, data);
    auto s = ReadTiffSamples(p);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    ASSERT_EQ(s->width, w);
    ASSERT_EQ(s->height, h);
    ASSERT_EQ(s->channels, c.spp);
    if (c.bits == 8) {
      EXPECT_EQ(s->bytes, data);
    } else {
      std::vector<uint16_t> words(data.size() / 2);
      std::memcpy(words.data(), data.data(), data.size());  // written in this machine's order
      EXPECT_EQ(s->words, words);
    }
    // And through the public reader: 8-bit widened by exactly 257.
    auto img = ReadImageU16(p);
    ASSERT_TRUE(img.ok()) << img.error().ToString();
    const uint16_t first = c.bits == 8 ? static_cast<uint16_t>(data[0] * 257)
                                       : static_cast<uint16_t>(data[0] | (data[1] << 8));
    EXPECT_EQ(img->data()[0], first);
  }
}

// A layout this reader leaves to OpenImageIO (32-bit float) still reads, and a truncated one
// is still refused by the extent check.
TEST(TiffRead, OtherLayoutsGoToOpenImageIoButTruncationIsStillCaught) {
  testing_util::TempDir dir("tiff_float");
  const int w = 40, h = 30;
  std::vector<float> f(static_cast<size_t>(w) * h * 3);
  for (size_t i = 0; i < f.size(); ++i) f[i] = static_cast<float>(i % 97) / 97.0f;
  std::vector<uint8_t> bytes(f.size() * sizeof(float));
  std::memcpy(bytes.data(), f.data(), bytes.size());
  const fs::path p = dir.path() / "f.tif";
  WriteTiff(p, w, h, 3, 32, false, COMPRESSION_NONE, bytes, SAMPLEFORMAT_IEEEFP);
  auto s = ReadTiffSamples(p);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kUnsupported);
  auto back = ReadImageF(p);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_FLOAT_EQ(back->data()[5], f[5]);
  fs::resize_file(p, fs::file_size(p) / 2);
  auto cut = ReadImageF(p);
  // (libtiff put this file's directory after its pixels, so the cut loses it: refused at open.)
  ASSERT_FALSE(cut.ok());
  EXPECT_EQ(cut.error().code, ErrorCode::kParse);
  EXPECT_NE(cut.error().where.find("f.tif"), std::string::npos);
}

}  // namespace
}  // namespace impasto::imaging
