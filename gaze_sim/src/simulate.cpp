// The simulated viewer and the thesis' benchmark gazes.
#include "gazecast/gaze_sim/simulate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace gazecast::gaze {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kNever = std::numeric_limits<double>::infinity();

// Minimum-jerk position profile: 0 -> 1 over tau in [0, 1] with zero velocity and acceleration
// at both ends; peak velocity 1.875 at tau = 0.5 (a bell-shaped saccade velocity profile).
double min_jerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  double t3 = tau * tau * tau;
  return t3 * (10.0 - 15.0 * tau + 6.0 * tau * tau);
}
}  // namespace

const char* to_string(EyeEventKind k) {
  switch (k) {
    case EyeEventKind::fixation: return "fixation";
    case EyeEventKind::saccade: return "saccade";
    case EyeEventKind::microsaccade: return "microsaccade";
    case EyeEventKind::pursuit: return "pursuit";
    case EyeEventKind::blink: return "blink";
  }
  return "?";
}

std::vector<ScreenPoint> grid_gazes(int width_px, int height_px, int columns, int rows) {
  std::vector<ScreenPoint> out;
  if (width_px <= 0 || height_px <= 0 || columns <= 0 || rows <= 0) return out;
  out.reserve(static_cast<std::size_t>(columns) * static_cast<std::size_t>(rows));
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c)
      out.push_back({(c + 0.5) * width_px / columns, (r + 0.5) * height_px / rows});
  return out;
}

std::vector<ScreenPoint> scatter_gazes(int width_px, int height_px, std::size_t count, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<ScreenPoint> out(count);
  for (auto& p : out) {
    p.x_px = rng.uniform(0.0, width_px);
    p.y_px = rng.uniform(0.0, height_px);
  }
  return out;
}

GazeStream points_as_stream(const std::vector<ScreenPoint>& points, int width_px, int height_px, std::int64_t hold_us,
                            double rate_hz) {
  GazeStream s;
  s.source = "simulated fixed gazes (" + std::to_string(points.size()) + " points)";
  s.format = "simulated";
  s.screen_width_px = width_px;
  s.screen_height_px = height_px;
  s.nominal_rate_hz = rate_hz;
  if (rate_hz <= 0 || hold_us <= 0) return s;
  const double period = 1e6 / rate_hz;
  const std::int64_t total = hold_us * static_cast<std::int64_t>(points.size());
  for (std::int64_t k = 0;; ++k) {
    auto t = static_cast<std::int64_t>(std::llround(k * period));
    if (t >= total) break;
    const auto& p = points[static_cast<std::size_t>(t / hold_us)];
    s.samples.push_back({t, p.x_px, p.y_px, true, std::nullopt});
  }
  return s;
}

ViewingSimulator::ViewingSimulator(const ViewingParams& params)
    : p_(params), rng_(params.seed), noise_rng_(params.seed ^ 0xD1B54A32D192ED03ull), period_us_(1e6 / params.rate_hz), latency_us_(1000.0 * params.latency_ms) {
  if (!(p_.rate_hz > 0) || p_.width_px <= 0 || p_.height_px <= 0 || !(p_.pixels_per_degree > 0))
    throw std::invalid_argument("ViewingSimulator: rate, screen size and pixels per degree must be positive");
  const double mx = p_.margin_fraction * p_.width_px, my = p_.margin_fraction * p_.height_px;
  double x = rng_.uniform(mx, p_.width_px - mx), y = rng_.uniform(my, p_.height_px - my);
  // The eye's own clock starts at 0; with latency the first samples show where it was at 0.
  next_blink_us_ = p_.blink_rate_hz > 0 ? rng_.exponential(1e6 / p_.blink_rate_hz) : kNever;
  last_eye_us_ = -latency_us_;
  begin_fixation(0, x, y);
}

std::int64_t ViewingSimulator::next_time_us() const {
  return static_cast<std::int64_t>(std::llround(static_cast<double>(index_) * period_us_));
}

void ViewingSimulator::record(EyeEventKind kind, double start_us, double end_us, double x0, double y0, double x1, double y1) {
  EyeEvent e;
  e.kind = kind;
  e.start_us = static_cast<std::int64_t>(std::llround(start_us + latency_us_));
  e.end_us = static_cast<std::int64_t>(std::llround(end_us + latency_us_));
  e.x0_px = x0, e.y0_px = y0, e.x1_px = x1, e.y1_px = y1;
  e.amplitude_deg = kind == EyeEventKind::fixation || kind == EyeEventKind::blink
                        ? 0
                        : std::hypot(x1 - x0, y1 - y0) / p_.pixels_per_degree;
  events_.push_back(e);
}

