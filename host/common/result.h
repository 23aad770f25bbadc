// Result<T>: a value or an Error that says what went wrong and where.
//
// Used for every failure a person can act on (I/O, bad input, device, protocol).  Bugs are
// assertions, not Errors.  Modelled on std::expected (C++23), which GCC 12 lacks.
#pragma once

#include <cassert>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>

namespace impasto {

enum class ErrorCode {
  kInvalidArgument,  // a caller or user passed something that cannot be right
  kNotFound,         // a file, field, frame or name that is not there
  kIo,               // the OS refused a read or write
  kParse,            // a file is there but its content is malformed
  kOutOfRange,       // a value outside what the physics or the format allows
  kUnsupported,      // a valid request this build or format version cannot serve
  kNumerical,        // a computation that cannot give a trustworthy answer
  kDevice,           // hardware said no
  kProtocol,         // the wire said something unexpected
  kTimeout,
  kInternal,
};

const char* ErrorCodeName(ErrorCode code);

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;  // what is wrong, in words a user can act on
  std::string where;    // file[:line], field, frame or device it concerns ("" if none)

  // "where: message" (or just the message).
  std::string ToString() const;
};

inline Error MakeError(ErrorCode code, std::string message, std::string where = {}) {
  return Error{code, std::move(message), std::move(where)};
}

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}        // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}    // NOLINT: implicit by design

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const { assert(!ok()); return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

template <>
class [[nodiscard]] Result<void> {
 public:
  Result() = default;
  Result(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit by design

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { assert(!ok_); return error_; }

 private:
  Error error_;
  bool ok_ = true;
};

using Status = Result<void>;

inline Status OkStatus() { return {}; }

}  // namespace impasto

// Propagate an error from an expression returning Result<T>/Status.
#define IMPASTO_RETURN_IF_ERROR(expr)              \
  do {                                             \
    auto impasto_status_ = (expr);                 \
    if (!impasto_status_.ok()) return impasto_status_.error(); \
  } while (0)

#define IMPASTO_CONCAT_INNER_(a, b) a##b
#define IMPASTO_CONCAT_(a, b) IMPASTO_CONCAT_INNER_(a, b)
// IMPASTO_ASSIGN_OR_RETURN(auto x, Foo()); — binds the value or returns the error.
#define IMPASTO_ASSIGN_OR_RETURN(lhs, expr) \
  IMPASTO_ASSIGN_OR_RETURN_IMPL_(IMPASTO_CONCAT_(impasto_result_, __LINE__), lhs, expr)
#define IMPASTO_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                                    \
  if (!tmp.ok()) return tmp.error();                    \
  lhs = std::move(tmp).value()
