// The dose ledger: on/off pairing, crash recovery charged to the restart, per-artwork sums,
// budget refusals, torn-tail repair, ids across restarts.  Doses are closed forms: lux·s =
// E × t with E and t chosen so the products are exact in binary floating point.
#include "daemon/dose_ledger.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "daemon/journal.h"

namespace impasto::daemon {
namespace {

class DoseLedgerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("impasto_dose_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
    path_ = dir_ / "dose.jsonl";
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  static ExposureStart Start(const std::string& job, const std::string& artwork,
                             const std::string& lamp, std::optional<double> lux = 1200.0) {
    return {job, artwork, "v1", lamp, 3, lux};
  }
  std::string Text() const {
    std::ifstream in(path_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }

  std::filesystem::path dir_;
  std::filesystem::path path_;
};

TEST_F(DoseLedgerTest, OnRecordIsDurableBeforeTheLampAndOffRecordCarriesTheLongerOnTime) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  auto id = ledger.BeginExposure(Start("job1", "rembrandt_1642", "TOP"));
  ASSERT_TRUE(id.ok()) << id.error().ToString();
  EXPECT_EQ(*id, 1u);  // ids start at 1: 0 is free for "no exposure"
  {
    // What a reader (or a crash) sees between on and off: the "on" line, nothing else.
    auto c = ReadJournal(path_);
    ASSERT_TRUE(c.ok());
    ASSERT_EQ(c->entries.size(), 1u);
    const auto& on = c->entries[0];
    EXPECT_EQ(on["record"], "on");
    EXPECT_EQ(on["id"], 1);
    EXPECT_EQ(on["artwork"], "rembrandt_1642");
    EXPECT_EQ(on["job"], "job1");
    EXPECT_EQ(on["lamp"], "TOP");
    EXPECT_EQ(on["rig_lamp"], 3);
    EXPECT_DOUBLE_EQ(on["illuminance_lux"].get<double>(), 1200.0);
    EXPECT_TRUE(on["t_unix_ms"].is_number_integer());
    EXPECT_EQ(on["t"].get<std::string>().size(), 24u);  // 2026-12-21T10:00:00.000Z
  }
  // The controller counted 262 ms, the host 250 ms: the longer one, 1200 lx × 0.262 s.
  ASSERT_TRUE(ledger.EndExposure(*id, 250.0, 262.0).ok());
  auto c = ReadJournal(path_);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->entries.size(), 2u);
  const auto& off = c->entries[1];
  EXPECT_EQ(off["record"], "off");
  EXPECT_EQ(off["id"], 1);
  EXPECT_DOUBLE_EQ(off["on_ms"].get<double>(), 250.0);
  EXPECT_DOUBLE_EQ(off["controller_on_ms"].get<double>(), 262.0);
  EXPECT_DOUBLE_EQ(off["lux_s"].get<double>(), 1200.0 * 0.262);
  EXPECT_FALSE(off.contains("closed_by"));

  EXPECT_EQ(ledger.EndExposure(*id, 250.0, std::nullopt).error().code, ErrorCode::kNotFound);
}

TEST_F(DoseLedgerTest, CrashBetweenOnAndOffIsChargedUpToTheRestart) {
  int64_t start_ms = 0;
  {
    DoseLedger ledger;
    ASSERT_TRUE(ledger.Open(path_).ok());
    auto a = ledger.BeginExposure(Start("job1", "vermeer", "TOP", 1000.0));
    ASSERT_TRUE(ledger.EndExposure(*a, 250.0, std::nullopt).ok());
    ASSERT_TRUE(ledger.BeginExposure(Start("job1", "vermeer", "AZ000", 1000.0)).ok());
    // The daemon dies here with AZ000 lit: no "off" record.
  }
  auto before = ReadDoseLedger(path_);
  ASSERT_TRUE(before.ok());
  ASSERT_EQ(before->exposures.size(), 2u);
  EXPECT_TRUE(before->exposures[1].open);
  start_ms = before->exposures[1].t_unix_ms;

  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  // Restarted 90 s after the lamp went on: charged 90 000 ms at 1000 lx = 90 000 lux·s.
  auto closed = ledger.CloseOpenExposures(start_ms + 90000, "daemon restarted");
  ASSERT_TRUE(closed.ok());
  EXPECT_EQ(*closed, 1);
  auto after = ReadDoseLedger(path_);
  ASSERT_TRUE(after.ok());
  const DoseExposure& e = after->exposures[1];
  EXPECT_FALSE(e.open);
  EXPECT_DOUBLE_EQ(e.on_ms, 90000.0);
  EXPECT_FALSE(e.controller_on_ms.has_value());
  EXPECT_DOUBLE_EQ(*e.lux_s, 90000.0);
  EXPECT_EQ(e.closed_by, "daemon restarted");
  auto dose = ledger.Artwork("vermeer");
  ASSERT_TRUE(dose.ok());
  EXPECT_DOUBLE_EQ(dose->total_lux_s, 250.0 + 90000.0);  // 1000 lx × (0.25 s + 90 s)
  EXPECT_EQ(dose->open_exposures, 0);
  // Nothing left to close the second time.
  EXPECT_EQ(*ledger.CloseOpenExposures(start_ms + 99000, "daemon restarted"), 0);
}

TEST_F(DoseLedgerTest, OpenExposureIsCountedUpToNowWhileTheLampMayBeLit) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  ASSERT_TRUE(ledger.BeginExposure(Start("job1", "vermeer", "TOP", 500.0)).ok());
  auto c = ReadDoseLedger(path_);
  ASSERT_TRUE(c.ok());
  const int64_t t0 = c->exposures[0].t_unix_ms;
  const ArtworkDose d = SumArtworkDose(*c, "vermeer", t0 + 4000);
  ASSERT_EQ(d.exposures.size(), 1u);
  EXPECT_TRUE(d.exposures[0].open);
  EXPECT_EQ(d.open_exposures, 1);
  EXPECT_DOUBLE_EQ(d.total_on_ms, 4000.0);
  EXPECT_DOUBLE_EQ(d.total_lux_s, 2000.0);  // 500 lx × 4 s
  // A clock stepped back before the start charges zero, not a negative dose.
  EXPECT_DOUBLE_EQ(SumArtworkDose(*c, "vermeer", t0 - 1000).total_lux_s, 0.0);
}

