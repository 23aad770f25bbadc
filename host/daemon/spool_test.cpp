// The spool queue: job files, atomic claim, done/failed filing, and recovery of a job left
// in running/ by a daemon that died.
#include "daemon/spool.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <fstream>
#include <set>
#include <sstream>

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
  fs::path spool(const std::string& rel) const { return dir_ / "spool" / rel; }
  static std::string Read(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // Claims the single job `file` dropped just now.
  ClaimedJob DropAndClaim(Spool& s, const std::string& file, const std::string& text) {
    Drop(file, text, 1);
    auto c = s.ClaimNext();
    EXPECT_TRUE(c.ok() && c->has_value());
    EXPECT_EQ((*c)->file, file);
    return **c;
  }
  fs::path dir_;
};

// name == prefix + "YYYYMMDDTHHMMSSZ" + ["-k"] + suffix; with_k: the "-k" must be there.
bool Stamped(const std::string& name, const std::string& prefix, const std::string& suffix,
             bool with_k) {
  if (!name.starts_with(prefix) || !name.ends_with(suffix)) return false;
  if (name.size() < prefix.size() + suffix.size()) return false;
  const std::string mid = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  auto digits = [](const std::string& d) {
    return !d.empty() && d.find_first_not_of("0123456789") == std::string::npos;
  };
  if (mid.size() < 16 || !digits(mid.substr(0, 8)) || mid[8] != 'T' ||
      !digits(mid.substr(9, 6)) || mid[15] != 'Z') {
    return false;
  }
  if (mid.size() == 16) return !with_k;
  return mid[16] == '-' && digits(mid.substr(17));
}

// "YYYYMMDDTHHMMSSZ" of now + offset_s, as the spool names refused and resumed files.
std::string CompactUtc(int offset_s) {
  const std::time_t t =
      std::chrono::system_clock::to_time_t(std::chrono::system_clock::now()) + offset_s;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

TEST_F(SpoolTest, JobFileParsesAndBadFieldsAreNamed) {
  auto j = ParseJob(R"({"name": "rembrandt_1642", "lamps": ["TOP", "AZ000"], "outputs": ["archive"]})", "a.json");
  ASSERT_TRUE(j.ok()) << j.error().ToString();
  EXPECT_EQ(j->lamps.size(), 2u);
  EXPECT_FALSE(j->preview);
  EXPECT_TRUE(ParseJob(R"({"name": "x"})", "a.json")->preview);  // both outputs by default
  EXPECT_EQ(ParseJob(R"({"name": "../etc"})", "a.json").error().where, "a.json: name");
  // "." and ".." are names of folders, not jobs: either would write outside its own folder.
  EXPECT_EQ(ParseJob(R"({"name": ".."})", "a.json").error().where, "a.json: name");
  EXPECT_EQ(ParseJob(R"({"name": "."})", "a.json").error().where, "a.json: name");
  EXPECT_EQ(ParseJob(R"({"name": "x", "lamp": ["TOP"]})", "a.json").error().where, "a.json: lamp");
  EXPECT_EQ(ParseJob(R"({"name": "x", "lamps": ["TOP", "TOP"]})", "a.json").error().where, "a.json: lamps");
  EXPECT_EQ(ParseJob(R"({"name": "x", "outputs": ["tiff"]})", "a.json").error().where, "a.json: outputs");
  EXPECT_EQ(ParseJob(R"({"lamps": ["TOP"]})", "a.json").error().where, "a.json: name");
}

TEST_F(SpoolTest, ArtworkDefaultsToTheNameAndResumeToFalse) {
  auto plain = ParseJob(R"({"name": "night_watch"})", "a.json");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->artwork, "night_watch");
  EXPECT_FALSE(plain->resume);
  auto full = ParseJob(
      R"({"name": "nw2", "artwork": "SK-C-5 Nachtwacht – Rembrandt", "resume": true})",
      "a.json");
  ASSERT_TRUE(full.ok()) << full.error().ToString();
  EXPECT_EQ(full->artwork, "SK-C-5 Nachtwacht \u2013 Rembrandt");
  EXPECT_TRUE(full->resume);
  const auto artwork = [](const std::string& value) {
    return ParseJob(R"({"name": "x", "artwork": )" + value + "}", "a.json");
  };
  EXPECT_TRUE(artwork("\"" + std::string(128, 'a') + "\"").ok());
  const std::vector<std::string> bad_values = {
      R"("")",           R"("   ")",         R"(42)",           R"(null)",
      R"("tab\there")",  R"("bell\u0007")",  R"("del\u007f")",  R"("c1\u0085")",
      "\"" + std::string(129, 'a') + "\""};
  for (const std::string& bad : bad_values) {
    auto r = artwork(bad);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_EQ(r.error().where, "a.json: artwork") << bad;
  }
  // 128 characters, not bytes: 128 two-byte letters are fine.
  std::string umlauts;
  for (int i = 0; i < 128; ++i) umlauts += "\u00e4";
  EXPECT_TRUE(artwork("\"" + umlauts + "\"").ok());
  EXPECT_EQ(ParseJob(R"({"name": "x", "resume": "yes"})", "a.json").error().where,
            "a.json: resume");
  EXPECT_EQ(ParseJob(R"({"name": "x", "resumed": true})", "a.json").error().where,
            "a.json: resumed");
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

TEST_F(SpoolTest, OpenCreatesTheInterruptedDirectory) {
  ASSERT_TRUE(Spool::Open(dir_ / "spool").ok());
  for (const char* sub : {"incoming", "running", "done", "failed", "interrupted"}) {
    EXPECT_TRUE(fs::is_directory(spool(sub))) << sub;
  }
}

// A second job of a name already filed must not replace the first one's record.
TEST_F(SpoolTest, FinishNeverOverwritesAnEarlierJobOfTheSameName) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->Finish(DropAndClaim(*s, "a.json", R"({"name": "a"})"), true, {{"run", 1}}).ok());
  const ClaimedJob again = DropAndClaim(*s, "a.json", R"({"name": "a", "lamps": ["TOP"]})");
  for (bool ok : {true, false}) {
    auto st = s->Finish(again, ok, {{"run", 2}});
    ASSERT_FALSE(st.ok());
    EXPECT_EQ(st.error().where, spool("done/a.json").string());
  }
  EXPECT_EQ(nlohmann::json::parse(Read(spool("done/a.result.json")))["run"], 1);
  EXPECT_EQ(Read(spool("done/a.json")), R"({"name": "a"})");
  EXPECT_TRUE(fs::exists(spool("running/a.json")));   // still there, still owned
  EXPECT_FALSE(fs::exists(spool("failed/a.json")));
  EXPECT_FALSE(fs::exists(spool("failed/a.result.json")));

  // A result left without its job (a crash between the two) blocks the name just the same.
  std::ofstream(spool("failed/b.result.json")) << R"({"run": 0})";
  auto b = s->Finish(DropAndClaim(*s, "b.json", R"({"name": "b"})"), true, {{"run", 1}});
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().where, spool("failed/b.result.json").string());
  EXPECT_FALSE(fs::exists(spool("done/b.result.json")));
  EXPECT_EQ(Read(spool("failed/b.result.json")), R"({"run": 0})");

  // The job file gone from running/ when it is filed (removed by hand): the move fails, and
  // the result just written is taken back, or it would block the name for good with no job
  // beside it.
  const ClaimedJob c = DropAndClaim(*s, "c.json", R"({"name": "c"})");
  fs::remove(c.path);
  auto filed = s->Finish(c, true, {{"run", 1}});
  ASSERT_FALSE(filed.ok());
  EXPECT_FALSE(fs::exists(spool("done/c.result.json")));
  EXPECT_FALSE(s->FileUsed("c.json"));
}

