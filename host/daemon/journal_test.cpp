// The journal (durable JSON lines) and the dose ledger's arithmetic.
#include "daemon/journal.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <thread>

#include "daemon/dose_ledger.h"

namespace impasto::daemon {
namespace {
namespace fs = std::filesystem;

class JournalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("impasto_journal_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(JournalTest, ConcurrentAppendsEachLandAsOneWholeLine) {
  Journal j;
  ASSERT_TRUE(j.Open(dir_ / "j.jsonl").ok());
  auto writer = [&](int id) {
    for (int i = 0; i < 100; ++i) ASSERT_TRUE(j.Append("frame", {{"writer", id}, {"i", i}}).ok());
  };
  std::thread a(writer, 1), b(writer, 2);
  a.join();
  b.join();
  auto c = ReadJournal(dir_ / "j.jsonl");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_EQ(c->entries.size(), 200u);  // no line lost or torn by interleaving
  EXPECT_FALSE(c->torn_tail);
  int per_writer[3] = {0, 0, 0};
  for (const auto& e : c->entries) {
    EXPECT_EQ(e["event"], "frame");
    EXPECT_EQ(e["t"].get<std::string>().size(), 24u);  // YYYY-MM-DDTHH:MM:SS.mmmZ
    per_writer[e["writer"].get<int>()]++;
  }
  EXPECT_EQ(per_writer[1], 100);
  EXPECT_EQ(per_writer[2], 100);
}

TEST_F(JournalTest, ReopeningAppendsAndATornLastLineIsReportedNotFatal) {
  {
    Journal j;
    ASSERT_TRUE(j.Open(dir_ / "j.jsonl").ok());
    ASSERT_TRUE(j.Append("claimed", {{"job_file", "a.json"}}).ok());
  }
  {
    Journal j;
    ASSERT_TRUE(j.Open(dir_ / "j.jsonl").ok());
    ASSERT_TRUE(j.Append("done").ok());
  }
  std::ofstream(dir_ / "j.jsonl", std::ios::app) << R"({"event": "fail)";  // crash mid-write
  auto c = ReadJournal(dir_ / "j.jsonl");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_EQ(c->entries.size(), 2u);
  EXPECT_EQ(c->entries[0]["job_file"], "a.json");
  EXPECT_EQ(c->entries[1]["event"], "done");
  EXPECT_TRUE(c->torn_tail);
}

// Measured bug: after a crash mid-write the next daemon appended straight after the torn
// bytes, gluing its first line to them, and from then on ReadJournal rejected the file.
TEST_F(JournalTest, OpenRepairsATornTailSoLaterLinesStayReadable) {
  const fs::path p = dir_ / "j.jsonl";
  std::ofstream(p) << "{\"event\": \"claimed\"}\n{\"event\": \"done\"}\n{\"event\": \"fail";
  const size_t whole = std::string("{\"event\": \"claimed\"}\n{\"event\": \"done\"}\n").size();
  const auto torn = static_cast<long long>(fs::file_size(p) - whole);  // 15: {"event": "fail
  {
    Journal j;
    ASSERT_TRUE(j.Open(p).ok());
    std::ifstream in(p, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(text.substr(0, whole), "{\"event\": \"claimed\"}\n{\"event\": \"done\"}\n");
    EXPECT_EQ(text.find("fail"), std::string::npos);  // the torn bytes are gone, not kept
    EXPECT_EQ(text.back(), '\n');
    ASSERT_TRUE(j.Append("daemon_started").ok());
  }
  auto c = ReadJournal(p);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_FALSE(c->torn_tail);
  ASSERT_EQ(c->entries.size(), 4u);
  EXPECT_EQ(c->entries[0]["event"], "claimed");
  EXPECT_EQ(c->entries[1]["event"], "done");
  EXPECT_EQ(c->entries[2]["event"], "journal_repaired");
  EXPECT_EQ(c->entries[2]["bytes_dropped"], torn);
  EXPECT_EQ(c->entries[3]["event"], "daemon_started");

  // A clean file is left alone: reopening adds no second repair record.
  {
    Journal j;
    ASSERT_TRUE(j.Open(p).ok());
  }
  EXPECT_EQ(ReadJournal(p)->entries.size(), 4u);
}

TEST_F(JournalTest, AFileOfOnlyATornLineIsCutToNothingAndRecorded) {
  const fs::path p = dir_ / "j.jsonl";
  std::ofstream(p) << "{\"eve";
  Journal j;
  ASSERT_TRUE(j.Open(p).ok());
  ASSERT_TRUE(j.Append("daemon_started").ok());
  auto c = ReadJournal(p);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  ASSERT_EQ(c->entries.size(), 2u);
  EXPECT_EQ(c->entries[0]["event"], "journal_repaired");
  EXPECT_EQ(c->entries[0]["bytes_dropped"], 5);
  EXPECT_EQ(c->entries[1]["event"], "daemon_started");
}

TEST_F(JournalTest, ANewOrEmptyJournalGetsNoRepairRecord) {
  Journal j;
  ASSERT_TRUE(j.Open(dir_ / "new.jsonl").ok());
  ASSERT_TRUE(j.Open(dir_ / "new.jsonl").ok());  // reopening the empty file
  ASSERT_TRUE(j.Append("daemon_started").ok());
  auto c = ReadJournal(dir_ / "new.jsonl");
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->entries.size(), 1u);
  EXPECT_EQ(c->entries[0]["event"], "daemon_started");
  EXPECT_FALSE(j.Open(dir_ / "missing-dir" / "j.jsonl").ok());
  EXPECT_FALSE(j.Append("x").ok());  // a failed Open leaves it closed, not on the old file
}

TEST_F(JournalTest, MalformedInnerLineIsAnErrorNamingTheLine) {
  std::ofstream(dir_ / "j.jsonl") << "{\"event\": \"a\"}\ngarbage\n{\"event\": \"b\"}\n";
  auto c = ReadJournal(dir_ / "j.jsonl");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().where, (dir_ / "j.jsonl").string() + ":2");
}

