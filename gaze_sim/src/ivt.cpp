#include "gazecast/gaze_sim/ivt.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gazecast::gaze {

namespace {

// Runs of valid samples in which no two consecutive valid samples are more than max_gap_us
// apart: short losses (a dropped sample) are bridged, long ones (a blink) end the run.
std::vector<std::vector<std::size_t>> valid_runs(const GazeStream& s, std::int64_t max_gap_us) {
  std::vector<std::vector<std::size_t>> runs;
  const auto& v = s.samples;
  std::size_t prev = 0;
  bool have_prev = false;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].valid) continue;
    if (!have_prev || v[i].t_us - v[prev].t_us > max_gap_us) runs.emplace_back();
    runs.back().push_back(i);
    prev = i;
    have_prev = true;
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
  const auto runs = valid_runs(stream, o.max_gap_us);
  const std::int64_t half = o.velocity_window_us / 2;

  for (const auto& run : runs) {
    const std::size_t n = run.size();
    std::size_t lo = 0, hi = 0;  // sliding window, positions in `run`
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = run[k];
      std::size_t a, b;
      if (o.velocity_window_us <= 0) {
        a = k > 0 ? k - 1 : k;
        b = k > 0 ? k : std::min(k + 1, n - 1);
      } else {
        while (v[i].t_us - v[run[lo]].t_us > half) ++lo;
        if (hi < k) hi = k;
        while (hi + 1 < n && v[run[hi + 1]].t_us - v[i].t_us <= half) ++hi;
        a = lo, b = hi;
        if (a == b) {  // window narrower than the sample interval: use the neighbours
          a = k > 0 ? k - 1 : k;
          b = k + 1 < n ? k + 1 : k;
        }
      }
      const auto &pa = v[run[a]], &pb = v[run[b]];
      double vel = 0;
      if (b > a && pb.t_us > pa.t_us) {
        double d_deg = std::hypot(pb.x_px - pa.x_px, pb.y_px - pa.y_px) / o.pixels_per_degree;
        vel = d_deg / (static_cast<double>(pb.t_us - pa.t_us) / 1e6);
      }
      r.velocity_deg_s[i] = vel;
      r.labels[i] = vel > o.velocity_threshold_deg_s ? Motion::saccade : Motion::fixation;
    }
  }

  // Segments: maximal stretches of one label inside one run (bridged invalid samples inside
  // a stretch stay labelled invalid but do not split it).
  for (const auto& run : runs) {
    const std::size_t n = run.size();
    std::size_t s0 = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (k + 1 < n && r.labels[run[k + 1]] == r.labels[run[s0]]) continue;
      MotionSegment seg;
      seg.kind = r.labels[run[s0]];
      seg.first = run[s0];
      seg.last = run[k];
      seg.start_us = v[seg.first].t_us;
      seg.end_us = v[seg.last].t_us;
      double sx = 0, sy = 0;
      for (std::size_t m = s0; m <= k; ++m) {
        seg.peak_velocity_deg_s = std::max(seg.peak_velocity_deg_s, r.velocity_deg_s[run[m]]);
        sx += v[run[m]].x_px, sy += v[run[m]].y_px;
      }
      if (seg.kind == Motion::fixation) {
        const double cnt = static_cast<double>(k - s0 + 1);
        seg.x_px = sx / cnt, seg.y_px = sy / cnt;
        if (seg.duration_us() >= o.min_fixation_us) {
          r.segments.push_back(seg);
          ++r.fixations;
        }
      } else {
        const auto& before = v[run[s0 > 0 ? s0 - 1 : s0]];
        const auto& after = v[run[k + 1 < n ? k + 1 : k]];
        seg.x_px = after.x_px, seg.y_px = after.y_px;
        seg.amplitude_deg = std::hypot(after.x_px - before.x_px, after.y_px - before.y_px) / o.pixels_per_degree;
        r.segments.push_back(seg);
        ++r.saccades;
      }
      s0 = k + 1;
    }
  }
  std::sort(r.segments.begin(), r.segments.end(), [](const MotionSegment& x, const MotionSegment& y) { return x.first < y.first; });
  return r;
}

}  // namespace gazecast::gaze
