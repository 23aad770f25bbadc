// GPIO lines: the fakes record what the booth did, and the gpiod backend reports a missing
// chip by name (no test here needs GPIO hardware).
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>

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