// lux·s = E × t (CIE 157:2004 counts exposure as illuminance × time): 1200 lx for 250 ms is
// 300 lx·s exactly; of the host's and the controller's counts the longer one is used.
TEST_F(JournalTest, DoseIsIlluminanceTimesTheLongerOnTime) {
  LampExposure e;
  e.lamp = "TOP";
  e.on_ms = 250.0;
  e.illuminance_lux = 1200.0;
  EXPECT_DOUBLE_EQ(*LuxSeconds(e), 300.0);
  e.controller_on_ms = 240.0;
  EXPECT_DOUBLE_EQ(*LuxSeconds(e), 300.0);  // the host's 250 ms
  e.controller_on_ms = 262.0;
  EXPECT_DOUBLE_EQ(*LuxSeconds(e), 1200.0 * 0.262);
  e.illuminance_lux.reset();
  EXPECT_FALSE(LuxSeconds(e).has_value());  // unknown illuminance is not zero dose

  LampExposure f{"AZ000", 1, 100.0, 100.0, 500.0};
  ASSERT_TRUE(AppendDose(dir_ / "dose.jsonl", "job1", "abc", {e, f}).ok());
  ASSERT_TRUE(AppendDose(dir_ / "dose.jsonl", "job2", "abc", {f}).ok());
  auto c = ReadJournal(dir_ / "dose.jsonl");  // same JSON-lines format
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->entries.size(), 3u);
  EXPECT_TRUE(c->entries[0]["lux_s"].is_null());
  EXPECT_DOUBLE_EQ(c->entries[1]["lux_s"].get<double>(), 50.0);  // 500 lx × 0.1 s
  EXPECT_EQ(c->entries[2]["job"], "job2");
}

}  // namespace
}  // namespace impasto::daemon
