#pragma once
// A progress bar for long work. Draws on stderr only when stderr is a terminal, so logs and CI
// output stay clean; otherwise it prints nothing (callers log milestones themselves).
#include <chrono>
#include <string>

namespace gazecast {

class ProgressBar {
 public:
  ProgressBar(std::string label, double total);
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  void update(double done, const std::string& detail = {});
  void finish(const std::string& detail = {});
  static bool enabled();

 private:
  std::string label_;
  double total_;
  bool active_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace gazecast
