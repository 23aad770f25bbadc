// libgpiod 1.6 (C API) backend for OutputLine/InputLine.
//
// Each line object owns its chip handle: libgpiod 1.6 ties a line's lifetime to its chip, and
// the booth opens a handful of lines once at start-up, so one chip handle per line is cheap
// and keeps ownership trivial.
#include <cerrno>
#include <cstring>
#include <string>

#include "io/gpio_lines.h"

#if IMPASTO_WITH_GPIOD
#include <gpiod.h>
#endif

namespace impasto::io {
namespace {

std::string Where(const std::string& chip, unsigned offset) {
  return "GPIO chip '" + chip + "' line " + std::to_string(offset);
}

}  // namespace

#if IMPASTO_WITH_GPIOD

namespace {

constexpr const char* kConsumer = "impasto";

ErrorCode CodeForErrno(int err) {
  switch (err) {
    case ENOENT:
    case ENODEV:
      return ErrorCode::kNotFound;
    case EINVAL:
      return ErrorCode::kInvalidArgument;
    default:
      return ErrorCode::kDevice;
  }
}

// Owns a chip and one requested line; releases both in reverse order.
class GpiodHandle {
 public:
  GpiodHandle(gpiod_chip* chip, gpiod_line* line) : chip_(chip), line_(line) {}
  GpiodHandle(const GpiodHandle&) = delete;
  GpiodHandle& operator=(const GpiodHandle&) = delete;
  ~GpiodHandle() {
    if (line_ != nullptr) gpiod_line_release(line_);
    if (chip_ != nullptr) gpiod_chip_close(chip_);
  }
  gpiod_line* line() const { return line_; }

 private:
  gpiod_chip* chip_;
  gpiod_line* line_;
};

// Opens the chip and looks up the line; the caller requests it.  On failure the chip is
// closed here, so nothing leaks.
Result<std::pair<gpiod_chip*, gpiod_line*>> OpenLine(const std::string& chip, unsigned offset) {
  gpiod_chip* handle = gpiod_chip_open_lookup(chip.c_str());
  if (handle == nullptr) {
    const int err = errno;
    return MakeError(CodeForErrno(err),
                     "cannot open GPIO chip '" + chip + "': " + std::strerror(err) +
                         " (is the chip name, path or label right, and is /dev/gpiochip* readable?)",
                     Where(chip, offset));
  }
  gpiod_line* line = gpiod_chip_get_line(handle, offset);
  if (line == nullptr) {
    const int err = errno;
    const unsigned count = gpiod_chip_num_lines(handle);
    gpiod_chip_close(handle);
    return MakeError(CodeForErrno(err),
                     "GPIO chip '" + chip + "' has no line " + std::to_string(offset) + " (it has " +
                         std::to_string(count) + " lines): " + std::strerror(err),
                     Where(chip, offset));
  }
  return std::make_pair(handle, line);
}

class GpiodOutputLine final : public OutputLine {
 public:
  GpiodOutputLine(gpiod_chip* chip, gpiod_line* line, std::string where)
      : handle_(chip, line), where_(std::move(where)) {}
  Status Set(bool high) override {
    if (gpiod_line_set_value(handle_.line(), high ? 1 : 0) != 0) {
      const int err = errno;
      return MakeError(ErrorCode::kDevice,
                       std::string("cannot set GPIO line ") + (high ? "high" : "low") + ": " +
                           std::strerror(err),
                       where_);
    }
    return OkStatus();
  }
  std::string Describe() const override { return where_; }

 private:
  GpiodHandle handle_;
  std::string where_;
};

class GpiodInputLine final : public InputLine {
 public:
  GpiodInputLine(gpiod_chip* chip, gpiod_line* line, std::string where)
      : handle_(chip, line), where_(std::move(where)) {}
  Result<bool> Get() override {
    const int value = gpiod_line_get_value(handle_.line());
    if (value < 0) {
      const int err = errno;
      return MakeError(ErrorCode::kDevice,
                       std::string("cannot read GPIO line: ") + std::strerror(err), where_);
    }
    return value != 0;
  }
  std::string Describe() const override { return where_; }

 private:
  GpiodHandle handle_;
  std::string where_;
};

}  // namespace

bool GpiodBuilt() { return true; }

Result<std::unique_ptr<OutputLine>> OpenGpiodOutput(const std::string& chip, unsigned offset,
                                                    bool initial_high) {
  IMPASTO_ASSIGN_OR_RETURN(auto opened, OpenLine(chip, offset));
  if (gpiod_line_request_output(opened.second, kConsumer, initial_high ? 1 : 0) != 0) {
    const int err = errno;
    gpiod_chip_close(opened.first);
    return MakeError(CodeForErrno(err) == ErrorCode::kNotFound ? ErrorCode::kDevice
                                                               : CodeForErrno(err),
                     "cannot request GPIO line as output (is it used by another consumer?): " +
                         std::string(std::strerror(err)),
                     Where(chip, offset));
  }
  return std::unique_ptr<OutputLine>(
      new GpiodOutputLine(opened.first, opened.second, Where(chip, offset)));
}

Result<std::unique_ptr<InputLine>> OpenGpiodInput(const std::string& chip, unsigned offset) {
  IMPASTO_ASSIGN_OR_RETURN(auto opened, OpenLine(chip, offset));
  if (gpiod_line_request_input(opened.second, kConsumer) != 0) {
    const int err = errno;
    gpiod_chip_close(opened.first);
    return MakeError(ErrorCode::kDevice,
                     "cannot request GPIO line as input (is it used by another consumer?): " +
                         std::string(std::strerror(err)),
                     Where(chip, offset));
  }
  return std::unique_ptr<InputLine>(
      new GpiodInputLine(opened.first, opened.second, Where(chip, offset)));
}

#else  // !IMPASTO_WITH_GPIOD

bool GpiodBuilt() { return false; }

Result<std::unique_ptr<OutputLine>> OpenGpiodOutput(const std::string& chip, unsigned offset,
                                                    bool /*initial_high*/) {
  return MakeError(ErrorCode::kUnsupported,
                   "this build has no libgpiod backend (configure with -DIMPASTO_WITH_GPIOD=ON)",
                   Where(chip, offset));
}

Result<std::unique_ptr<InputLine>> OpenGpiodInput(const std::string& chip, unsigned offset) {
  return MakeError(ErrorCode::kUnsupported,
                   "this build has no libgpiod backend (configure with -DIMPASTO_WITH_GPIOD=ON)",
                   Where(chip, offset));
}

#endif  // IMPASTO_WITH_GPIOD

}  // namespace impasto::io
