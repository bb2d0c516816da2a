#pragma once
// GazeResult<T>: how gaze_sim reports expected failures (bad file, bad parameters) without
// depending on gazecast::common. The message says what and where ("file.tsv:12: expected ...").
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

namespace gazecast::gaze {

template <class T>
class [[nodiscard]] GazeResult {
 public:
  GazeResult(T value) : value_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  static GazeResult failure(std::string message) { return GazeResult(Failure{std::move(message)}); }

  [[nodiscard]] bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }
  [[nodiscard]] const std::string& error() const { return error_; }

  // Throws std::runtime_error with the message when there is no value (a broken precondition).
  T& value() & {
    if (!ok()) throw std::runtime_error(error_);
    return *value_;
  }
  const T& value() const& {
    if (!ok()) throw std::runtime_error(error_);
    return *value_;
  }
  T&& value() && {
    if (!ok()) throw std::runtime_error(error_);
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  struct Failure {
    std::string message;
  };
  explicit GazeResult(Failure f) : error_(std::move(f.message)) {}
  std::optional<T> value_;
  std::string error_;
};

}  // namespace gazecast::gaze
