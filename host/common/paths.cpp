#include "common/paths.h"

#include <cstdlib>
#include <system_error>

namespace impasto {
namespace fs = std::filesystem;

namespace {

std::optional<fs::path> EnvPath(const char* name) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return std::nullopt;
  return fs::path(v);
}

fs::path ExecutableDir() {
  std::error_code ec;
  fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : exe.parent_path();
}

}  // namespace

fs::path SourceDir() {
  if (auto env = EnvPath("IMPASTO_SOURCE_DIR")) return *env;
#ifdef IMPASTO_SOURCE_DIR
  return fs::path(IMPASTO_SOURCE_DIR);
#else
  return ExecutableDir() / ".." / "..";
#endif
}

fs::path CalibrationDataDir() {
  if (auto env = EnvPath("IMPASTO_DATA_DIR")) return *env;
  std::error_code ec;
  const fs::path exe_dir = ExecutableDir();
  for (const fs::path& candidate :
       {exe_dir / ".." / "share" / "impasto" / "data", exe_dir / ".." / ".." / "calibration" / "data",
        SourceDir() / "calibration" / "data"}) {
    if (fs::is_directory(candidate, ec)) return fs::weakly_canonical(candidate, ec);
  }
  return SourceDir() / "calibration" / "data";
}

std::optional<fs::path> SharedDataDir() {
  std::error_code ec;
  if (auto env = EnvPath("IMPASTO_SHARED_DATA")) {
    if (fs::is_directory(*env, ec)) return *env;
    return std::nullopt;
  }
  const fs::path candidate = SourceDir() / ".." / "shared" / "data";
  if (fs::is_directory(candidate, ec)) return fs::weakly_canonical(candidate, ec);
  return std::nullopt;
}

}  // namespace impasto