TEST_F(SpoolTest, FileUsedSeesDoneFailedAndInterruptedButNotRefusedOrWaiting) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->Finish(DropAndClaim(*s, "d.json", R"({"name": "d"})"), true, {}).ok());
  ASSERT_TRUE(s->Finish(DropAndClaim(*s, "f.json", R"({"name": "f"})"), false, {}).ok());
  ASSERT_TRUE(s->Interrupt(DropAndClaim(*s, "i.json", R"({"name": "i"})"), {}).ok());
  Drop("w.json", R"({"name": "w"})", 1);
  EXPECT_FALSE(s->FileUsed("w.json"));  // waiting is not used
  ASSERT_TRUE(s->Refuse("w.json", {}).ok());
  std::ofstream(spool("done/r.result.json")) << "{}";  // an orphaned result
  EXPECT_TRUE(s->FileUsed("d.json"));
  EXPECT_TRUE(s->FileUsed("f.json"));
  EXPECT_TRUE(s->FileUsed("i.json"));
  EXPECT_TRUE(s->FileUsed("r.json"));
  EXPECT_FALSE(s->FileUsed("w.json"));  // refused: it never ran
  EXPECT_FALSE(s->FileUsed("new.json"));
  EXPECT_FALSE(s->FileUsed("../done/d.json"));
}

