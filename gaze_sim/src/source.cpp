#include "gazecast/gaze_sim/source.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "gazecast/gaze_sim/summary.hpp"

namespace gazecast::gaze {

PlaybackSource::PlaybackSource(GazeStream stream, PlaybackOptions options) : stream_(std::move(stream)), options_(options) {
  if (options_.clock == PlaybackClock::frame_locked && !(options_.frame_rate_hz > 0))
    throw std::invalid_argument("PlaybackSource: frame_rate_hz must be positive");
  if (!stream_.samples.empty()) {
    double interval = typical_interval_us(stream_);
    length_us_ = stream_.samples.back().t_us - stream_.samples.front().t_us +
                 std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(interval)));
  }
}

std::optional<GazeSample> PlaybackSource::sample_at(std::int64_t now_us) {
  const auto& v = stream_.samples;
  if (v.empty()) {
    finished_ = true;
    return std::nullopt;
  }
  std::int64_t t, base;
  if (options_.clock == PlaybackClock::frame_locked) {
    t = static_cast<std::int64_t>(std::llround(static_cast<double>(frames_++) * 1e6 / options_.frame_rate_hz));
    base = 0;
  } else {
    if (!origin_us_) origin_us_ = now_us;
    t = now_us - *origin_us_;
    base = *origin_us_;
  }
  if (t < 0) return std::nullopt;
  std::int64_t loops = 0;
  if (options_.loop && t >= length_us_) {
    loops = t / length_us_;
    t %= length_us_;
  }
  const std::int64_t target = v.front().t_us + t;
  auto it = std::upper_bound(v.begin(), v.end(), target, [](std::int64_t x, const GazeSample& g) { return x < g.t_us; });
  if (it == v.begin()) return std::nullopt;
  auto idx = static_cast<std::size_t>(it - v.begin() - 1);
  finished_ = !options_.loop && target >= v.back().t_us;
  if (options_.hold_last_valid) {
    std::size_t j = idx;
    while (j > 0 && !v[j].valid) --j;
    if (v[j].valid) idx = j;
  }
  GazeSample g = v[idx];
  g.t_us = base + loops * length_us_ + (g.t_us - v.front().t_us);
  return g;
}

SimulatedSource::SimulatedSource(const ViewingParams& params, PlaybackClock clock, double frame_rate_hz)
    : sim_(params), clock_(clock), frame_rate_hz_(frame_rate_hz) {
  if (clock_ == PlaybackClock::frame_locked && !(frame_rate_hz_ > 0))
    throw std::invalid_argument("SimulatedSource: frame_rate_hz must be positive");
}

std::optional<GazeSample> SimulatedSource::sample_at(std::int64_t now_us) {
  std::int64_t t, base;
  if (clock_ == PlaybackClock::frame_locked) {
    t = static_cast<std::int64_t>(std::llround(static_cast<double>(frames_++) * 1e6 / frame_rate_hz_));
    base = 0;
  } else {
    if (!origin_us_) origin_us_ = now_us;
    t = now_us - *origin_us_;
    base = *origin_us_;
  }
  while (sim_.next_time_us() <= t) last_ = sim_.next();
  if (!last_) return std::nullopt;
  GazeSample g = *last_;
  g.t_us += base;
  return g;
}

}  // namespace gazecast::gaze
