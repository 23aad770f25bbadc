#include "spectral/table.h"

#include <cmath>

#include <gtest/gtest.h>

#include "spectral/library.h"
#include "spectral/sha256.h"
#include "spectral/table_writer.h"
#include "spectral/test_util.h"

namespace impasto::spectral {
namespace {

using testing::WriteTemp;

// A 380-780 nm / 5 nm table body (81 rows) with `cols` value columns, value = row index.
std::string WavelengthTable(const std::string& header, int cols) {
  std::string text = "# comment line\n" + header + "\n";
  for (int i = 0; i <= 80; ++i) {
    text += std::to_string(380 + 5 * i);
    for (int c = 0; c < cols; ++c) text += "," + std::to_string(i + c);
    text += "\n";
  }
  return text;
}

// "file:line" of an error, as the issue requires.
std::string Where(const std::filesystem::path& p, int line) {
  return p.string() + ":" + std::to_string(line);
}

TEST(LoadSpectralTable, ReadsTheWavelengthLayout) {
  const auto path = WriteTemp("lamp.csv", WavelengthTable("wavelength_nm,a,b", 2));
  auto t = LoadSpectralTable(path);
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  EXPECT_EQ(t->name(), "lamp");
  EXPECT_EQ(t->provenance().grid, "380-780 nm / 5 nm");  // no sidecar: described from the data
  ASSERT_EQ(t->size(), 2u);
  auto b = t->Find("B");  // case-insensitive fallback
  ASSERT_TRUE(b.ok());
  EXPECT_DOUBLE_EQ((**b)[0], 5.0);   // 400 nm is row 4, column b adds 1
  EXPECT_DOUBLE_EQ((**b)[60], 65.0);  // 700 nm is row 64
  EXPECT_FALSE(t->Find("c").ok());
}

TEST(LoadSpectralTable, ReadsTheNameLayoutWithCrlfAndBlankLines) {
  std::string header = "name";
  std::string row1 = "white", row2 = "grey";
  for (int wl = 400; wl <= 700; wl += 10) {
    header += "," + std::to_string(wl);
    row1 += ",0.9";
    row2 += ",0.5";
  }
  const auto path = WriteTemp("set.csv", header + "\r\n\r\n" + row1 + "\r\n" + row2 + "\r\n");
  auto t = LoadSpectralTable(path);
  ASSERT_TRUE(t.ok()) << t.error().ToString();
  ASSERT_EQ(t->size(), 2u);
  EXPECT_EQ(t->names()[1], "grey");
  EXPECT_NEAR(t->at(1)[1], 0.5, 1e-12);  // 405 nm by Sprague of a constant: exact
}

TEST(LoadSpectralTable, NonMonotonicWavelengthNamesFileAndLine) {
  std::string text = WavelengthTable("wavelength_nm,a", 1);
  text.replace(text.find("\n400,"), 5, "\n390,");  // line 7 (400 nm) becomes 390 after 395
  const auto path = WriteTemp("bad.csv", text);
  auto t = LoadSpectralTable(path);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, Where(path, 7));
  EXPECT_NE(t.error().message.find("strictly increasing"), std::string::npos);
}

TEST(LoadSpectralTable, NanNamesFileLineAndColumn) {
  std::string text = WavelengthTable("wavelength_nm,a,b", 2);
  text.replace(text.find("\n450,14,"), 8, "\n450,nan,");  // line 17: 450 nm, column a
  const auto path = WriteTemp("nan.csv", text);
  auto t = LoadSpectralTable(path);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, Where(path, 17));
  EXPECT_NE(t.error().message.find("column 'a' is not finite"), std::string::npos)
      << t.error().message;
}

TEST(LoadSpectralTable, MissingAndExtraColumnsNameTheLine) {
  std::string text = WavelengthTable("wavelength_nm,a,b", 2);
  const size_t at = text.find("\n500,");
  text.replace(at, text.find('\n', at + 1) - at, "\n500,1");  // line 27 lacks column b
  const auto path = WriteTemp("short.csv", text);
  auto t = LoadSpectralTable(path);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, Where(path, 27));
  EXPECT_NE(t.error().message.find("missing column"), std::string::npos);

  std::string extra = WavelengthTable("wavelength_nm,a", 1);
  extra.replace(extra.find("\n385,1"), 6, "\n385,1,7");  // line 4
  const auto path2 = WriteTemp("long.csv", extra);
  auto t2 = LoadSpectralTable(path2);
  ASSERT_FALSE(t2.ok());
  EXPECT_EQ(t2.error().where, Where(path2, 4));
  EXPECT_NE(t2.error().message.find("extra column"), std::string::npos);
}

