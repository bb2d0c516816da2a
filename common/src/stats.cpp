#include "gazecast/common/stats.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>

namespace gazecast {

namespace {
double sorted_percentile(const std::vector<double>& s, double p) {
  if (s.empty()) return 0.0;
  double pos = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(s.size() - 1);
  auto lo = static_cast<std::size_t>(std::floor(pos));
  std::size_t hi = std::min(lo + 1, s.size() - 1);
  double f = pos - static_cast<double>(lo);
  return s[lo] * (1 - f) + s[hi] * f;
}
}  // namespace

double percentile(std::vector<double> values, double p) {
  std::sort(values.begin(), values.end());
  return sorted_percentile(values, p);
}

Distribution summarize(std::span<const double> values) {
  Distribution d;
  d.count = values.size();
  if (values.empty()) return d;
  std::vector<double> s(values.begin(), values.end());
  std::sort(s.begin(), s.end());
  d.min = s.front();
  d.max = s.back();
  d.p5 = sorted_percentile(s, 5);
  d.median = sorted_percentile(s, 50);
  d.p95 = sorted_percentile(s, 95);
  d.mean = std::accumulate(s.begin(), s.end(), 0.0) / static_cast<double>(s.size());
  return d;
}

nlohmann::json to_json(const Distribution& d) {
  return {{"count", d.count}, {"min", d.min},       {"p5", d.p5},     {"median", d.median},
          {"p50", d.median},  {"p95", d.p95},       {"max", d.max},   {"mean", d.mean}};
}

}  // namespace gazecast