TEST_F(DoseLedgerTest, TotalsPerArtworkSumOverJobsAndLeaveOtherArtworksOut) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  auto expose = [&](const std::string& job, const std::string& artwork, double lux, double ms) {
    auto id = ledger.BeginExposure(Start(job, artwork, "TOP", lux));
    ASSERT_TRUE(id.ok());
    ASSERT_TRUE(ledger.EndExposure(*id, ms, std::nullopt).ok());
  };
  expose("monday", "rembrandt_1642", 1200.0, 250.0);  // 300 lux·s
  expose("monday", "rembrandt_1642", 800.0, 125.0);   // 100 lux·s
  expose("monday", "vermeer", 4000.0, 1000.0);        // 4000 lux·s, another painting
  expose("tuesday", "rembrandt_1642", 1000.0, 500.0); // 500 lux·s
  auto d = ledger.Artwork("rembrandt_1642");
  ASSERT_TRUE(d.ok());
  ASSERT_EQ(d->exposures.size(), 3u);
  EXPECT_DOUBLE_EQ(d->total_lux_s, 900.0);
  EXPECT_DOUBLE_EQ(d->total_on_ms, 875.0);
  EXPECT_EQ(d->exposures[0].job, "monday");
  EXPECT_EQ(d->exposures[2].job, "tuesday");
  EXPECT_DOUBLE_EQ(*d->exposures[1].lux_s, 100.0);
  auto none = ledger.Artwork("nobody");
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->exposures.empty());
  EXPECT_DOUBLE_EQ(none->total_lux_s, 0.0);
}

TEST_F(DoseLedgerTest, JobThatWouldExceedTheBudgetIsRefusedNamingArtworkDoseSoFarAndBudget) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  // 1000 lx for 90 s = 90 000 lux·s = 25 lux·h so far.
  auto id = ledger.BeginExposure(Start("job1", "rembrandt_1642", "TOP", 1000.0));
  ASSERT_TRUE(ledger.EndExposure(*id, 90000.0, std::nullopt).ok());

  EXPECT_TRUE(ledger.CheckBudget("rembrandt_1642", 1e9, std::nullopt).ok());  // no budget
  // 25 + 25 = 50 lux·h: exactly the budget is allowed.
  EXPECT_TRUE(ledger.CheckBudget("rembrandt_1642", 90000.0, 50.0).ok());
  const Status s = ledger.CheckBudget("rembrandt_1642", 90000.0 + 3.6, 50.0);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kOutOfRange);
  const std::string& m = s.error().message;
  EXPECT_NE(m.find("\"rembrandt_1642\""), std::string::npos) << m;
  EXPECT_NE(m.find("25.000 lux·h (90000.0 lux·s) so far"), std::string::npos) << m;
  EXPECT_NE(m.find("would add 25.001 lux·h"), std::string::npos) << m;
  EXPECT_NE(m.find("budget of 50.000 lux·h"), std::string::npos) << m;
  // Another painting's budget is its own.
  EXPECT_TRUE(ledger.CheckBudget("vermeer", 90000.0, 50.0).ok());
}

