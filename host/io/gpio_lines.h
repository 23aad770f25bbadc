// Digital lines the booth drives or reads (door switch, status light, camera trigger).
//
// An interface because there are real implementations beside each other: libgpiod
// character-device lines on the booth computer, in-memory fakes for unit tests, and file-backed
// fakes ("fake:DIR") that let a test drive a whole daemon process's lines from outside it.
// gpiod types never leave gpiod_lines.cpp (STYLE.md rule 4).  Levels here are electrical (high
// / low); what "active" means (door open, light on) is the caller's polarity.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"

namespace impasto::io {

class OutputLine {
 public:
  virtual ~OutputLine() = default;
  // Drives the line high (true) or low (false); an error when the kernel refuses.
  virtual Status Set(bool high) = 0;
  // "chip line offset" (or a fake's label), for error messages and logs.
  virtual std::string Describe() const = 0;
};

class InputLine {
 public:
  virtual ~InputLine() = default;
  virtual Result<bool> Get() = 0;
  virtual std::string Describe() const = 0;
};

// True when this build has the libgpiod backend (CMake option IMPASTO_WITH_GPIOD).
bool GpiodBuilt();

// Requests `offset` on `chip` (a name "gpiochip0", a path "/dev/gpiochip0", a label or a
// number, as gpiod_chip_open_lookup accepts) as an output with consumer "impasto", driven to
// `initial_high`.  The line is released when the object is destroyed.  Errors name the chip
// and the offset; kUnsupported when the build has no gpiod backend.
Result<std::unique_ptr<OutputLine>> OpenGpiodOutput(const std::string& chip, unsigned offset,
                                                    bool initial_high);
Result<std::unique_ptr<InputLine>> OpenGpiodInput(const std::string& chip, unsigned offset);

// In-memory output line that records every write, in order.  Thread-safe, so a test can
// inspect it while another thread drives it.
class FakeOutputLine final : public OutputLine {
 public:
  explicit FakeOutputLine(std::string label, bool initial_high = false);
  Status Set(bool high) override;
  std::string Describe() const override { return label_; }

  // The level now, and every value passed to Set() since construction, with the
  // MonotonicUs() time of each (lets a test measure a pulse's width).
  bool level() const;
  std::vector<bool> writes() const;
  std::vector<int64_t> write_times_us() const;
  // The next Set() fails with `error` (and does not change the level), once.
  void FailNextWrite(Error error);

 private:
  std::string label_;
  mutable std::mutex mu_;
  bool level_;
  std::vector<bool> writes_;
  std::vector<int64_t> write_times_us_;
  bool fail_next_ = false;
  Error next_error_;
};

// In-memory input line whose level a test sets.
class FakeInputLine final : public InputLine {
 public:
  explicit FakeInputLine(std::string label, bool initial_high = false);
  Result<bool> Get() override;
  std::string Describe() const override { return label_; }
  void SetLevel(bool high);
  // How many times Get() was called (lets a test prove a poller really reads the line).
  int reads() const;

 private:
  std::string label_;
  mutable std::mutex mu_;
  bool level_;
  int reads_ = 0;
};

// CLOCK_MONOTONIC in microseconds: the file lines' logs use it, so a test in another process
// on the same machine can compare their times with its own.
int64_t MonotonicUs();

// ---- File-backed fake lines, for tests that run the daemon as a process.
//
// A fake chip is a folder.  Line N is the file DIR/N holding the electrical level, "0" or "1"
// (a trailing newline is allowed).  An input reads that file on every Get(): a test sets the
// level by writing a temporary file in DIR and rename(2)-ing it onto DIR/N, so a reader never
// sees half a write.  An output rewrites DIR/N the same way on every Set() and appends
// "MONOTONIC_US LEVEL\n" to DIR/N.log (one write(2), O_APPEND), so a test can see a pulse or a
// blink that is over before it could poll the level.  The fakes are for tests only: no fsync.
inline constexpr std::string_view kFakeChipPrefix = "fake:";

// The input's file must exist when it is opened (a missing file is the fake's missing line);
// errors name the file.
Result<std::unique_ptr<InputLine>> OpenFileInput(const std::filesystem::path& dir, unsigned offset);
// Creates DIR/N (and its log) at `initial_high`; the folder must exist.
Result<std::unique_ptr<OutputLine>> OpenFileOutput(const std::filesystem::path& dir,
                                                   unsigned offset, bool initial_high);

// Either backend by the chip string: "fake:DIR" opens file lines in DIR, anything else a
// libgpiod chip (OpenGpiodInput/OpenGpiodOutput).
Result<std::unique_ptr<InputLine>> OpenInputLine(const std::string& chip, unsigned offset);
Result<std::unique_ptr<OutputLine>> OpenOutputLine(const std::string& chip, unsigned offset,
                                                   bool initial_high);

}  // namespace impasto::io
