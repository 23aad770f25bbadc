// GPIO lines: the fakes record what the booth did, the file-backed fakes read and write their
// files, and the gpiod backend reports a missing chip by name (no test here needs GPIO
// hardware).
#include <gtest/gtest.h>

#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "io/gpio_lines.h"

namespace impasto::io {
namespace {

// Drives a line through the interface only, the way the daemon will.
Status PulseTwice(OutputLine& line) {
  for (int i = 0; i < 2; ++i) {
    IMPASTO_RETURN_IF_ERROR(line.Set(true));
    IMPASTO_RETURN_IF_ERROR(line.Set(false));
  }
  return OkStatus();
}

TEST(FakeLinesTest, OutputRecordsEveryWriteInOrder) {
  FakeOutputLine fake("lamp relay", /*initial_high=*/true);
  EXPECT_TRUE(fake.level());
  EXPECT_TRUE(fake.writes().empty());
  ASSERT_TRUE(PulseTwice(fake).ok());
  EXPECT_EQ(fake.writes(), (std::vector<bool>{true, false, true, false}));
  EXPECT_FALSE(fake.level());
  EXPECT_EQ(fake.Describe(), "lamp relay");
}

TEST(FakeLinesTest, InjectedFailureIsReportedOnceAndLeavesLevelUnchanged) {
  FakeOutputLine fake("door lock");
  fake.FailNextWrite(MakeError(ErrorCode::kDevice, "relay driver fault"));
  const Status first = fake.Set(true);
  ASSERT_FALSE(first.ok());
  EXPECT_EQ(first.error().code, ErrorCode::kDevice);
  EXPECT_EQ(first.error().where, "door lock");  // the fake names itself when the error did not
  EXPECT_FALSE(fake.level());
  EXPECT_TRUE(fake.writes().empty());
  EXPECT_TRUE(fake.Set(true).ok());  // only the next write fails
  EXPECT_EQ(fake.writes(), std::vector<bool>{true});
}

TEST(FakeLinesTest, InputReturnsTheLevelSetAndCountsReads) {
  FakeInputLine fake("e-stop sense");
  InputLine& line = fake;
  auto low = line.Get();
  ASSERT_TRUE(low.ok());
  EXPECT_FALSE(*low);
  fake.SetLevel(true);
  auto high = line.Get();
  ASSERT_TRUE(high.ok());
  EXPECT_TRUE(*high);
  EXPECT_EQ(fake.reads(), 2);
}

TEST(GpiodLinesTest, MissingChipIsNamedInTheError) {
  if (!GpiodBuilt()) GTEST_SKIP() << "built with IMPASTO_WITH_GPIOD=OFF";
  // A chip number no machine has (the kernel numbers chips from 0 in probe order).
  const std::string chip = "gpiochip987";
  ASSERT_FALSE(std::filesystem::exists("/dev/" + chip));
  auto out = OpenGpiodOutput(chip, 3, false);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.error().code, ErrorCode::kNotFound);
  EXPECT_NE(out.error().message.find(chip), std::string::npos) << out.error().ToString();
  EXPECT_EQ(out.error().where, "GPIO chip 'gpiochip987' line 3");

  auto in = OpenGpiodInput("/dev/" + chip, 17);
  ASSERT_FALSE(in.ok());
  EXPECT_NE(in.error().ToString().find("/dev/gpiochip987"), std::string::npos)
      << in.error().ToString();
  EXPECT_NE(in.error().where.find("line 17"), std::string::npos);
}

TEST(GpiodLinesTest, DisabledBackendSaysHowToEnableIt) {
  if (GpiodBuilt()) GTEST_SKIP() << "built with IMPASTO_WITH_GPIOD=ON";
  auto out = OpenGpiodOutput("gpiochip0", 0, false);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.error().code, ErrorCode::kUnsupported);
  EXPECT_NE(out.error().message.find("IMPASTO_WITH_GPIOD"), std::string::npos);
}

}  // namespace
}  // namespace impasto::io

namespace impasto::io {
namespace {

// The file-backed fake chip ("fake:DIR", gpio_lines.h) the daemon's tests drive from outside.
class FileLinesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (std::filesystem::temp_directory_path() / "impasto_lines_XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  void Write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / ".tmp") << text;
    std::filesystem::rename(dir_ / ".tmp", dir_ / name);
  }
  std::string Read(const std::string& name) {
    std::ifstream in(dir_ / name);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  std::filesystem::path dir_;
};

TEST_F(FileLinesTest, InputReadsTheLevelFileEveryTime) {
  Write("4", "0\n");
  auto in = OpenInputLine("fake:" + dir_.string(), 4);
  ASSERT_TRUE(in.ok()) << in.error().ToString();
  EXPECT_FALSE(*(*in)->Get());
  Write("4", "1");
  EXPECT_TRUE(*(*in)->Get());
  EXPECT_NE((*in)->Describe().find((dir_ / "4").string()), std::string::npos);
}

TEST_F(FileLinesTest, MissingOrMalformedLevelFilesAreNamed) {
  auto missing = OpenInputLine("fake:" + dir_.string(), 9);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(missing.error().where, (dir_ / "9").string());
  Write("9", "1");
  auto in = OpenFileInput(dir_, 9);
  ASSERT_TRUE(in.ok());
  Write("9", "high");
  auto bad = (*in)->Get();
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().code, ErrorCode::kParse);
  EXPECT_NE(bad.error().message.find("\"high\""), std::string::npos) << bad.error().ToString();
}

TEST_F(FileLinesTest, OutputWritesItsLevelAndLogsEveryWriteInOrder) {
  auto out = OpenOutputLine("fake:" + dir_.string(), 6, /*initial_high=*/true);
  ASSERT_TRUE(out.ok()) << out.error().ToString();
  EXPECT_EQ(Read("6"), "1\n");
  const int64_t before = MonotonicUs();
  ASSERT_TRUE((*out)->Set(false).ok());
  EXPECT_EQ(Read("6"), "0\n");
  std::stringstream log(Read("6.log"));
  std::vector<std::pair<int64_t, int>> rows;
  int64_t t = 0;
  int level = 0;
  while (log >> t >> level) rows.emplace_back(t, level);
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].second, 1);
  EXPECT_EQ(rows[1].second, 0);
  EXPECT_GE(rows[1].first, before) << "log times are MonotonicUs()";
  EXPECT_LE(rows[1].first, MonotonicUs());
  auto nowhere = OpenOutputLine("fake:" + (dir_ / "absent").string(), 1, false);
  ASSERT_FALSE(nowhere.ok());
  EXPECT_NE(nowhere.error().where.find("absent"), std::string::npos);
}

TEST_F(FileLinesTest, ChipsWithoutTheFakePrefixGoToGpiod) {
  auto in = OpenInputLine("gpiochip987", 2);
  ASSERT_FALSE(in.ok());
  EXPECT_EQ(in.error().code, GpiodBuilt() ? ErrorCode::kNotFound : ErrorCode::kUnsupported);
  EXPECT_EQ(in.error().where, "GPIO chip 'gpiochip987' line 2");
}

}  // namespace
}  // namespace impasto::io
