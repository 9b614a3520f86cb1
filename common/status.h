// Error values for code that must not throw across its boundaries (the node daemon's core, backends).
// Modelled on libcamera's and absl's style: a failing call returns an Error that says what failed and
// where, and callers add context as the error travels up ("storage: writing /mnt/x.png: No space left").
#pragma once

#include <cassert>
#include <string>
#include <string_view>
#include <utility>
#include <variant>

namespace camrig {

enum class Errc {
  kInvalidArgument,  // bad config value, bad CLI flag, bad input file
  kNotFound,         // missing file, device, line or camera
  kIo,               // a system call failed
  kWrongState,       // a call the object's state machine refuses now
  kUnavailable,      // resource exists but cannot be used now (storage unmounted, bus absent)
  kParse,            // malformed file content
  kTimeout,
  kInternal,
  kAlreadyExists,  // a file that must never be replaced is already there
};

std::string_view ErrcName(Errc code);

class Error {
 public:
  Error(Errc code, std::string message) : code_(code), message_(std::move(message)) {}

  Errc code() const { return code_; }
  const std::string& message() const { return message_; }

  // Prefixes "what: " so an error reads from the outermost operation inward.
  Error&& WithContext(std::string_view what) && {
    message_ = std::string(what) + ": " + message_;
    return std::move(*this);
  }
  Error WithContext(std::string_view what) const& { return Error(*this).WithContext(what); }

 private:
  Errc code_;
  std::string message_;
};

// Error for a failed system call: appends strerror(errnum).
Error SystemError(std::string_view what, int errnum);

template <typename T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : storage_(std::move(value)) {}      // NOLINT(google-explicit-constructor)
  Expected(Error error) : storage_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return std::holds_alternative<T>(storage_); }
  explicit operator bool() const { return ok(); }

  T& value() & {
    assert(ok());
    return std::get<T>(storage_);
  }
  const T& value() const& {
    assert(ok());
    return std::get<T>(storage_);
  }
  T&& value() && {
    assert(ok());
    return std::get<T>(std::move(storage_));
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const& {
    assert(!ok());
    return std::get<Error>(storage_);
  }
  Error&& error() && {
    assert(!ok());
    return std::get<Error>(std::move(storage_));
  }

 private:
  std::variant<T, Error> storage_;
};

// Status is Expected<void>: success, or an Error.
template <>
class [[nodiscard]] Expected<void> {
 public:
  Expected() = default;
  Expected(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const& {
    assert(!ok_);
    return error_;
  }
  Error&& error() && {
    assert(!ok_);
    return std::move(error_);
  }

 private:
  Error error_{Errc::kInternal, ""};
  bool ok_ = true;
};

using Status = Expected<void>;

inline Status OkStatus() {
  return {};
}

}  // namespace camrig

// Propagates an error from an expression returning Status or Expected<T>.
#define CAMRIG_CONCAT_INNER(a, b) a##b
#define CAMRIG_CONCAT(a, b) CAMRIG_CONCAT_INNER(a, b)
#define CAMRIG_RETURN_IF_ERROR(expr)                                    \
  do {                                                                  \
    auto&& camrig_status_ = (expr);                                     \
    if (!camrig_status_.ok()) return std::move(camrig_status_).error(); \
  } while (false)

// CAMRIG_ASSIGN_OR_RETURN(auto x, ExpectedExpr()) — declares x from the value, or returns the error.
#define CAMRIG_ASSIGN_OR_RETURN(lhs, expr) \
  CAMRIG_ASSIGN_OR_RETURN_IMPL(CAMRIG_CONCAT(camrig_expected_, __LINE__), lhs, expr)
#define CAMRIG_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                                 \
  if (!tmp.ok()) return std::move(tmp).error();      \
  lhs = std::move(tmp).value()
