// The order of the durable steps in atomic_file.cpp, read from the calls themselves
// (syscall_trace.c interposes fsync, rename, renameat2, link and unlink in this program):
//   a file's data is fsync'd before the rename that publishes it, and its directory after;
//   a move fsyncs the new directory, then the old;
//   the link(2) fallback undoes itself when it cannot remove the old name.
// Each rule is what survives a power cut (atomic_file.h); none can be seen in the files
// afterwards, so a wrong order would pass every other test.
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/atomic_file.h"
#include "common/syscall_trace.h"

namespace impasto {
namespace {
namespace fs = std::filesystem;

struct Call {
  std::string call, a, b;
};

std::vector<Call> Trace() {
  std::vector<Call> out;
  for (int i = 0; i < impasto_trace_count(); ++i) {
    const impasto_trace_entry* e = impasto_trace_at(i);
    out.push_back({e->call, e->a, e->b});
  }
  return out;
}

// Index of the first call matching, or -1.
int Find(const std::vector<Call>& t, const std::string& call, const std::string& a,
         const std::string& b = "", int from = 0) {
  for (int i = from; i < static_cast<int>(t.size()); ++i) {
    if (t[i].call == call && t[i].a == a && (b.empty() || t[i].b == b)) return i;
  }
  return -1;
}

std::string Dump(const std::vector<Call>& t) {
  std::string s;
  for (const Call& c : t) s += "  " + c.call + " " + c.a + (c.b.empty() ? "" : " -> " + c.b) + "\n";
  return s;
}

class Durability : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/impasto_durable_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = fs::canonical(tmpl);
    impasto_trace_reset();
  }
  void TearDown() override {
    impasto_trace_reset();
    fs::remove_all(dir_);
  }
  // The one rename-like call that published `target`: its source (the temporary).
  std::string PublishedFrom(const std::vector<Call>& t, const fs::path& target, int* at) {
    for (int i = 0; i < static_cast<int>(t.size()); ++i) {
      if ((t[i].call == "rename" || t[i].call == "renameat2" || t[i].call == "link") &&
          t[i].b == target.string()) {
        *at = i;
        return t[i].a;
      }
    }
    *at = -1;
    return "";
  }
  void ExpectFlushThenPublishThenDir(const fs::path& target) {
    const std::vector<Call> t = Trace();
    int published = -1;
    const std::string temp = PublishedFrom(t, target, &published);
    ASSERT_GE(published, 0) << "no rename onto " << target << "\n" << Dump(t);
    const int data = Find(t, "fsync", temp);
    EXPECT_GE(data, 0) << "the temporary's data was never fsync'd\n" << Dump(t);
    EXPECT_LT(data, published) << "fsync of the data must come before the rename\n" << Dump(t);
    EXPECT_GE(Find(t, "fsync", dir_.string(), "", published + 1), 0)
        << "the directory must be fsync'd after the rename\n" << Dump(t);
  }
  fs::path dir_;
};

TEST_F(Durability, WriteFileFlushesDataBeforeTheRenameAndTheDirectoryAfter) {
  ASSERT_TRUE(WriteFileAtomically(dir_ / "a.json", "{}").ok());
  ExpectFlushThenPublishThenDir(dir_ / "a.json");
}

TEST_F(Durability, WriteNewFileFlushesDataBeforeTheRenameAndTheDirectoryAfter) {
  ASSERT_TRUE(WriteNewFileAtomically(dir_ / "r.json", "{}").ok());
  ExpectFlushThenPublishThenDir(dir_ / "r.json");
}

TEST_F(Durability, AtomicOutputFlushesBeforeTheRenameAndTheDirectoryAfter) {
  AtomicOutput out(dir_ / "painting.exr");
  std::ofstream(out.temp_path()) << "pixels";
  ASSERT_TRUE(out.Commit().ok());
  ExpectFlushThenPublishThenDir(dir_ / "painting.exr");
}

TEST_F(Durability, MoveFlushesTheNewDirectoryThenTheOld) {
  fs::create_directories(dir_ / "incoming");
  fs::create_directories(dir_ / "running");
  std::ofstream(dir_ / "incoming" / "j.json") << "{}";
  impasto_trace_reset();
  ASSERT_TRUE(RenameNoReplace(dir_ / "incoming" / "j.json", dir_ / "running" / "j.json").ok());
  const std::vector<Call> t = Trace();
  const int moved = Find(t, "renameat2", (dir_ / "incoming" / "j.json").string());
  ASSERT_GE(moved, 0) << Dump(t);
  const int to_dir = Find(t, "fsync", (dir_ / "running").string(), "", moved + 1);
  const int from_dir = Find(t, "fsync", (dir_ / "incoming").string(), "", moved + 1);
  EXPECT_GE(to_dir, 0) << Dump(t);
  EXPECT_GT(from_dir, to_dir) << "the new name must reach the disk first\n" << Dump(t);
}

// Without RENAME_NOREPLACE the move is link + unlink; when the unlink of the old name fails
// the new name is removed again, so the job is never in two folders at once.
TEST_F(Durability, LinkFallbackUndoesTheNewNameWhenTheOldCannotBeRemoved) {
  std::ofstream(dir_ / "from.json") << "{}";
  impasto_trace_reset();
  impasto_trace_renameat2_einval(1);
  impasto_trace_fail_unlink((dir_ / "from.json").c_str());
  const Status s = RenameNoReplace(dir_ / "from.json", dir_ / "to.json");
  impasto_trace_renameat2_einval(0);
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(fs::exists(dir_ / "from.json"));
  EXPECT_FALSE(fs::exists(dir_ / "to.json")) << "the file is under both names\n" << Dump(Trace());
}

TEST_F(Durability, LinkFallbackStillNeverReplaces) {
  std::ofstream(dir_ / "from.json") << "new";
  std::ofstream(dir_ / "to.json") << "old";
  impasto_trace_renameat2_einval(1);
  const Status s = RenameNoReplace(dir_ / "from.json", dir_ / "to.json");
  impasto_trace_renameat2_einval(0);
  EXPECT_FALSE(s.ok());
  std::ifstream in(dir_ / "to.json");
  std::string text;
  in >> text;
  EXPECT_EQ(text, "old");
}

}  // namespace
}  // namespace impasto
