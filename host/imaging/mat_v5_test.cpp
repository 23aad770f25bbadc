// MAT v5 reader against files built here byte by byte from the MathWorks format description
// ("MAT-File Format", §1: header, tags, small data elements, miCOMPRESSED).
#include "imaging/mat_v5.h"

#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "imaging/test_util.h"

namespace impasto::imaging {
namespace {
namespace fs = std::filesystem;

using Bytes = std::vector<uint8_t>;

void Put32(Bytes& b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<uint8_t>(v >> (8 * i)));
}
void Pad8(Bytes& b) {
  while (b.size() % 8 != 0) b.push_back(0);
}
// A normal (8-byte tag) element, padded to 8 bytes.
void Element(Bytes& b, uint32_t type, const Bytes& data) {
  Put32(b, type);
  Put32(b, static_cast<uint32_t>(data.size()));
  b.insert(b.end(), data.begin(), data.end());
  Pad8(b);
}
// miMATRIX of class double with dims and name; values stored as miDOUBLE or, as MATLAB does
// for integer-valued data, as miUINT8.
Bytes Matrix(const std::string& name, const std::vector<int>& dims,
             const std::vector<double>& values, bool as_uint8) {
  Bytes body;
  Element(body, 6, {6, 0, 0, 0, 0, 0, 0, 0});  // miUINT32 flags: class mxDOUBLE_CLASS (6)
  Bytes d;
  for (int v : dims) Put32(d, static_cast<uint32_t>(v));
  Element(body, 5, d);  // miINT32 dimensions
  if (name.size() <= 4) {
    // Small data element: byte count in the upper 16 bits, data in the second word.
    Put32(body, static_cast<uint32_t>(name.size()) << 16 | 1u);
    Bytes word(4, 0);
    std::memcpy(word.data(), name.data(), name.size());
    body.insert(body.end(), word.begin(), word.end());
  } else {
    Element(body, 1, Bytes(name.begin(), name.end()));  // miINT8 name
  }
  Bytes data;
  for (double v : values) {
    if (as_uint8) {
      data.push_back(static_cast<uint8_t>(v));
    } else {
      uint8_t raw[8];
      std::memcpy(raw, &v, 8);
      data.insert(data.end(), raw, raw + 8);
    }
  }
  Element(body, as_uint8 ? 2 : 9, data);
  Bytes m;
  Element(m, 14, body);
  return m;
}
Bytes Compressed(const Bytes& element) {
  uLongf size = compressBound(element.size());
  Bytes z(size);
  EXPECT_EQ(compress(z.data(), &size, element.data(), element.size()), Z_OK);
  z.resize(size);
  Bytes b;
  Put32(b, 15);  // miCOMPRESSED: byte count exact, no padding
  Put32(b, static_cast<uint32_t>(z.size()));
  b.insert(b.end(), z.begin(), z.end());
  return b;
}
Bytes Header(uint16_t version = 0x0100) {
  Bytes b(128, 0);  // 116 text + 8 subsystem offset (unused) + version + endian indicator
  const std::string text = "MATLAB 5.0 MAT-file, written by mat_v5_test";
  std::memset(b.data(), ' ', 116);
  std::memcpy(b.data(), text.data(), text.size());
  b[124] = static_cast<uint8_t>(version & 0xff);
  b[125] = static_cast<uint8_t>(version >> 8);
  b[126] = 'I';
  b[127] = 'M';
  return b;
}
fs::path Save(const fs::path& dir, const std::string& name, const Bytes& bytes) {
  std::ofstream(dir / name, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  return dir / name;
}

// H=2, W=3, 3 components; MATLAB element (i, j, k) (0-based) holds i + 10 j + 100 k.
std::vector<double> Ramp() {
  std::vector<double> v;
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 2; ++i) v.push_back(i + 10 * j + 100 * k);  // column-major order
  return v;
}

// Regression (found by tests/fuzz/fuzz_mat_v5): the dimensions' product was computed in
// size_t without an overflow check, so dims 65536^4 (2^64, wrapped to 0) passed as an
// array of 0 values whose dims did not describe its data.
TEST(MatV5Test, DimensionsWhoseProductOverflowsAreRefused) {
  Bytes file = Header();
  const Bytes m = Matrix("big", {65536, 65536, 65536, 65536}, {}, false);
  file.insert(file.end(), m.begin(), m.end());
  auto a = ParseMatArray(file, {}, "big.mat");
  ASSERT_FALSE(a.ok());
  EXPECT_EQ(a.error().where, "big.mat");
  EXPECT_NE(a.error().message.find("overflow"), std::string::npos) << a.error().message;
}

TEST(MatV5Test, CompressedDoubleArrayMapsColumnMajorToPixels) {
  testing_util::TempDir dir("mat_ramp");
  Bytes file = Header();
  const Bytes m = Compressed(Matrix("Normal_gt", {2, 3, 3}, Ramp(), false));
  file.insert(file.end(), m.begin(), m.end());
  auto n = ReadDiligentNormals(Save(dir.path(), "n.mat", file));
  ASSERT_TRUE(n.ok()) << n.error().ToString();
  ASSERT_EQ(n->width(), 3);
  ASSERT_EQ(n->height(), 2);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int c = 0; c < 3; ++c) EXPECT_EQ(n->at(x, y, c), y + 10 * x + 100 * c);  // exact
}

