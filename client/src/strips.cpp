#include "gazecast/client/strips.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::client {

namespace {

int round_to(double x, int quantum) { return static_cast<int>(std::lround(x / quantum)) * quantum; }

// Borders in order, each strip at least `quantum` wide (the last one may take the remainder).
void keep_order(std::vector<int>& b, int quantum) {
  const int k = static_cast<int>(b.size()) - 1;
  const int width = b.back();
  for (int r = 1; r < k; ++r) b[r] = std::max(b[r], b[r - 1] + quantum);
  for (int r = k - 1; r >= 1; --r) b[r] = std::min(b[r], b[r + 1] - quantum);
  b.front() = 0;
  b.back() = width;
}

}  // namespace

std::vector<int> equal_strips(int width, int ranks, int quantum) {
  ranks = std::max(1, ranks);
  quantum = std::max(1, std::min(quantum, width / ranks));
  std::vector<int> b(static_cast<std::size_t>(ranks) + 1);
  for (int r = 0; r <= ranks; ++r) b[r] = round_to(static_cast<double>(width) * r / ranks, quantum);
  b.back() = width;
  keep_order(b, quantum);
  return b;
}

std::vector<int> rebalance_strips(const std::vector<int>& bounds, const std::vector<double>& ms, int quantum,
                                  double damping, const std::vector<double>& bin_work) {
  const int k = static_cast<int>(bounds.size()) - 1;
  if (k <= 1 || static_cast<int>(ms.size()) != k || quantum < 1) return bounds;
  for (int r = 0; r < k; ++r)
    if (!(ms[r] > 0) || !std::isfinite(ms[r]) || bounds[r + 1] <= bounds[r]) return bounds;
  const int width = bounds.back();
  // Cost per column: the bin's work spread over its columns (or 1), scaled per strip to its time.
  std::vector<double> col(static_cast<std::size_t>(width), 1.0);
  const std::size_t bins = static_cast<std::size_t>((width + quantum - 1) / quantum);
  if (bin_work.size() == bins) {
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(x / quantum);
      const int cols = std::min(quantum, width - static_cast<int>(i) * quantum);
      col[static_cast<std::size_t>(x)] = std::max(0.0, bin_work[i]) / cols;
    }
  }
  for (int r = 0; r < k; ++r) {
    double sum = 0;
    for (int x = bounds[r]; x < bounds[r + 1]; ++x) sum += col[static_cast<std::size_t>(x)];
    // A strip that did no counted work: its time spread evenly.
    const bool flat = !(sum > 0);
    const double scale = flat ? ms[r] / (bounds[r + 1] - bounds[r]) : ms[r] / sum;
    for (int x = bounds[r]; x < bounds[r + 1]; ++x) col[static_cast<std::size_t>(x)] = flat ? scale : col[static_cast<std::size_t>(x)] * scale;
  }
  double total = 0;
  for (double c : col) total += c;
  const int q = std::max(1, std::min(quantum, width / k));
  std::vector<int> next = bounds;
  double acc = 0;
  int x = 0;
  for (int r = 1; r < k; ++r) {
    const double share = total * r / k;
    while (x < width && acc + col[static_cast<std::size_t>(x)] < share) acc += col[static_cast<std::size_t>(x++)];
    const double c = x < width ? col[static_cast<std::size_t>(x)] : 0.0;
    const double target = x + (c > 0 ? (share - acc) / c : 0.0);
    next[r] = round_to(bounds[r] + damping * (target - bounds[r]), q);
  }
  keep_order(next, q);
  return next;
}

WallRect strip_part(const WallRect& node, int x0, int x1) {
  const int a = std::max(node.x, x0), b = std::min(node.x + node.width, x1);
  if (b <= a || node.height <= 0) return {};
  return {a, node.y, b - a, node.height};
}

}  // namespace gazecast::client
