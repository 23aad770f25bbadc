// Helpers shared by the parser fuzzers: a checked assertion that names what broke before it
// traps (so a crash report says which invariant), a private scratch directory for parsers
// that read files, and the check that an error says where it is.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "common/result.h"

#define FUZZ_CHECK(cond, what)                                                   \
  do {                                                                           \
    if (!(cond)) {                                                               \
      std::fprintf(stderr, "fuzz: invariant failed: %s (%s)\n", #cond,           \
                   std::string(what).c_str());                                   \
      __builtin_trap();                                                          \
    }                                                                            \
  } while (0)

namespace impasto::fuzz {

// One directory per process (libFuzzer's -jobs/-fork run several), removed when the run ends
// normally (libFuzzer exits through exit()); a crash leaves it, with the inputs of the crash.
// Not removed per input: that would cost more than the parse.
inline char g_scratch_dir[4096];
inline void RemoveScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(g_scratch_dir, ec);
}
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(base != nullptr ? base : "/tmp") /
                              ("impasto-fuzz-" + std::to_string(::getpid()));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    // A copy the exit handler can still read after this static is destroyed.
    std::snprintf(g_scratch_dir, sizeof g_scratch_dir, "%s", d.c_str());
    std::atexit(RemoveScratchDir);
    return d;
  }();
  return dir;
}

// A fresh, empty sub-directory of the scratch directory.
inline std::filesystem::path FreshDir(const std::string& name) {
  const std::filesystem::path d = ScratchDir() / name;
  std::error_code ec;
  std::filesystem::remove_all(d, ec);
  std::filesystem::create_directories(d);
  return d;
}

inline void WriteBytes(const std::filesystem::path& p, std::string_view bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  FUZZ_CHECK(f.good(), "cannot write " + p.string());
}

// A refused input must say what is wrong and where: a non-empty message, and `where`
// containing `expected` (the file or field the API promises to name).
inline void CheckErrorNames(const Error& e, std::string_view expected) {
  FUZZ_CHECK(!e.message.empty(), e.ToString());
  FUZZ_CHECK(e.where.find(expected) != std::string::npos,
             "error does not name " + std::string(expected) + ": " + e.ToString());
}

// Splits the input at the first occurrence of `sep` (the remainder starts after it).
inline std::pair<std::string_view, std::string_view> SplitAt(std::string_view s,
                                                             std::string_view sep) {
  const size_t at = s.find(sep);
  if (at == std::string_view::npos) return {s, {}};
  return {s.substr(0, at), s.substr(at + sep.size())};
}

}  // namespace impasto::fuzz