TEST(MatV5Test, FindsANamedVariableStoredUncompressedAsUint8) {
  testing_util::TempDir dir("mat_named");
  Bytes file = Header();
  const Bytes a = Matrix("a", {1, 2}, {7, 8}, false);
  const Bytes b = Matrix("bee", {2, 2}, {1, 2, 3, 250}, true);
  file.insert(file.end(), a.begin(), a.end());
  file.insert(file.end(), b.begin(), b.end());
  const fs::path p = Save(dir.path(), "two.mat", file);
  auto r = ReadMatArray(p, "bee");
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(r->dims, (std::vector<int>{2, 2}));
  EXPECT_EQ(r->values, (std::vector<double>{1, 2, 3, 250}));
  auto first = ReadMatArray(p);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->name, "a");
  auto missing = ReadMatArray(p, "c");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  EXPECT_NE(missing.error().message.find("'c'"), std::string::npos);
}

TEST(MatV5Test, MalformedFilesGiveErrorsNamingThem) {
  testing_util::TempDir dir("mat_bad");
  Bytes good = Header();
  const Bytes m = Compressed(Matrix("Normal_gt", {2, 3, 3}, Ramp(), false));
  good.insert(good.end(), m.begin(), m.end());

  Bytes cut(good.begin(), good.end() - 20);  // zlib stream cut short
  auto r1 = ReadMatArray(Save(dir.path(), "cut.mat", cut));
  ASSERT_FALSE(r1.ok());
  EXPECT_NE(r1.error().where.find("cut.mat"), std::string::npos);

  Bytes corrupt = good;
  for (size_t i = 140; i < 160; ++i) corrupt[i] ^= 0x5a;  // garble the deflate data
  EXPECT_FALSE(ReadMatArray(Save(dir.path(), "corrupt.mat", corrupt)).ok());

  EXPECT_FALSE(ReadMatArray(Save(dir.path(), "text.mat", Bytes(200, 'x'))).ok());

  Bytes v73 = Header(0x0200);  // HDF5-based v7.3 files carry version 0x0200
  auto r4 = ReadMatArray(Save(dir.path(), "v73.mat", v73));
  ASSERT_FALSE(r4.ok());
  EXPECT_EQ(r4.error().code, ErrorCode::kUnsupported);

  Bytes flat = Header();
  const Bytes f = Matrix("Normal_gt", {2, 3}, {0, 0, 0, 0, 0, 0}, false);
  flat.insert(flat.end(), f.begin(), f.end());
  auto r5 = ReadDiligentNormals(Save(dir.path(), "flat.mat", flat));
  ASSERT_FALSE(r5.ok());
  EXPECT_NE(r5.error().message.find("H×W×3"), std::string::npos);

  Bytes lying = Header();  // dimensions promise 9 values, data holds 2
  const Bytes l = Matrix("x", {3, 3}, {1, 2}, false);
  lying.insert(lying.end(), l.begin(), l.end());
  EXPECT_FALSE(ReadMatArray(Save(dir.path(), "lying.mat", lying)).ok());

  EXPECT_EQ(ReadMatArray(dir.path() / "absent.mat").error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace impasto::imaging