// Refusing the same file name twice (two clients, or one client twice) files both, under
// distinct names, and replaces nothing.
TEST_F(SpoolTest, RefuseFilesEachCollidingJobUnderAFreshName) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->Finish(DropAndClaim(*s, "a.json", R"({"name": "a"})"), true, {{"run", 1}}).ok());
  // Occupy the plain refused name for the next seconds (only its result file), so the
  // first refusal must take a "-k" name.
  for (int dt = -1; dt <= 3; ++dt) {
    std::ofstream(spool("failed/a.refused-" + CompactUtc(dt) + ".result.json")) << "blocker";
  }
  std::set<std::string> names;
  for (int i = 1; i <= 2; ++i) {
    Drop("a.json", R"({"name": "a", "try": )" + std::to_string(i) + "}", 1);
    ASSERT_TRUE(s->FileUsed("a.json"));
    std::string filed;
    auto st = s->Refuse("a.json", {{"error", {{"message", "name used"}}}, {"try", i}}, &filed);
    ASSERT_TRUE(st.ok()) << st.error().ToString();
    EXPECT_TRUE(Stamped(filed, "a.refused-", ".json", /*with_k=*/true)) << filed;
    EXPECT_TRUE(names.insert(filed).second) << "second refusal reused " << filed;
    EXPECT_EQ(Read(spool("failed") / filed), R"({"name": "a", "try": )" + std::to_string(i) + "}");
    EXPECT_EQ(nlohmann::json::parse(Read(spool("failed") / ResultFileName(filed)))["try"], i);
    EXPECT_FALSE(fs::exists(spool("incoming/a.json")));
  }
  EXPECT_EQ(nlohmann::json::parse(Read(spool("done/a.result.json")))["run"], 1);  // untouched
  for (int dt = -1; dt <= 3; ++dt) {
    EXPECT_EQ(Read(spool("failed/a.refused-" + CompactUtc(dt) + ".result.json")), "blocker");
  }

  // From running/ too, after a claim.
  std::string filed;
  ASSERT_TRUE(s->Refuse(DropAndClaim(*s, "a.json", R"({"name": "a"})"), {}, &filed).ok());
  EXPECT_TRUE(names.insert(filed).second);
  EXPECT_TRUE(s->Running().empty());

  auto missing = s->Refuse("nothing.json", {});
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().where, spool("incoming/nothing.json").string());
}

TEST_F(SpoolTest, ClaimLeavesAJobWaitingWhileOneOfItsNameRuns) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  std::ofstream(spool("running/a.json")) << R"({"name": "a", "first": true})";
  Drop("a.json", R"({"name": "a"})", 1);
  auto c = s->ClaimNext();
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_FALSE(c->has_value());
  EXPECT_EQ(Read(spool("running/a.json")), R"({"name": "a", "first": true})");
  EXPECT_EQ(s->Pending(), std::vector<std::string>{"a.json"});
}

// An interrupted job is kept, not failed; a person resumes it, and the queued copy says so,
// while the interrupted run's result stays in interrupted/.
TEST_F(SpoolTest, InterruptAndResumeRoundTripKeepsTheHistory) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->Interrupt(DropAndClaim(*s, "nw.json", R"({"name": "nw", "lamps": ["TOP"]})"),
                           {{"error", {{"message", "interrupted"}}}, {"run", 1}})
                  .ok());
  EXPECT_TRUE(s->Running().empty());
  ASSERT_EQ(s->Interrupted().size(), 1u);
  EXPECT_EQ(s->Interrupted()[0].path, spool("interrupted/nw.json"));
  ASSERT_TRUE(fs::exists(spool("interrupted/nw.result.json")));

  // Not while a job of that name is waiting.
  Drop("nw.json", R"({"name": "nw", "other": 1})", 1);
  auto blocked = s->Resume("nw");
  ASSERT_FALSE(blocked.ok());
  EXPECT_EQ(blocked.error().where, spool("incoming/nw.json").string());
  EXPECT_TRUE(fs::exists(spool("interrupted/nw.json")));
  EXPECT_TRUE(fs::exists(spool("interrupted/nw.result.json")));
  fs::remove(spool("incoming/nw.json"));

  ASSERT_TRUE(s->Resume("nw").ok());
  EXPECT_EQ(s->Pending(), std::vector<std::string>{"nw.json"});
  const auto queued = nlohmann::json::parse(Read(spool("incoming/nw.json")));
  EXPECT_EQ(queued["resume"], true);
  EXPECT_EQ(queued["lamps"], nlohmann::json::array({"TOP"}));
  auto spec = ParseJob(Read(spool("incoming/nw.json")), "nw.json");
  ASSERT_TRUE(spec.ok()) << spec.error().ToString();
  EXPECT_TRUE(spec->resume);
  EXPECT_TRUE(s->Interrupted().empty());
  EXPECT_FALSE(fs::exists(spool("interrupted/nw.result.json")));
  EXPECT_FALSE(s->FileUsed("nw.json"));  // so the daemon will run it
  auto kept = [](const std::string& name) {
    return Stamped(name, "nw.resumed-", ".result.json", false) ||
           Stamped(name, "nw.resumed-", ".result.json", true);
  };
  std::vector<std::string> history;
  for (const auto& e : fs::directory_iterator(spool("interrupted"))) {
    history.push_back(e.path().filename().string());
  }
  ASSERT_EQ(history.size(), 1u);
  EXPECT_TRUE(kept(history[0])) << history[0];
  EXPECT_EQ(nlohmann::json::parse(Read(spool("interrupted") / history[0]))["run"], 1);
  for (const auto& e : fs::directory_iterator(spool("incoming"))) {
    EXPECT_EQ(e.path().filename(), "nw.json");  // no staging file left behind
  }

  // Interrupted again and resumed again: both earlier results kept, under distinct names.
  auto c = s->ClaimNext();
  ASSERT_TRUE(c.ok() && c->has_value());
  ASSERT_TRUE(s->Interrupt(**c, {{"run", 2}}).ok());
  ASSERT_TRUE(s->Resume("nw.json").ok());
  std::set<std::string> results;
  for (const auto& e : fs::directory_iterator(spool("interrupted"))) {
    const std::string name = e.path().filename().string();
    EXPECT_TRUE(kept(name)) << name;
    results.insert(nlohmann::json::parse(Read(e.path()))["run"].dump());
  }
  EXPECT_EQ(results, (std::set<std::string>{"1", "2"}));

  auto none = s->Resume("ghost");
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(none.error().where, spool("interrupted/ghost.json").string());
}

