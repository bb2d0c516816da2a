#include "gazecast/gaze_sim/summary.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::gaze {

double median_interval_us(const GazeStream& stream) {
  std::vector<std::int64_t> d;
  d.reserve(stream.samples.size());
  for (std::size_t i = 1; i < stream.samples.size(); ++i) {
    auto step = stream.samples[i].t_us - stream.samples[i - 1].t_us;
    if (step > 0) d.push_back(step);
  }
  if (d.empty()) return 0;
  std::sort(d.begin(), d.end());
  std::size_t n = d.size();
  return n % 2 ? static_cast<double>(d[n / 2]) : 0.5 * static_cast<double>(d[n / 2 - 1] + d[n / 2]);
}

double typical_interval_us(const GazeStream& stream) {
  const double median = median_interval_us(stream);
  if (median <= 0) return 0;
  // The mean of the ordinary steps: robust to millisecond timestamps of a 60 Hz tracker
  // (16, 17, 17, 16 ...) and to gaps where the tracker wrote nothing.
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = 1; i < stream.samples.size(); ++i) {
    auto step = static_cast<double>(stream.samples[i].t_us - stream.samples[i - 1].t_us);
    if (step > 0 && step <= 1.5 * median) sum += step, ++n;
  }
  return n ? sum / static_cast<double>(n) : median;
}

double estimate_rate_hz(const GazeStream& stream) {
  double m = typical_interval_us(stream);
  return m > 0 ? 1e6 / m : 0;
}

StreamSummary summarize(const GazeStream& stream, const IvtOptions& ivt) {
  StreamSummary s;
  s.samples = stream.samples.size();
  s.valid_samples = static_cast<std::size_t>(
      std::count_if(stream.samples.begin(), stream.samples.end(), [](const GazeSample& g) { return g.valid; }));
  s.valid_fraction = s.samples ? static_cast<double>(s.valid_samples) / static_cast<double>(s.samples) : 0;
  double interval = typical_interval_us(stream);
  s.rate_hz = interval > 0 ? 1e6 / interval : 0;
  if (!stream.samples.empty())
    s.duration_s = static_cast<double>(stream.samples.back().t_us - stream.samples.front().t_us) / 1e6;
  auto r = classify_ivt(stream, ivt);
  s.fixations = r.fixations;
  s.saccades = r.saccades;
  return s;
}

double pixels_per_degree(int width_px, int height_px, double diagonal_inch, double distance_m) {
  double diag_px = std::hypot(static_cast<double>(width_px), static_cast<double>(height_px));
  double px_per_m = diag_px / (diagonal_inch * 0.0254);
  const double one_deg = 3.14159265358979323846 / 180.0;
  return px_per_m * 2.0 * distance_m * std::tan(0.5 * one_deg);
}

}  // namespace gazecast::gaze