TEST(LoadSpectralTable, GridNotCovering400To700IsAnErrorNamingTheFile) {
  std::string text = "wavelength_nm,a\n";
  for (int wl = 420; wl <= 780; wl += 5) text += std::to_string(wl) + ",1\n";
  const auto path = WriteTemp("narrow.csv", text);
  auto t = LoadSpectralTable(path);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.error().where, Where(path, 1));
  EXPECT_NE(t.error().message.find("does not cover"), std::string::npos);
  // Nothing clamps silently, but the caller may allow holding the ends over a short gap.
  EXPECT_TRUE(LoadSpectralTable(path, {OutOfRange::kHoldEnds, 20.0}).ok());
}

TEST(LoadSpectralTable, BadHeaderEmptyCellAndDuplicateNamesAreErrors) {
  EXPECT_FALSE(LoadSpectralTable(WriteTemp("h.csv", "lambda,a\n400,1\n700,1\n")).ok());
  EXPECT_FALSE(LoadSpectralTable(WriteTemp("e.csv", "wavelength_nm,a\n400,\n700,1\n")).ok());
  auto dup = LoadSpectralTable(WriteTemp("d.csv", "wavelength_nm,a,a\n400,1,1\n700,1,1\n"));
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(dup.error().message.find("duplicate"), std::string::npos);
  EXPECT_FALSE(LoadSpectralTable(WriteTemp("x.csv", "# only a comment\n")).ok());
  EXPECT_FALSE(LoadSpectralTable("/nonexistent/dir/t.csv").ok());
}

TEST(LoadSpectralTable, SidecarChecksumIsVerified) {
  const std::string text = WavelengthTable("wavelength_nm,a", 1);
  const auto path = WriteTemp("sum.csv", text);
  const std::string good = Sha256Hex(text);
  WriteTemp("sum.csv.json", R"({"source": "test", "units": "W", "sha256": ")" + good + "\"}");
  auto ok = LoadSpectralTable(path);
  ASSERT_TRUE(ok.ok()) << ok.error().ToString();
  EXPECT_EQ(ok->provenance().source, "test");
  EXPECT_EQ(ok->provenance().sha256, good);

  std::string bad = good;
  bad[0] = bad[0] == '0' ? '1' : '0';
  WriteTemp("sum.csv.json", R"({"sha256": ")" + bad + "\"}");
  auto fail = LoadSpectralTable(path);
  ASSERT_FALSE(fail.ok());
  EXPECT_EQ(fail.error().where, path.string() + ".json");

  WriteTemp("sum.csv.json", "{ not json");
  EXPECT_FALSE(LoadSpectralTable(path).ok());
}

// FIPS 180-4 examples (NIST CSRC "SHA256.pdf"): "abc" and the 448-bit two-block message.
TEST(Sha256, MatchesTheFipsExamples) {
  EXPECT_EQ(Sha256Hex("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

// Save then load gives the same spectra bit for bit (17 significant digits round-trip a
// double exactly), the same provenance, and a sidecar checksum LoadSpectralTable accepts.
TEST(SaveSpectralTable, RoundTripsThroughLoadSpectralTable) {
  auto cc = LoadReflectanceSet("colorchecker");
  ASSERT_TRUE(cc.ok());
  const auto path = testing::WriteTemp("out.csv", "");
  ASSERT_TRUE(SaveSpectralTable(path, *cc).ok());
  auto back = LoadSpectralTable(path);
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(back->name(), cc->name());
  EXPECT_EQ(back->provenance().source, cc->provenance().source);
  ASSERT_EQ(back->names(), cc->names());
  for (size_t s = 0; s < cc->size(); ++s) EXPECT_EQ(back->at(s).values(), cc->at(s).values());
}

TEST(SaveSpectralTable, RefusesNamesThatCsvCannotHoldAndNonFiniteValues) {
  const auto path = testing::WriteTemp("bad.csv", "");
  const SpectralTable comma("t", {"a,b"}, {Spectrum::Constant(1)}, {});
  EXPECT_FALSE(SaveSpectralTable(path, comma).ok());
  Spectrum nan = Spectrum::Constant(1);
  nan[5] = std::nan("");
  EXPECT_FALSE(SaveSpectralTable(path, SpectralTable("t", {"a"}, {nan}, {})).ok());
  EXPECT_FALSE(SaveSpectralTable(path, SpectralTable()).ok());
}

}  // namespace
}  // namespace impasto::spectral