void ViewingSimulator::clamp_to_screen(double& x, double& y) const {
  const double mx = p_.margin_fraction * p_.width_px, my = p_.margin_fraction * p_.height_px;
  x = std::clamp(x, mx, p_.width_px - mx);
  y = std::clamp(y, my, p_.height_px - my);
}

void ViewingSimulator::begin_fixation(double start_us, double x, double y) {
  seg_ = Segment{};
  seg_.kind = EyeEventKind::fixation;
  seg_.start_us = start_us;
  double dur_ms = std::max(p_.fixation_min_ms, rng_.lognormal_median(p_.fixation_median_ms, p_.fixation_sigma));
  seg_.end_us = start_us + 1000.0 * dur_ms;
  seg_.x0 = x, seg_.y0 = y;
  drift_x_ = drift_y_ = 0;
  // Microsaccades: a Poisson process inside the fixation, away from its ends.
  double cx = x, cy = y;
  if (p_.microsaccade_rate_hz > 0) {
    double t = start_us + 50000.0 + rng_.exponential(1e6 / p_.microsaccade_rate_hz);
    while (true) {
      double a = std::min(p_.microsaccade_max_deg, rng_.lognormal_median(p_.microsaccade_median_deg, 0.4));
      double dur = p_.saccade_duration_us(a);
      if (t + dur > seg_.end_us - 50000.0) break;
      double dir = rng_.uniform(0.0, 2 * kPi);
      Micro m{t, dur, a * p_.pixels_per_degree * std::cos(dir), a * p_.pixels_per_degree * std::sin(dir)};
      seg_.micros.push_back(m);
      record(EyeEventKind::microsaccade, t, t + dur, cx, cy, cx + m.dx, cy + m.dy);
      cx += m.dx, cy += m.dy;
      t += dur + rng_.exponential(1e6 / p_.microsaccade_rate_hz);
    }
  }
  seg_.x1 = cx, seg_.y1 = cy;
  record(EyeEventKind::fixation, seg_.start_us, seg_.end_us, x, y, cx, cy);
}

void ViewingSimulator::plan_next() {
  const double start = seg_.end_us;
  const double x = seg_.x1, y = seg_.y1;
  if (seg_.kind != EyeEventKind::fixation) {
    begin_fixation(start, x, y);
    return;
  }
  const double mx = p_.margin_fraction * p_.width_px, my = p_.margin_fraction * p_.height_px;
  auto inside = [&](double px, double py) { return px >= mx && px <= p_.width_px - mx && py >= my && py <= p_.height_px - my; };
  Segment next;
  next.start_us = start;
  next.x0 = x, next.y0 = y;
  if (start >= next_blink_us_) {
    next.kind = EyeEventKind::blink;
    next.end_us = start + 1000.0 * rng_.lognormal_median(p_.blink_median_ms, p_.blink_sigma);
    next.x1 = x, next.y1 = y;
    next_blink_us_ = next.end_us + rng_.exponential(1e6 / p_.blink_rate_hz);
  } else if (rng_.bernoulli(p_.pursuit_probability)) {
    next.kind = EyeEventKind::pursuit;
    double speed = rng_.uniform(p_.pursuit_min_deg_s, p_.pursuit_max_deg_s) * p_.pixels_per_degree / 1e6;  // px/us
    double dur = 1000.0 * rng_.lognormal_median(p_.pursuit_median_ms, 0.4);
    double ex = x, ey = y;
    for (int tries = 0; tries < 16; ++tries) {
      double dir = rng_.uniform(0.0, 2 * kPi);
      ex = x + speed * dur * std::cos(dir), ey = y + speed * dur * std::sin(dir);
      if (inside(ex, ey)) break;
      if (tries == 15) {  // no direction fits: keep the last one and shorten the pursuit to the edge
        double cx = ex, cy = ey;
        clamp_to_screen(cx, cy);
        double f = std::hypot(ex - x, ey - y) > 0 ? std::hypot(cx - x, cy - y) / std::hypot(ex - x, ey - y) : 0;
        ex = x + (ex - x) * f, ey = y + (ey - y) * f;
        dur = std::max(period_us_, dur * f);
      }
    }
    next.end_us = start + dur;
    next.x1 = ex, next.y1 = ey;
  } else {
    next.kind = EyeEventKind::saccade;
    double tx = x, ty = y;
    bool found = false;
    for (int tries = 0; tries < 20 && !found; ++tries) {
      double a = std::max(p_.saccade_min_amplitude_deg, rng_.gamma(p_.saccade_amplitude_shape, p_.saccade_amplitude_scale_deg));
      double dir = rng_.uniform(0.0, 2 * kPi);
      tx = x + a * p_.pixels_per_degree * std::cos(dir), ty = y + a * p_.pixels_per_degree * std::sin(dir);
      found = inside(tx, ty);
    }
    if (!found) tx = rng_.uniform(mx, p_.width_px - mx), ty = rng_.uniform(my, p_.height_px - my);
    double amp = std::hypot(tx - x, ty - y) / p_.pixels_per_degree;
    next.end_us = start + p_.saccade_duration_us(amp);
    next.x1 = tx, next.y1 = ty;
  }
  seg_ = next;
  record(seg_.kind, seg_.start_us, seg_.end_us, seg_.x0, seg_.y0, seg_.x1, seg_.y1);
}

