// Digital lines the booth drives or reads (lamp-enable relay, door interlock, e-stop sense).
//
// An interface because there are two real implementations: libgpiod character-device lines
// on the booth computer, and in-memory fakes for tests and the simulator.  gpiod types never
// leave gpiod_lines.cpp (STYLE.md rule 4).
#pragma once

#include <memory>
#include <mutex>
#include <string>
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

  // The level now, and every value passed to Set() since construction.
  bool level() const;
  std::vector<bool> writes() const;
  // The next Set() fails with `error` (and does not change the level), once.
  void FailNextWrite(Error error);

 private:
  std::string label_;
  mutable std::mutex mu_;
  bool level_;
  std::vector<bool> writes_;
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

}  // namespace impasto::io