TEST_F(DoseLedgerTest, UnknownIlluminanceIsNotZeroDoseSoABudgetCannotBeChecked) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  auto id = ledger.BeginExposure(Start("job1", "vermeer", "TOP", std::nullopt));
  ASSERT_TRUE(ledger.EndExposure(*id, 250.0, std::nullopt).ok());
  auto d = ledger.Artwork("vermeer");
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->unknown_dose_exposures, 1);
  EXPECT_FALSE(d->exposures[0].lux_s.has_value());
  EXPECT_TRUE(ledger.CheckBudget("vermeer", 10.0, std::nullopt).ok());
  const Status s = ledger.CheckBudget("vermeer", 10.0, 50.0);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("no illuminance"), std::string::npos) << s.error().message;
  EXPECT_FALSE(ledger.CheckBudget("x", -1.0, 50.0).ok());  // a negative plan is a bug upstream
}

TEST_F(DoseLedgerTest, TornLastLineIsCutAtTheLastNewlineAndIdsContinueAfterReopen) {
  {
    DoseLedger ledger;
    ASSERT_TRUE(ledger.Open(path_).ok());
    for (int i = 0; i < 3; ++i) {
      auto id = ledger.BeginExposure(Start("job1", "vermeer", "L" + std::to_string(i)));
      ASSERT_TRUE(ledger.EndExposure(*id, 100.0, std::nullopt).ok());
    }
  }
  const std::string good = Text();
  std::ofstream(path_, std::ios::app) << R"({"record":"off","id":3,"t":"2026-)";  // power cut
  auto torn = ReadDoseLedger(path_);  // a reader skips it and says so
  ASSERT_TRUE(torn.ok());
  EXPECT_TRUE(torn->torn_tail);

  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  EXPECT_TRUE(ledger.repaired_torn_tail());
  EXPECT_EQ(Text(), good);
  auto id = ledger.BeginExposure(Start("job2", "vermeer", "TOP"));
  ASSERT_TRUE(id.ok());
  EXPECT_EQ(*id, 4u);  // max id in the file + 1
  ASSERT_TRUE(ledger.EndExposure(*id, 100.0, std::nullopt).ok());
  auto c = ReadDoseLedger(path_);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_FALSE(c->torn_tail);
  EXPECT_EQ(c->exposures.size(), 4u);
}

TEST_F(DoseLedgerTest, MalformedInnerLinesAndOrphanRecordsAreErrorsNamingTheLine) {
  std::ofstream(path_) << "{\"record\":\"on\"}\n";
  auto c = ReadDoseLedger(path_);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().where, path_.string() + ":1");
  EXPECT_NE(c.error().message.find("\"id\""), std::string::npos);

  std::ofstream(path_) << "\n{\"record\":\"off\",\"id\":7,\"on_ms\":1}\n";
  c = ReadDoseLedger(path_);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.error().where, path_.string() + ":2");
  DoseLedger ledger;
  EXPECT_FALSE(ledger.Open(path_).ok());  // the daemon will not budget against a broken ledger

  EXPECT_EQ(ReadDoseLedger(dir_ / "absent.jsonl").error().where, (dir_ / "absent.jsonl").string());
}

TEST_F(DoseLedgerTest, LinesOfTheOldAfterTheCaptureFormatAreSkippedNotMisattributed) {
  LampExposure e{"TOP", 0, 100.0, std::nullopt, 1000.0};
  ASSERT_TRUE(AppendDose(path_, "old_job", "v0", {e, e}).ok());
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  auto id = ledger.BeginExposure(Start("job1", "vermeer", "TOP", 1000.0));
  ASSERT_TRUE(ledger.EndExposure(*id, 100.0, std::nullopt).ok());
  auto c = ReadDoseLedger(path_);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->legacy_lines, 2);
  EXPECT_DOUBLE_EQ(SumArtworkDose(*c, "vermeer", 0).total_lux_s, 100.0);
}

TEST_F(DoseLedgerTest, ConcurrentExposuresGetDistinctIdsAndWholeLines) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  constexpr int kThreads = 4, kEach = 25;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&ledger, t] {
      for (int i = 0; i < kEach; ++i) {
        auto id = ledger.BeginExposure(Start("job" + std::to_string(t), "vermeer", "TOP", 1000.0));
        ASSERT_TRUE(id.ok());
        ASSERT_TRUE(ledger.EndExposure(*id, 8.0, std::nullopt).ok());
      }
    });
  }
  for (std::thread& t : threads) t.join();
  auto c = ReadDoseLedger(path_);
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  std::set<uint64_t> ids;
  for (const DoseExposure& e : c->exposures) {
    EXPECT_FALSE(e.open);
    ids.insert(e.id);
  }
  EXPECT_EQ(ids.size(), static_cast<size_t>(kThreads * kEach));
  EXPECT_DOUBLE_EQ(SumArtworkDose(*c, "vermeer", 0).total_lux_s, kThreads * kEach * 8.0);
}

TEST_F(DoseLedgerTest, ExposureWithoutArtworkIsRefusedBeforeAnythingIsWritten) {
  DoseLedger ledger;
  ASSERT_TRUE(ledger.Open(path_).ok());
  EXPECT_EQ(ledger.BeginExposure(Start("job1", "", "TOP")).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(Text(), "");
}

}  // namespace
}  // namespace impasto::daemon
