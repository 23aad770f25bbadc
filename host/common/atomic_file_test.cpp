#include "common/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <sstream>

namespace impasto {
namespace {
namespace fs = std::filesystem;

std::string Read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int EntriesIn(const fs::path& dir) {
  int n = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

fs::path TempDir() {
  fs::path d = fs::temp_directory_path() / ("impasto_atomic_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(AtomicFile, WritesWholeFileAndLeavesNoTemporary) {
  const fs::path dir = TempDir();
  const fs::path target = dir / "out.txt";
  ASSERT_TRUE(WriteFileAtomically(target, "hello").ok());
  std::ifstream in(target);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "hello");
  int entries = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, UncommittedOutputLeavesTargetUntouched) {
  const fs::path dir = TempDir();
  const fs::path target = dir / "keep.txt";
  ASSERT_TRUE(WriteFileAtomically(target, "old").ok());
  {
    AtomicOutput out(target);
    std::ofstream(out.temp_path()) << "half-written";
    EXPECT_EQ(out.temp_path().extension(), ".txt");
  }  // never committed: destructor removes the temporary
  std::ifstream in(target);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "old");
  int entries = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(dir)) ++entries;
  EXPECT_EQ(entries, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, MissingDirectoryIsAnErrorNamingThePath) {
  auto st = WriteFileAtomically("/nonexistent-dir-impasto/x.txt", "x");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().ToString().find("nonexistent-dir-impasto"), std::string::npos);
}

TEST(AtomicFile, FsyncDirOnAMissingDirectoryIsAnErrorNamingIt) {
  const fs::path missing = TempDir() / "no-such-dir";
  auto st = FsyncDir(missing);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(st.error().where, missing.string());
  EXPECT_TRUE(FsyncDir(TempDir()).ok());
  // A file is not a directory: refused rather than silently fsync'd as one.
  ASSERT_TRUE(WriteFileAtomically(TempDir() / "f.txt", "x").ok());
  EXPECT_FALSE(FsyncDir(TempDir() / "f.txt").ok());
  fs::remove_all(TempDir());
}

TEST(AtomicFile, NewFileNeverReplacesAnExistingOne) {
  const fs::path dir = TempDir();
  const fs::path target = dir / "result.json";
  ASSERT_TRUE(WriteNewFileAtomically(target, "first").ok());
  auto again = WriteNewFileAtomically(target, "second");
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().where, target.string());
  EXPECT_NE(again.error().message.find("already exists"), std::string::npos);
  EXPECT_EQ(Read(target), "first");
  EXPECT_EQ(EntriesIn(dir), 1);  // the refused temporary was removed
  ASSERT_TRUE(WriteFileAtomically(target, "replaced").ok());  // the replacing writer still does
  EXPECT_EQ(Read(target), "replaced");
  fs::remove_all(dir);
}

TEST(AtomicFile, RenameNoReplaceMovesButNeverOverwrites) {
  const fs::path dir = TempDir();
  fs::create_directories(dir / "a");
  fs::create_directories(dir / "b");
  ASSERT_TRUE(WriteFileAtomically(dir / "a/job.json", "job").ok());
  ASSERT_TRUE(WriteFileAtomically(dir / "b/other.json", "other").ok());
  ASSERT_TRUE(RenameNoReplace(dir / "a/job.json", dir / "b/job.json").ok());
  EXPECT_FALSE(fs::exists(dir / "a/job.json"));
  EXPECT_EQ(Read(dir / "b/job.json"), "job");

  ASSERT_TRUE(WriteFileAtomically(dir / "a/job.json", "newer").ok());
  auto clash = RenameNoReplace(dir / "a/job.json", dir / "b/job.json");
  ASSERT_FALSE(clash.ok());
  EXPECT_EQ(clash.error().where, (dir / "b/job.json").string());
  EXPECT_EQ(Read(dir / "a/job.json"), "newer");  // both left as they were
  EXPECT_EQ(Read(dir / "b/job.json"), "job");

  auto missing = RenameNoReplace(dir / "a/none.json", dir / "b/none.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(missing.error().where, (dir / "a/none.json").string());
  fs::remove_all(dir);
}

TEST(AtomicFile, CommittedOutputReplacesTheTarget) {
  const fs::path dir = TempDir();
  const fs::path target = dir / "img.png";
  ASSERT_TRUE(WriteFileAtomically(target, "old").ok());
  {
    AtomicOutput out(target);
    std::ofstream(out.temp_path()) << "new";
    ASSERT_TRUE(out.Commit().ok());
  }
  EXPECT_EQ(Read(target), "new");
  EXPECT_EQ(EntriesIn(dir), 1);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace impasto

namespace impasto {
namespace {

// Only our own temporaries whose writer is gone: a live PID's, the real file and other
// dot-files stay.
TEST(AtomicFile, AbandonedTemporariesAreRemovedAndLiveOnesKept) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("impasto_sweep_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const pid_t child = fork();
  if (child == 0) _exit(0);
  waitpid(child, nullptr, 0);  // its PID is now no process
  const std::string dead = std::to_string(child), live = std::to_string(::getpid());
  for (const std::string& name : {".painting.tmp" + dead + "_123.exr", ".01_TOP.tmp" + dead + "_9.tif",
                                  ".painting.tmp" + live + "_5.exr", std::string("painting.exr"),
                                  std::string(".hidden"), std::string(".x.tmp12ab_3.exr"),
                                  ".x.tmp" + dead + "_.exr"}) {
    std::ofstream(dir / name) << "x";
  }
  auto removed = RemoveAbandonedTemporaries(dir);
  ASSERT_TRUE(removed.ok()) << removed.error().ToString();
  EXPECT_EQ(*removed, 2);
  EXPECT_FALSE(std::filesystem::exists(dir / (".painting.tmp" + dead + "_123.exr")));
  EXPECT_FALSE(std::filesystem::exists(dir / (".01_TOP.tmp" + dead + "_9.tif")));
  for (const std::string& kept : {".painting.tmp" + live + "_5.exr", std::string("painting.exr"),
                                  std::string(".hidden"), std::string(".x.tmp12ab_3.exr"),
                                  ".x.tmp" + dead + "_.exr"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / kept)) << kept;
  }
  EXPECT_EQ(*RemoveAbandonedTemporaries(dir / "missing"), 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace impasto