void ViewingSimulator::eye_position(double eye_us, double& x, double& y) {
  const double tau = seg_.end_us > seg_.start_us ? (eye_us - seg_.start_us) / (seg_.end_us - seg_.start_us) : 1.0;
  switch (seg_.kind) {
    case EyeEventKind::fixation: {
      x = seg_.x0, y = seg_.y0;
      for (const auto& m : seg_.micros) {
        if (eye_us <= m.start_us) break;
        double f = min_jerk((eye_us - m.start_us) / m.dur_us);
        x += f * m.dx, y += f * m.dy;
      }
      // Drift: an Ornstein-Uhlenbeck wander around the fixation target.
      double dt = std::max(0.0, eye_us - last_eye_us_) / 1e6;
      double k = dt / p_.drift_time_constant_s;
      double sd = p_.drift_sd_deg * p_.pixels_per_degree * std::sqrt(2.0 * k);
      drift_x_ += -drift_x_ * k + sd * noise_rng_.normal();
      drift_y_ += -drift_y_ * k + sd * noise_rng_.normal();
      x += drift_x_, y += drift_y_;
      break;
    }
    case EyeEventKind::saccade:
    case EyeEventKind::microsaccade: {
      double f = min_jerk(tau);
      x = seg_.x0 + f * (seg_.x1 - seg_.x0), y = seg_.y0 + f * (seg_.y1 - seg_.y0);
      break;
    }
    case EyeEventKind::pursuit: {
      double f = std::clamp(tau, 0.0, 1.0);
      x = seg_.x0 + f * (seg_.x1 - seg_.x0), y = seg_.y0 + f * (seg_.y1 - seg_.y0);
      break;
    }
    case EyeEventKind::blink: x = y = kNaN; break;
  }
  last_eye_us_ = eye_us;
}

GazeSample ViewingSimulator::next() {
  const double t_out = static_cast<double>(index_) * period_us_;
  const double eye = t_out - latency_us_;
  while (eye >= seg_.end_us) plan_next();
  GazeSample g;
  g.t_us = static_cast<std::int64_t>(std::llround(t_out));
  double x, y;
  eye_position(eye, x, y);
  const double noise = p_.noise_deg * p_.pixels_per_degree;
  double nx = noise_rng_.normal() * noise, ny = noise_rng_.normal() * noise;
  bool dropped = noise_rng_.bernoulli(p_.dropout_probability);
  g.valid = std::isfinite(x) && !dropped;
  g.x_px = g.valid ? x + nx : kNaN;
  g.y_px = g.valid ? y + ny : kNaN;
  ++index_;
  return g;
}

GazeStream simulate_viewing(const ViewingParams& params, double duration_s, std::vector<EyeEvent>* truth) {
  GazeStream s;
  s.source = "simulated viewer (seed " + std::to_string(params.seed) + ")";
  s.format = "simulated";
  s.screen_width_px = params.width_px;
  s.screen_height_px = params.height_px;
  s.nominal_rate_hz = params.rate_hz;
  if (!(duration_s > 0)) return s;
  ViewingSimulator sim(params);
  const auto n = static_cast<std::size_t>(std::llround(duration_s * params.rate_hz));
  s.samples.reserve(n);
  for (std::size_t i = 0; i < n; ++i) s.samples.push_back(sim.next());
  if (truth) {
    const auto end = static_cast<std::int64_t>(std::llround(duration_s * 1e6));
    truth->clear();
    for (const auto& e : sim.events())
      if (e.start_us < end) truth->push_back(e);
    std::stable_sort(truth->begin(), truth->end(), [](const EyeEvent& a, const EyeEvent& b) { return a.start_us < b.start_us; });
  }
  return s;
}

}  // namespace gazecast::gaze
