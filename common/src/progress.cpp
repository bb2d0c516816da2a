#include "gazecast/common/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace gazecast {

bool ProgressBar::enabled() { return ::isatty(STDERR_FILENO) == 1; }

ProgressBar::ProgressBar(std::string label, double total)
    : label_(std::move(label)), total_(total > 0 ? total : 1), active_(enabled()),
      start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
  if (active_ && !finished_) finish();
}

void ProgressBar::update(double done, const std::string& detail) {
  if (!active_) return;
  auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(100) && done < total_) return;
  last_draw_ = now;
  double f = std::clamp(done / total_, 0.0, 1.0);
  constexpr int kWidth = 30;
  int filled = static_cast<int>(f * kWidth);
  double secs = std::chrono::duration<double>(now - start_).count();
  std::fprintf(stderr, "\r%s [%.*s%*s] %3d%% %.1fs %s\033[K", label_.c_str(), filled,
               "##############################", kWidth - filled, "", static_cast<int>(f * 100), secs,
               detail.c_str());
  std::fflush(stderr);
}

void ProgressBar::finish(const std::string& detail) {
  if (!active_ || finished_) return;
  last_draw_ = {};
  update(total_, detail);
  std::fputc('\n', stderr);
  finished_ = true;
}

}  // namespace gazecast
