// Where the project's data lives at run time.
#pragma once

#include <filesystem>
#include <optional>

namespace impasto {

// calibration/data of this source tree.  Looked up in order: $IMPASTO_DATA_DIR; the
// installed layout next to the executable (<exe>/../share/impasto/data); the source tree the
// build came from (<exe>/../../calibration/data for build/bin, or the compile-time source dir).
std::filesystem::path CalibrationDataDir();

// ../shared/data next to the source tree (test data nobody on the project made), or
// $IMPASTO_SHARED_DATA.  nullopt when absent: tests and benchmarks then skip with a message.
std::optional<std::filesystem::path> SharedDataDir();

// The source tree root ($IMPASTO_SOURCE_DIR, else the compile-time value).
std::filesystem::path SourceDir();

}  // namespace impasto
