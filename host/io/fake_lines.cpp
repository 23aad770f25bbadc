// In-memory GPIO lines for tests and the simulated booth.
#include <utility>

#include "io/gpio_lines.h"

namespace impasto::io {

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

}  // namespace impasto::io
