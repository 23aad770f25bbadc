// The spool queue: job files, atomic claim, done/failed filing, and recovery of a job left
// in running/ by a daemon that died.
#include "daemon/spool.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "daemon/daemon.h"
#include "daemon/journal.h"

namespace impasto::daemon {
namespace {
namespace fs = std::filesystem;

class SpoolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("impasto_spool_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void Drop(const std::string& file, const std::string& text, int age_s) {
    const fs::path p = dir_ / "spool" / "incoming" / file;
    std::ofstream(p) << text;
    fs::last_write_time(p, fs::file_time_type::clock::now() - std::chrono::seconds(age_s));
  }
  fs::path dir_;
};

TEST_F(SpoolTest, JobFileParsesAndBadFieldsAreNamed) {
  auto j = ParseJob(R"({"name": "rembrandt_1642", "lamps": ["TOP", "AZ000"], "outputs": ["archive"]})", "a.json");
  ASSERT_TRUE(j.ok()) << j.error().ToString();
  EXPECT_EQ(j->lamps.size(), 2u);
  EXPECT_FALSE(j->preview);
  EXPECT_TRUE(ParseJob(R"({"name": "x"})", "a.json")->preview);  // both outputs by default
  EXPECT_EQ(ParseJob(R"({"name": "../etc"})", "a.json").error().where, "a.json: name");
  EXPECT_EQ(ParseJob(R"({"name": "x", "lamp": ["TOP"]})", "a.json").error().where, "a.json: lamp");
  EXPECT_EQ(ParseJob(R"({"name": "x", "lamps": ["TOP", "TOP"]})", "a.json").error().where, "a.json: lamps");
  EXPECT_EQ(ParseJob(R"({"name": "x", "outputs": ["tiff"]})", "a.json").error().where, "a.json: outputs");
  EXPECT_EQ(ParseJob(R"({"lamps": ["TOP"]})", "a.json").error().where, "a.json: name");
}

TEST_F(SpoolTest, ClaimTakesTheOldestJobAndIgnoresHiddenAndForeignFiles) {
  auto spool = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(spool.ok()) << spool.error().ToString();
  Drop("b.json", R"({"name": "b"})", 10);
  Drop("a.json", R"({"name": "a"})", 5);      // newer, though it sorts first by name
  Drop(".c.json", R"({"name": "c"})", 50);    // still being written by a client
  Drop("d.txt", "notes", 60);
  EXPECT_EQ(spool->Pending(), (std::vector<std::string>{"b.json", "a.json"}));
  auto first = spool->ClaimNext();
  ASSERT_TRUE(first.ok() && first->has_value());
  EXPECT_EQ((*first)->file, "b.json");
  EXPECT_TRUE(fs::exists(dir_ / "spool/running/b.json"));
  EXPECT_FALSE(fs::exists(dir_ / "spool/incoming/b.json"));
  auto second = spool->ClaimNext();
  ASSERT_TRUE(second.ok() && second->has_value());
  EXPECT_EQ((*second)->file, "a.json");
  auto none = spool->ClaimNext();
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  EXPECT_EQ(spool->Running().size(), 2u);
}

TEST_F(SpoolTest, FinishFilesTheJobAndItsResultUnderDoneOrFailed) {
  auto spool = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(spool.ok());
  Drop("ok.json", R"({"name": "ok"})", 2);
  Drop("bad.json", R"({"name": "bad"})", 1);
  auto a = spool->ClaimNext();
  auto b = spool->ClaimNext();
  ASSERT_TRUE(spool->Finish(**a, true, {{"archive", "out/ok/painting.exr"}}).ok());
  ASSERT_TRUE(spool->Finish(**b, false, {{"error", {{"message", "boom"}}}}).ok());
  EXPECT_TRUE(fs::exists(dir_ / "spool/done/ok.json"));
  EXPECT_TRUE(fs::exists(dir_ / "spool/failed/bad.json"));
  std::ifstream r(dir_ / "spool/done/ok.result.json");
  const auto j = nlohmann::json::parse(r);
  EXPECT_EQ(j["archive"], "out/ok/painting.exr");
  EXPECT_TRUE(spool->Running().empty());
  EXPECT_EQ(ResultFileName("x.json"), "x.result.json");
}

// A daemon that died mid-job left it in running/: the next start fails it "interrupted"
// (never re-runs it: the painting may already have had its light) and journals that.  The
// controller is unreachable here, which must not stop the recovery.
TEST_F(SpoolTest, RestartFailsAJobLeftInRunningAsInterrupted) {
  ASSERT_TRUE(Spool::Open(dir_ / "spool").ok());
  std::ofstream(dir_ / "spool/running/night.json") << R"({"name": "night"})";
  DaemonConfig c;
  c.rig = "unix:" + (dir_ / "no-controller.sock").string();
  c.camera = "sim:" + (dir_ / "none").string();
  c.calibration = dir_ / "bundles";
  c.spool = dir_ / "spool";
  c.output = dir_ / "out";
  Daemon d(c);
  ASSERT_TRUE(d.Start().ok());
  EXPECT_FALSE(fs::exists(dir_ / "spool/running/night.json"));
  ASSERT_TRUE(fs::exists(dir_ / "spool/failed/night.json"));
  std::ifstream r(dir_ / "spool/failed/night.result.json");
  const auto j = nlohmann::json::parse(r);
  EXPECT_EQ(j["error"]["message"], "interrupted");
  auto journal = ReadJournal(dir_ / "spool/journal.jsonl");
  ASSERT_TRUE(journal.ok());
  bool journaled = false;
  for (const auto& e : journal->entries) {
    journaled |= e["event"] == "failed" && e.value("job_file", "") == "night.json";
  }
  EXPECT_TRUE(journaled);
}

}  // namespace
}  // namespace impasto::daemon
