#pragma once
// Distributions for benchmark reports: we report min/percentiles/max, never a lone mean.
#include <span>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace gazecast {

struct Distribution {
  std::size_t count = 0;
  double min = 0, p5 = 0, median = 0, p95 = 0, max = 0, mean = 0;
};

// Percentiles by linear interpolation between order statistics (numpy's default).
double percentile(std::vector<double> values, double p);
Distribution summarize(std::span<const double> values);
nlohmann::json to_json(const Distribution& d);

}  // namespace gazecast
