// Outputs are written atomically: to a temporary file in the same directory, then renamed
// over the target, so a crash or a full disk never leaves a half-written file under the real
// name (the brief: "nothing is lost").
//
// Durability: a rename(2) or a new directory entry is only on disk once the directory holding
// it has been fsync'd; without that a power cut can undo a rename that had already returned
// (measured: a claimed job reappeared in incoming/ and would have been dosed twice).  Every
// helper here that renames or creates fsyncs the file first and its directory (both
// directories, for a move) afterwards, and returns only then.
#pragma once

#include <filesystem>
#include <string_view>

#include "common/result.h"

namespace impasto {

// Writes `bytes` to `path` atomically: a temporary beside it, fsync, rename over `path`,
// fsync of the directory.
Status WriteFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// As WriteFileAtomically, but never replaces: when `path` already exists (checked atomically
// by the rename itself) nothing is changed and the error (kInvalidArgument, "already exists")
// names `path`.
Status WriteNewFileAtomically(const std::filesystem::path& path, std::string_view bytes);

// fsync(2) of a directory, so that the renames and new entries in it survive a power cut.
// An error (kIo; kNotFound when it is missing) names `dir`.
Status FsyncDir(const std::filesystem::path& dir);

// Moves the file `from` to `to` (same filesystem) without ever replacing `to`, then fsyncs
// the directory of `to` and that of `from`.  Errors name the path concerned: kNotFound
// (`from` is missing), kInvalidArgument ("already exists": `to`), kIo otherwise.  If the move
// succeeded but an fsync failed, the file is at `to` and the error is kIo.
Status RenameNoReplace(const std::filesystem::path& from, const std::filesystem::path& to);

// Removes the temporaries (".NAME.tmpPID_TAG.EXT", as every writer here names them) that a
// process killed mid-write left in `dir` (not recursive): only those whose PID is no live
// process, so a writer at work is never disturbed.  Returns how many were removed.
Result<int> RemoveAbandonedTemporaries(const std::filesystem::path& dir);

// For writers that need a file name (OpenImageIO): hands out a temporary path beside the
// target; Commit() fsyncs it, renames it into place and fsyncs the directory; the destructor
// removes it if never committed.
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
