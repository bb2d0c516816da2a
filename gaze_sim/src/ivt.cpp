#include "gazecast/gaze_sim/ivt.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gazecast::gaze {

namespace {

// Runs of consecutive valid samples no further apart than max_gap_us: [first, last].
struct Run {
  std::size_t first, last;
};

std::vector<Run> valid_runs(const GazeStream& s, std::int64_t max_gap_us) {
  std::vector<Run> runs;
  const auto& v = s.samples;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].valid) continue;
    if (!runs.empty() && runs.back().last + 1 == i && v[i].t_us - v[i - 1].t_us <= max_gap_us)
      runs.back().last = i;
    else
      runs.push_back({i, i});
  }
  return runs;
}

}  // namespace

IvtResult classify_ivt(const GazeStream& stream, const IvtOptions& o) {
  if (!(o.pixels_per_degree > 0)) throw std::invalid_argument("classify_ivt: pixels_per_degree must be positive");
  if (!(o.velocity_threshold_deg_s > 0)) throw std::invalid_argument("classify_ivt: the velocity threshold must be positive");
  const auto& v = stream.samples;
  IvtResult r;
  r.labels.assign(v.size(), Motion::invalid);
  r.velocity_deg_s.assign(v.size(), 0.0);
  auto runs = valid_runs(stream, o.max_gap_us);
  const std::int64_t half = o.velocity_window_us / 2;

  for (const auto& run : runs) {
    std::size_t lo = run.first, hi = run.first;  // sliding window bounds
    for (std::size_t i = run.first; i <= run.last; ++i) {
      std::size_t a, b;
      if (o.velocity_window_us <= 0) {
        a = i > run.first ? i - 1 : i;
        b = i > run.first ? i : std::min(i + 1, run.last);
      } else {
        while (v[i].t_us - v[lo].t_us > half) ++lo;
        if (hi < i) hi = i;
        while (hi + 1 <= run.last && v[hi + 1].t_us - v[i].t_us <= half) ++hi;
        a = lo, b = hi;
        if (a == b) {  // window narrower than the sample interval: use the neighbours
          a = i > run.first ? i - 1 : i;
          b = i < run.last ? i + 1 : i;
        }
      }
      double vel = 0;
      if (b > a && v[b].t_us > v[a].t_us) {
        double d_deg = std::hypot(v[b].x_px - v[a].x_px, v[b].y_px - v[a].y_px) / o.pixels_per_degree;
        vel = d_deg / (static_cast<double>(v[b].t_us - v[a].t_us) / 1e6);
      }
      r.velocity_deg_s[i] = vel;
      r.labels[i] = vel > o.velocity_threshold_deg_s ? Motion::saccade : Motion::fixation;
    }
  }

  // Segments: maximal stretches of one label inside one run.
  for (const auto& run : runs) {
    std::size_t start = run.first;
    for (std::size_t i = run.first; i <= run.last; ++i) {
      if (i < run.last && r.labels[i + 1] == r.labels[start]) continue;
      MotionSegment seg;
      seg.kind = r.labels[start];
      seg.first = start;
      seg.last = i;
      seg.start_us = v[start].t_us;
      seg.end_us = v[i].t_us;
      for (std::size_t k = start; k <= i; ++k) seg.peak_velocity_deg_s = std::max(seg.peak_velocity_deg_s, r.velocity_deg_s[k]);
      if (seg.kind == Motion::fixation) {
        double sx = 0, sy = 0;
        for (std::size_t k = start; k <= i; ++k) sx += v[k].x_px, sy += v[k].y_px;
        double n = static_cast<double>(i - start + 1);
        seg.x_px = sx / n, seg.y_px = sy / n;
        if (seg.duration_us() >= o.min_fixation_us) {
          r.segments.push_back(seg);
          ++r.fixations;
        }
      } else {
        std::size_t a = start > run.first ? start - 1 : start, b = i < run.last ? i + 1 : i;
        seg.x_px = v[b].x_px, seg.y_px = v[b].y_px;
        seg.amplitude_deg = std::hypot(v[b].x_px - v[a].x_px, v[b].y_px - v[a].y_px) / o.pixels_per_degree;
        r.segments.push_back(seg);
        ++r.saccades;
      }
      start = i + 1;
    }
  }
  std::sort(r.segments.begin(), r.segments.end(), [](const MotionSegment& x, const MotionSegment& y) { return x.first < y.first; });
  return r;
}

}  // namespace gazecast::gaze
