// Fake GPIO lines: in memory (unit tests) and file-backed ("fake:DIR", tests that drive a
// daemon process from outside it).  The file format is in gpio_lines.h.
#include <fcntl.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <utility>

#include "io/gpio_lines.h"

namespace impasto::io {

int64_t MonotonicUs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000 + ts.tv_nsec / 1000;
}

FakeOutputLine::FakeOutputLine(std::string label, bool initial_high)
    : label_(std::move(label)), level_(initial_high) {}

Status FakeOutputLine::Set(bool high) {
  std::lock_guard<std::mutex> lock(mu_);
  if (fail_next_) {
    fail_next_ = false;
    Error error = std::move(next_error_);
    if (error.where.empty()) error.where = label_;
    return error;
  }
  level_ = high;
  writes_.push_back(high);
  write_times_us_.push_back(MonotonicUs());
  return OkStatus();
}

bool FakeOutputLine::level() const {
  std::lock_guard<std::mutex> lock(mu_);
  return level_;
}

std::vector<bool> FakeOutputLine::writes() const {
  std::lock_guard<std::mutex> lock(mu_);
  return writes_;
}

std::vector<int64_t> FakeOutputLine::write_times_us() const {
  std::lock_guard<std::mutex> lock(mu_);
  return write_times_us_;
}

void FakeOutputLine::FailNextWrite(Error error) {
  std::lock_guard<std::mutex> lock(mu_);
  fail_next_ = true;
  next_error_ = std::move(error);
}

FakeInputLine::FakeInputLine(std::string label, bool initial_high)
    : label_(std::move(label)), level_(initial_high) {}

Result<bool> FakeInputLine::Get() {
  std::lock_guard<std::mutex> lock(mu_);
  ++reads_;
  return level_;
}

void FakeInputLine::SetLevel(bool high) {
  std::lock_guard<std::mutex> lock(mu_);
  level_ = high;
}

int FakeInputLine::reads() const {
  std::lock_guard<std::mutex> lock(mu_);
  return reads_;
}

namespace {

std::string FileLineName(const std::filesystem::path& dir, unsigned offset) {
  return "fake GPIO line " + (dir / std::to_string(offset)).string();
}

// "0" or "1", optionally followed by a newline; anything else is a test's mistake, named.
Result<bool> ReadLevelFile(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    return MakeError(ErrorCode::kNotFound, "cannot read the fake line's level file", file.string());
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  if (text == "0" || text == "0\n") return false;
  if (text == "1" || text == "1\n") return true;
  return MakeError(ErrorCode::kParse,
                   "a fake line's level file must hold \"0\" or \"1\" (write it with "
                   "rename(2)), not \"" + text.substr(0, 16) + "\"",
                   file.string());
}

Status WriteLevelFile(const std::filesystem::path& dir, unsigned offset, bool high) {
  const std::filesystem::path file = dir / std::to_string(offset);
  const std::filesystem::path tmp = dir / ("." + std::to_string(offset) + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << (high ? "1\n" : "0\n");
    if (!out) {
      return MakeError(ErrorCode::kIo, "cannot write the fake line's level file", tmp.string());
    }
  }
  if (std::rename(tmp.c_str(), file.c_str()) != 0) {
    return MakeError(ErrorCode::kIo, std::string("cannot rename the fake line's level file: ") +
                                         std::strerror(errno), file.string());
  }
  const std::filesystem::path log = dir / (std::to_string(offset) + ".log");
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return MakeError(ErrorCode::kIo,
                     std::string("cannot open the fake line's log: ") + std::strerror(errno),
                     log.string());
  }
  const std::string line = std::to_string(MonotonicUs()) + (high ? " 1\n" : " 0\n");
  const ssize_t n = ::write(fd, line.data(), line.size());
  ::close(fd);
  if (n != static_cast<ssize_t>(line.size())) {
    return MakeError(ErrorCode::kIo, "cannot append to the fake line's log", log.string());
  }
  return OkStatus();
}

class FileInputLine final : public InputLine {
 public:
  FileInputLine(std::filesystem::path dir, unsigned offset)
      : file_(dir / std::to_string(offset)), name_(FileLineName(dir, offset)) {}
  Result<bool> Get() override { return ReadLevelFile(file_); }
  std::string Describe() const override { return name_; }

 private:
  std::filesystem::path file_;
  std::string name_;
};

class FileOutputLine final : public OutputLine {
 public:
  FileOutputLine(std::filesystem::path dir, unsigned offset)
      : dir_(std::move(dir)), offset_(offset), name_(FileLineName(dir_, offset)) {}
  Status Set(bool high) override { return WriteLevelFile(dir_, offset_, high); }
  std::string Describe() const override { return name_; }

 private:
  std::filesystem::path dir_;
  unsigned offset_;
  std::string name_;
};

}  // namespace

Result<std::unique_ptr<InputLine>> OpenFileInput(const std::filesystem::path& dir,
                                                 unsigned offset) {
  IMPASTO_RETURN_IF_ERROR(ReadLevelFile(dir / std::to_string(offset)));
  return std::unique_ptr<InputLine>(new FileInputLine(dir, offset));
}

Result<std::unique_ptr<OutputLine>> OpenFileOutput(const std::filesystem::path& dir,
                                                   unsigned offset, bool initial_high) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return MakeError(ErrorCode::kNotFound, "the fake GPIO chip's folder does not exist",
                     dir.string());
  }
  IMPASTO_RETURN_IF_ERROR(WriteLevelFile(dir, offset, initial_high));
  return std::unique_ptr<OutputLine>(new FileOutputLine(dir, offset));
}

namespace {

bool IsFakeChip(const std::string& chip) { return chip.rfind(kFakeChipPrefix, 0) == 0; }
std::filesystem::path FakeChipDir(const std::string& chip) {
  return chip.substr(kFakeChipPrefix.size());
}

}  // namespace

Result<std::unique_ptr<InputLine>> OpenInputLine(const std::string& chip, unsigned offset) {
  if (IsFakeChip(chip)) return OpenFileInput(FakeChipDir(chip), offset);
  return OpenGpiodInput(chip, offset);
}

Result<std::unique_ptr<OutputLine>> OpenOutputLine(const std::string& chip, unsigned offset,
                                                   bool initial_high) {
  if (IsFakeChip(chip)) return OpenFileOutput(FakeChipDir(chip), offset, initial_high);
  return OpenGpiodOutput(chip, offset, initial_high);
}

}  // namespace impasto::io