TEST_F(SpoolTest, InterruptNeverOverwritesAnInterruptedJob) {
  auto s = Spool::Open(dir_ / "spool");
  ASSERT_TRUE(s.ok());
  ASSERT_TRUE(s->Interrupt(DropAndClaim(*s, "x.json", R"({"name": "x"})"), {{"run", 1}}).ok());
  auto st = s->Interrupt(DropAndClaim(*s, "x.json", R"({"name": "x", "b": 2})"), {{"run", 2}});
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().where, spool("interrupted/x.json").string());
  EXPECT_EQ(Read(spool("interrupted/x.json")), R"({"name": "x"})");
  EXPECT_EQ(nlohmann::json::parse(Read(spool("interrupted/x.result.json")))["run"], 1);
  EXPECT_TRUE(fs::exists(spool("running/x.json")));
}

// A daemon that died mid-job left it in running/: the next start moves it to interrupted/
// (never re-runs or fails it: the painting may already have had its light, and whether to
// resume is a person's decision) and journals that.  The controller is unreachable here,
// which must not stop the recovery.
TEST_F(SpoolTest, RestartMovesAJobLeftInRunningToInterrupted) {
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
  EXPECT_FALSE(fs::exists(dir_ / "spool/failed/night.json"));
  ASSERT_TRUE(fs::exists(dir_ / "spool/interrupted/night.json"));
  std::ifstream r(dir_ / "spool/interrupted/night.result.json");
  const auto j = nlohmann::json::parse(r);
  EXPECT_EQ(j["error"]["message"], "interrupted");
  auto journal = ReadJournal(dir_ / "spool/journal.jsonl");
  ASSERT_TRUE(journal.ok());
  bool journaled = false;
  for (const auto& e : journal->entries) {
    journaled |= e["event"] == "interrupted" && e.value("job_file", "") == "night.json";
  }
  EXPECT_TRUE(journaled);
}

}  // namespace
}  // namespace impasto::daemon

namespace impasto::daemon {
namespace {

// A claimed job the booth could not start (the controller latched before the first lamp)
// goes back to incoming/ byte for byte, and never over a job of the same file name.
TEST(SpoolUnclaim, PutsTheJobBackUntouchedAndNeverOverwrites) {
  const fs::path root = fs::temp_directory_path() / ("impasto_unclaim_" + std::to_string(getpid()));
  fs::remove_all(root);
  auto spool = Spool::Open(root);
  ASSERT_TRUE(spool.ok());
  const std::string text = R"({"name": "back"})";
  std::ofstream(root / "incoming" / "back.json") << text;
  auto job = spool->ClaimNext();
  ASSERT_TRUE(job.ok() && job->has_value());
  ASSERT_TRUE(spool->Unclaim(**job).ok());
  std::ifstream in(root / "incoming" / "back.json");
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), text);
  EXPECT_TRUE(spool->Running().empty());
  job = spool->ClaimNext();
  ASSERT_TRUE(job.ok() && job->has_value());
  std::ofstream(root / "incoming" / "back.json") << R"({"name": "newer"})";
  EXPECT_FALSE(spool->Unclaim(**job).ok());
  EXPECT_TRUE(fs::exists(root / "running" / "back.json"));
  fs::remove_all(root);
}

}  // namespace
}  // namespace impasto::daemon
