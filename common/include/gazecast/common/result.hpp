#pragma once
// Result<T>: the one way expected failures (bad file, no device, socket error) travel.
// The message says what and where; callers add context with Error::wrap.
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>

namespace gazecast {

struct Error {
  std::string message;

  // Prefix context ("loading mask.bin: ") so the final message reads from outside in.
  [[nodiscard]] Error wrap(const std::string& context) const { return {context + ": " + message}; }
};

// Thrown only at app boundaries (Result::value() on an error) and caught by run_app.
class ErrorException : public std::runtime_error {
 public:
  explicit ErrorException(const Error& e) : std::runtime_error(e.message) {}
};

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}            // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}        // NOLINT(google-explicit-constructor)

  [[nodiscard]] bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }

  [[nodiscard]] const Error& error() const { return std::get<1>(v_); }
  T& value() & {
    if (!ok()) throw ErrorException(error());
    return std::get<0>(v_);
  }
  const T& value() const& {
    if (!ok()) throw ErrorException(error());
    return std::get<0>(v_);
  }
  T&& value() && {
    if (!ok()) throw ErrorException(error());
    return std::get<0>(std::move(v_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Error> v_;
};

// Result<void> stand-in.
struct Ok {};
using Status = Result<Ok>;
inline Status ok_status() { return Ok{}; }

}  // namespace gazecast
