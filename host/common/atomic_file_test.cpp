#include "common/atomic_file.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace impasto {
namespace {
namespace fs = std::filesystem;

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

}  // namespace
}  // namespace impasto
