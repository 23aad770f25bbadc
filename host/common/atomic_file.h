// Outputs are written atomically: to a temporary file in the same directory, then renamed
// over the target, so a crash or a full disk never leaves a half-written file under the real
// name (the brief: "nothing is lost").
#pragma once

#include <filesystem>
#include <string_view>

#include "common/result.h"

namespace impasto {

// Writes `bytes` to `path` atomically (fsync, then rename).
Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// For writers that need a file name (OpenImageIO): hands out a temporary path beside the
// target; Commit() renames it into place; the destructor removes it if never committed.
class AtomicOutput {
 public:
  explicit AtomicOutput(std::filesystem::path target);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  // Where to write.  Keeps the target's extension so format-by-extension writers still work.
  const std::filesystem::path& temp_path() const { return temp_; }
  const std::filesystem::path& target() const { return target_; }
  Status Commit();

 private:
  std::filesystem::path target_;
  std::filesystem::path temp_;
  bool committed_ = false;
};

}  // namespace impasto
