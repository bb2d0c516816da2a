#include "gazecast/renderer/adapt.hpp"

#include "gazecast/common/stats.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::renderer {

const char* to_string(AdaptMode m) {
  switch (m) {
    case AdaptMode::none: return "none";
    case AdaptMode::predictive: return "predictive";
    case AdaptMode::last_frame: return "last-frame";
    case AdaptMode::two_pass: return "two-pass";
  }
  return "?";
}

Result<AdaptMode> parse_adapt_mode(std::string_view t) {
  for (AdaptMode m : {AdaptMode::none, AdaptMode::predictive, AdaptMode::last_frame, AdaptMode::two_pass}) {
    if (t == to_string(m)) return m;
  }
  return Error{"adaption mode '" + std::string(t) + "' is not one of predictive, last-frame, two-pass, none"};
}

const char* to_string(PredictorKind k) {
  switch (k) {
    case PredictorKind::krls: return "krls";
    case PredictorKind::linear: return "linear";
    case PredictorKind::combined: return "combined";
    case PredictorKind::geometric: return "geometric";
  }
  return "?";
}

Result<PredictorKind> parse_predictor_kind(std::string_view t) {
  for (PredictorKind k : {PredictorKind::krls, PredictorKind::linear, PredictorKind::combined, PredictorKind::geometric}) {
    if (t == to_string(k)) return k;
  }
  return Error{"predictor '" + std::string(t) + "' is not one of krls, linear, combined, geometric"};
}

double sample_sd(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  double mean = 0;
  for (double x : v) mean += x;
  mean /= static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - mean) * (x - mean);
  return std::sqrt(ss / static_cast<double>(v.size() - 1));
}

double log_ratio_sd(const std::vector<double>& measured, const std::vector<double>& predicted) {
  std::vector<double> logs;
  for (std::size_t i = 0; i < measured.size() && i < predicted.size(); ++i) {
    if (measured[i] > 0 && predicted[i] > 0) logs.push_back(std::log(measured[i] / predicted[i]));
  }
  return sample_sd(logs);
}

double pooled_log_sd(const std::vector<std::vector<double>>& repeats) {
  double ss = 0, dof = 0;
  for (const auto& r : repeats) {
    std::vector<double> logs;
    for (double x : r)
      if (x > 0) logs.push_back(std::log(x));
    if (logs.size() < 2) continue;
    const double sd = sample_sd(logs);
    ss += sd * sd * static_cast<double>(logs.size() - 1);
    dof += static_cast<double>(logs.size() - 1);
  }
  return dof > 0 ? std::sqrt(ss / dof) : 0.0;
}

double pairwise_robust_log_sd(const std::vector<std::vector<double>>& repeats) {
  std::vector<double> d;
  for (const auto& r : repeats) {
    for (std::size_t a = 0; a < r.size(); ++a)
      for (std::size_t b = a + 1; b < r.size(); ++b)
        if (r[a] > 0 && r[b] > 0) d.push_back(std::fabs(std::log(r[a] / r[b])));
  }
  if (d.empty()) return 0.0;
  return 1.4826 * percentile(std::move(d), 50.0) / std::sqrt(2.0);
}

double pass_corrected_log_sd(const std::vector<std::vector<double>>& repeats) {
  if (repeats.empty()) return 0.0;
  const std::size_t passes = repeats.front().size();
  std::vector<std::vector<double>> logs;
  for (const auto& r : repeats) {
    if (r.size() != passes) return 0.0;
    std::vector<double> l;
    for (double x : r) l.push_back(std::log(std::max(x, 1e-12)));
    logs.push_back(std::move(l));
  }
  // Pass shift: the mean over frames of a pass's deviation from each frame's mean.
  std::vector<double> shift(passes, 0.0);
  for (const auto& l : logs) {
    double m = 0;
    for (double v : l) m += v;
    m /= static_cast<double>(passes);
    for (std::size_t k = 0; k < passes; ++k) shift[k] += (l[k] - m) / static_cast<double>(logs.size());
  }
  std::vector<std::vector<double>> corrected;
  for (const auto& l : logs) {
    std::vector<double> c;
    for (std::size_t k = 0; k < passes; ++k) c.push_back(std::exp(l[k] - shift[k]));
    corrected.push_back(std::move(c));
  }
  return pooled_log_sd(corrected);
}

double model_error_sd(double total_sd, double noise_sd) {
  return std::sqrt(std::max(0.0, total_sd * total_sd - noise_sd * noise_sd));
}

namespace {

constexpr double kPi = 3.14159265358979323846;

const CoverageLevel& level_of(const FrameSituation& s, const Knobs& k) {
  int i = std::clamp(k.foveation_level, 0, static_cast<int>(s.levels.size()) - 1);
  return s.levels[static_cast<std::size_t>(i)];
}

double rays_cast(const FrameSituation& s, const Knobs& k) {
  double r = level_of(s, k).rays;
  if (s.dense) r *= k.resolution_scale * k.resolution_scale;
  return r;
}

// Time = a x work + b x rays: no constant term. Frames at one resolution cast one number of
// rays, so a constant and the rays term are the same column there and RLS splits them
// anyhow; the first change of resolution then extrapolates that split (replayed offline on the
// 2ffc766 runs' frames, dropping the constant lowered the log error sd of the predictive runs
// from 0.094 to 0.067 on the Mandelbulb and 0.110 to 0.098 on the MRI and changed nothing
// where the resolution stayed at 1).
std::vector<double> linear_inputs(const FrameSituation& s, const Knobs& k) {
  return {CostPredictor::work(s, k) * 1e-6, rays_cast(s, k) * 1e-5};
}

}  // namespace

CostPredictor::CostPredictor(PredictorKind kind, KrlsParams params) : kind_(kind), krls_(params), linear_(2, 0.95) {}

double CostPredictor::sample_units(const FrameSituation& s, const Knobs& k) {
  return s.dense ? std::pow(std::clamp(k.resolution_scale, 0.05, 1.0), -kResolutionSampleExponent) : 1.0;
}

double CostPredictor::work(const FrameSituation& s, const Knobs& k) {
  const CoverageLevel& l = level_of(s, k);
  return rays_cast(s, k) * (l.samples_per_ray * sample_units(s, k) / std::max(k.step_factor, 1e-3) + l.jumps_per_ray +
                            kRaySetupUnits);
}

std::vector<double> CostPredictor::features(const FrameSituation& s, const Knobs& k) {
  const CoverageLevel& l = level_of(s, k);
  double spr = l.samples_per_ray / std::max(k.step_factor, 1e-3);
  double az = s.azimuth_deg * kPi / 180.0;
  return {10.0 * k.step_factor,
          100.0 * k.resolution_scale,
          50.0 * l.density_scale,
          20.0 * std::log2(1.0 + spr),
          5.0 * std::log2(1.0 + rays_cast(s, k)),
          50.0 * s.box_depth,
          100.0 * s.hit_fraction,
          50.0 * std::sin(az),
          50.0 * std::cos(az),
          0.5 * s.elevation_deg};
}

// KRLS learns the cost per unit of work relative to the first frame's (sigma / sigma0 - 1), so
// that far from everything it has seen - where an RBF expansion falls to 0 - it predicts the
// first frame's cost per unit, not a free frame.
std::optional<double> CostPredictor::predict_ms(const FrameSituation& s, const Knobs& k, PredictorKind kind) const {
  if (samples_ == 0) return std::nullopt;
  if (kind == PredictorKind::combined || kind == PredictorKind::geometric) {
    // Geometric: the errors are ratios. A linear prediction at or below 0 (it can extrapolate
    // there) leaves KRLS alone.
    const double a = *predict_ms(s, k, PredictorKind::krls), b = *predict_ms(s, k, PredictorKind::linear);
    if (!(b > 0) || !(a > 0)) return a;
    const double w = kind == PredictorKind::combined ? krls_weight() : 0.5;
    return std::exp(w * std::log(a) + (1.0 - w) * std::log(b));
  }
  if (kind == PredictorKind::linear) return std::max(0.0, linear_.predict(linear_inputs(s, k)));
  double rel = krls_.predict(features(s, k));
  double sigma = sigma0_ * std::max(0.05, 1.0 + rel);
  // Where the inputs are new (a transfer-function switch moves them far), a kernel expansion
  // may extrapolate anywhere: keep its cost per unit within [0.75, 1.33] x the recent measured one.
  sigma = std::clamp(sigma, 0.75 * sigma_recent_, 1.33 * sigma_recent_);
  return sigma * work(s, k) * 1e-6;
}

double CostPredictor::krls_weight() const {
  if (static_cast<int>(recent_log_errors_.size()) < kCombineMinFrames) return 0.5;
  double ek = 0, el = 0;
  for (const auto& e : recent_log_errors_) ek += e[0] * e[0], el += e[1] * e[1];
  const double n = static_cast<double>(recent_log_errors_.size());
  const double wk = 1.0 / (ek / n + kCombineFloor), wl = 1.0 / (el / n + kCombineFloor);
  return wk / (wk + wl);
}

void CostPredictor::train(const FrameSituation& s, const Knobs& k, double measured_ms) {
  if (!(measured_ms > 0) || !std::isfinite(measured_ms)) return;
  double w = work(s, k);
  if (!(w > 0)) return;
  if (samples_ > 0) {
    const double a = *predict_ms(s, k, PredictorKind::krls), b = *predict_ms(s, k, PredictorKind::linear);
    if (a > 0 && b > 0) {
      recent_log_errors_.push_back({std::log(measured_ms / a), std::log(measured_ms / b)});
      while (static_cast<int>(recent_log_errors_.size()) > kCombineWindow) recent_log_errors_.pop_front();
    }
  }
  double sigma = measured_ms / (w * 1e-6);
  if (samples_ == 0) sigma0_ = sigma;
  // The median of the last 3: one preempted frame (or a first frame that paid for something
  // once) must not set the clamp for the frames after it. An EMA of weight 0.3 did: after a
  // first foveated frame at 50x the cost per unit the predictions decayed by 0.7 a frame and
  // held the mask at its sparsest for 10 frames of test_adapt_gpu. (Longer windows follow the
  // unit test's hidden 1.4x slowdown too slowly: 5-6% of its frames over T.)
  recent_sigmas_.push_back(sigma);
  while (recent_sigmas_.size() > 3) recent_sigmas_.pop_front();
  sigma_recent_ = percentile(std::vector<double>(recent_sigmas_.begin(), recent_sigmas_.end()), 50.0);
  ++samples_;
  krls_.train(features(s, k), sigma / sigma0_ - 1.0);
  linear_.train(linear_inputs(s, k), measured_ms);
}

AdaptController::AdaptController(AdaptConfig config) : config_(config) {}

double AdaptController::aim_ms() const {
  const double t = config_.target_ms;
  if (static_cast<int>(ratios_.size()) < std::max(3, config_.margin_window / 4)) return config_.start_aim * t;
  std::vector<double> logs;
  for (double r : ratios_) logs.push_back(std::log(std::max(r, 1e-6)));
  const double m = percentile(logs, 50.0);
  std::vector<double> dev;
  for (double l : logs) dev.push_back(std::fabs(l - m));
  const double sd = 1.4826 * percentile(dev, 50.0);
  return std::clamp(t * std::exp(-(m + config_.margin_z * sd)), 0.6 * t, std::max(0.6, std::min(config_.max_aim, 1.0)) * t);
}

// Equation 4.2: the step whose predicted time meets the aim, by linear extrapolation (time taken
// as proportional to the sampling rate 1 / step) until the aim is bracketed, then linear
// interpolation in 1 / step between the closest predictions above and below it.
double AdaptController::search_step(const FrameSituation& s, const CostPredictor& p, Knobs k, double aim) const {
  double s_fast = -1, t_fast = 0, s_slow = -1, t_slow = 0;  // fast: predicted below the aim
  double step = k.step_factor;
  const double lo = 0.5 * config_.min_step, hi = 2.0 * config_.max_step;
  for (int it = 0; it < config_.iterations; ++it) {
    k.step_factor = step;
    double t = p.predict_ms(s, k).value_or(aim);
    if (t <= aim && t >= (1.0 - config_.tolerance) * aim) return step;  // one-sided: never above
    if (t < aim && (s_fast < 0 || step < s_fast)) s_fast = step, t_fast = t;
    if (t > aim && (s_slow < 0 || step > s_slow)) s_slow = step, t_slow = t;
    double next;
    if (s_fast < 0) {
      next = s_slow * t_slow / aim;
    } else if (s_slow < 0) {
      next = s_fast * t_fast / aim;
    } else {
      double q_fast = 1.0 / s_fast, q_slow = 1.0 / s_slow;
      double q = q_slow + (q_fast - q_slow) * (t_slow - aim) / std::max(t_slow - t_fast, 1e-9);
      next = 1.0 / std::max(q, 1e-6);
    }
    next = std::clamp(next, lo, hi);
    if (std::fabs(next - step) < 1e-4 * step) break;
    step = next;
    if (step <= lo || step >= hi) {
      k.step_factor = step;
      // Out of range either way: the clamp below decides.
      return step;
    }
  }
  // Not converged: the finest step tried that is predicted below the aim, if any.
  if (s_fast > 0 && (step < s_fast)) {
    k.step_factor = step;
    if (p.predict_ms(s, k).value_or(aim) > aim) return s_fast;
  }
  return step;
}

Knobs AdaptController::plan(AdaptMode mode, const FrameSituation& s, const CostPredictor& predictor) {
  const AdaptConfig& c = config_;
  Knobs k;
  k.foveation_level = s.default_level;
  if (mode == AdaptMode::none) {
    k.step_factor = c.none_step;
    return k;
  }
  if (!started_) {
    k.step_factor = std::clamp(c.start_step, c.min_step, c.max_step);
    return k;
  }
  const double target = c.target_ms;
  if (mode == AdaptMode::two_pass) {
    // A quarter of the last frame's sampling (thesis 4.5): four times its step.
    k.step_factor = std::clamp(4.0 * last_.step_factor, c.min_step, 4.0 * c.max_step);
    return k;
  }
  if (mode == AdaptMode::last_frame || !predictor.trained()) {
    double aim = c.last_frame_aim * target;
    k.step_factor = last_.step_factor * last_ms_ / aim;
    k.step_factor = std::clamp(k.step_factor, std::max(c.min_step, c.finer_limit * last_.step_factor), c.max_step);
    return k;
  }

  // Predictive. A frame whose work at the last knobs jumps by r > 1.5x (a transfer-function
  // switch, a fast zoom) is one the model has not measured: its cost per unit there is a guess,
  // so it aims lower, by r^(1/4) up to 1.25x; the next frame, measured, corrects it. (With the
  // cost model of 16^3 blocks the haze switch of the Mandelbulb sequence cost 2.4x its
  // prediction and this margin was sqrt(r) up to 1.7x; counting the renderer's 4^3 blocks, the
  // same frame was predicted within 4%, and the wide margin only cost a frame at 0.57 T.)
  double aim = aim_ms();
  planned_jump_ = false;
  bool dropped = false;  // the work at the last knobs fell by more than 1.5x (a switch to something cheap)
  if (last_work_ > 0) {
    double r = CostPredictor::work(s, last_) / last_work_;
    if (r > 1.5) {
      aim /= std::min(1.25, std::pow(r, 0.25));
      planned_jump_ = true;
    } else if (c.drop_margin > 1.0 && r < 1.0 / 1.5) {
      // The mirror image (opt-in in session 10, the default since session 11): the damping's 20%
      // per frame, and at a resolution step up the hold, left the switch frame at 0.25-0.62 T (the
      // sequences' switch from haze back to default, the largest single frame of every run).
      // Here the model decides, below the aim by drop_margin: on the 83 logged dense frames whose
      // work fell this way it was within 0.99x (median) and 1.13x (p90) of the measured time,
      // on the 27 foveated ones 1.11x and 1.57x, those at 0.2-0.4 T where a few ms of fixed
      // passes are a large share (docs/benchmarks/adapt.md "Session 10" and "Session 11").
      aim /= c.drop_margin;
      planned_jump_ = true;
      dropped = true;
    }
  }
  auto predicted = [&](const Knobs& q) { return predictor.predict_ms(s, q).value_or(aim); };
  // The last frame as evidence: when this frame's work at the last knobs is about the last
  // frame's (nothing visible changed), the finest step its measured time says fits the aim.
  // Two extrapolations of it. evidence_step takes time proportional to 1 / step: an
  // overestimate for a finer step, since the jumps and the rays' setup do not grow with it
  // (on 3193 logged pairs of frames 15% or more finer, the measured time was 0.83x what it said
  // on the geometric mean and over it in 2%; docs/benchmarks/adapt.md "Session 10"); kept for the
  // escape from a pessimistic model below (apply_evidence), where only a safe bound will do.
  // work_evidence_step (since session 10) scales the last frame's time along the cost model's
  // own work, rays x (samples per ray / step + jumps + setup): within 1.3% on the geometric mean
  // of the 198 pairs 1.35x or more finer (1/step: 0.70x), so after a switch to cheaper work the damping
  // no longer takes four or five frames well below T to come back; the model must agree too.
  double evidence_step = -1;
  bool was_late = false;  // the last frame, at about this work, went over T: sample no finer
  if (last_work_ > 0 && last_ms_ > 0) {
    double ratio = CostPredictor::work(s, last_) / last_work_;
    if (ratio > 0.85 && ratio < 1.18) {
      evidence_step = last_.step_factor * last_ms_ * ratio / aim;
      was_late = last_ms_ * ratio > target;
    }
  }
  auto work_evidence_step = [&](const Knobs& q) {
    if (evidence_step <= 0) return -1.0;
    const CoverageLevel& l = level_of(s, q);
    const double rays = rays_cast(s, q);
    if (!(rays > 0) || !(l.samples_per_ray > 0)) return -1.0;
    // rays x (spr x units / step + jumps + setup) = aim x last_work / last_ms, solved for the step.
    const double per_ray = aim * last_work_ / last_ms_ / rays - l.jumps_per_ray - CostPredictor::kRaySetupUnits;
    // <= 0: not even the coarsest step fits
    return per_ray > 0 ? l.samples_per_ray * CostPredictor::sample_units(s, q) / per_ray : -1.0;
  };
  auto finest_step = [&](const Knobs& q) {
    double floor = c.min_step;
    if (dropped) return floor;  // the model's word, with the drop margin on the aim
    const bool same = q.resolution_scale == last_.resolution_scale && q.foveation_level == last_.foveation_level;
    const bool denser = q.resolution_scale > last_.resolution_scale || q.foveation_level > last_.foveation_level;
    if (same) {
      // Damping (4.4.1) applies when sampling gets finer, coarser steps are taken at once: at
      // most finer_limit per frame on the model's word alone (a model that underestimates a
      // configuration it has not measured must not cost a lag); further only as far as the last
      // frame's measurement at the same work supports (the step is then the coarser of what the
      // model and the measurement say, so both must agree it fits).
      double damped = c.finer_limit * last_.step_factor;
      if (const double ev = c.work_evidence ? work_evidence_step(q) : evidence_step; ev > 0) damped = std::min(damped, ev);
      if (was_late) damped = last_.step_factor;
      floor = std::max(floor, damped);
    } else if (!denser) {
      // A lower resolution or sparser mask: the step may get finer by the damping, or as far as
      // the last frame's time scaled along the work with the fewer rays supports (since session
      // 11; the model must agree too). By the damping alone the drift back from the 1.4 mask to
      // the default cast the foveated run's frames at 0.52-0.55 T (0.8x the step on fewer rays).
      double damped = c.finer_limit * last_.step_factor;
      if (const double ev = c.work_evidence ? work_evidence_step(q) : -1.0; ev > 0) damped = std::min(damped, ev);
      floor = std::max(floor, was_late ? last_.step_factor : damped);
    } else if (was_late) {
      floor = std::max(floor, last_.step_factor);
    } else {
      // A finer resolution or denser mask: more rays than the last frame measured, so not finer on
      // the model's word alone - but as far as the last frame's time scaled along the work (which
      // counts the new rays) supports; else hold the step. Holding it regardless left the
      // foveated run's first frame (seeded on the default mask) and the frame after the switch
      // back to the default function at 0.49 and 0.66 T on the 1.4 mask (session 11).
      const double ev = c.work_evidence ? work_evidence_step(q) : -1.0;
      floor = std::max(floor, ev > 0 ? std::min(ev, last_.step_factor) : last_.step_factor);
    }
    return floor;
  };
  auto solve = [&](Knobs q) {
    q.step_factor = last_.step_factor;
    double st = search_step(s, predictor, q, aim);
    q.step_factor = std::clamp(st, finest_step(q), c.max_step);
    return q;
  };

  // When nothing visible changed since the last frame, its measured time is evidence against a
  // pessimistic model too: at the same resolution and mask, never sample coarser than it says
  // fits. This keeps a model that extrapolates pessimistically to unseen steps from holding the
  // step where it is (seen on the Mandelbulb sequence: the step stayed at 3.6 for 12 frames at
  // 55% of T); a switch it can see is left to the model. Only well below the aim: an escape from
  // a stuck model, not fine tuning on one noisy frame. Applied before the resolution and mask
  // logic (a stuck model must not lower them) and again to what it settled on.
  auto apply_evidence = [&](Knobs q) {
    if (evidence_step > 0 && q.resolution_scale == last_.resolution_scale &&
        q.foveation_level == last_.foveation_level && evidence_step < 0.85 * last_.step_factor &&
        evidence_step < q.step_factor) {
      q.step_factor = std::clamp(evidence_step, finest_step(q), c.max_step);
    }
    return q;
  };

  // Foveation level: the default, or - when it cannot hold the aim at the coarsest step - a
  // sparser one; when it is idle at denser_mask_step or finer, a denser one (one level per frame).
  k.resolution_scale = s.dense ? std::min(1.0, last_.resolution_scale + (was_late ? 0.0 : c.resolution_quantum)) : 1.0;
  if (!c.resolution_knob || !s.dense) k.resolution_scale = 1.0;
  if (!s.dense && c.foveation_knob && s.levels.size() > 1) {
    int lvl = std::clamp(last_.foveation_level, 0, static_cast<int>(s.levels.size()) - 1);
    k.foveation_level = lvl;
    Knobs q = apply_evidence(solve(k));
    if (q.step_factor >= c.max_step && predicted(q) > aim) {
      // Levels are ordered by density scale: lower index = fewer rays.
      while (lvl > 0) {
        --lvl;
        Knobs r = k;
        r.foveation_level = lvl;
        r = solve(r);
        q = r;
        if (predicted(r) <= aim) break;
      }
    } else if (q.step_factor <= c.denser_mask_step * 1.0001 && lvl + 1 < static_cast<int>(s.levels.size()) &&
               !was_late) {
      Knobs r = k;
      r.foveation_level = lvl + 1;
      r = solve(r);
      if (predicted(r) <= aim) q = r;
    } else if ((lvl < s.default_level && !was_late) ||
               (lvl > s.default_level && q.step_factor > 2.0 * c.denser_mask_step)) {
      // Drift back to the default mask when it fits: from a sparser one unless the last frame was
      // late (that would sample finer: more rays at the same step), from a denser
      // one only once its step has grown past twice denser_mask_step (hysteresis; fewer rays at
      // the same step while the budget is there would sample coarser for nothing).
      Knobs r = k;
      r.foveation_level = lvl + (s.default_level > lvl ? 1 : -1);
      r = solve(r);
      if (predicted(r) <= aim && r.step_factor < c.max_step) q = r;
    }
    return apply_evidence(q);
  }
  if (s.dense && c.resolution_knob && !was_late && k.resolution_scale < 1.0) {
    // Back to full resolution at once when the model says it fits at the held step (after the
    // haze part of the Mandelbulb sequence one quantum per frame left three frames at 0.35-0.47 T).
    Knobs full = k;
    full.resolution_scale = 1.0;
    full = solve(full);
    if (predicted(full) <= aim) k.resolution_scale = 1.0;
  }
  Knobs q = apply_evidence(solve(k));
  if (s.dense && c.resolution_knob) {
    // Image space only once ray space is exhausted (the thesis found ray-space adaption the
    // better image, 4.5.6): lower the resolution in quanta until the aim is met.
    while (q.step_factor >= c.max_step && predicted(q) > aim && q.resolution_scale > c.min_resolution + 1e-9) {
      q.resolution_scale = std::max(c.min_resolution, q.resolution_scale - c.resolution_quantum);
      q = solve(q);
    }
    // Stepping the resolution up was only allowed if the step did not have to be coarsened
    // past the maximum for it; otherwise stay at the last resolution.
    if (q.resolution_scale > last_.resolution_scale && predicted(q) > aim) {
      Knobs r = q;
      r.resolution_scale = last_.resolution_scale;
      q = solve(r);
    }
  }
  return apply_evidence(q);
}

std::optional<Knobs> AdaptController::second_pass(const FrameSituation& s, const Knobs& first, double first_ms) const {
  (void)s;
  const double target = config_.last_frame_aim * config_.target_ms;
  if (!(first_ms < 0.5 * target)) return std::nullopt;
  Knobs k = first;
  // The budget left, with time proportional to the sampling rate.
  k.step_factor = first.step_factor * first_ms / std::max(target - first_ms, 1e-6);
  k.step_factor = std::clamp(k.step_factor, config_.min_step, config_.max_step);
  if (k.step_factor >= first.step_factor) return std::nullopt;
  return k;
}

void AdaptController::seed(const Knobs& shown, double frame_ms, double work) {
  if (!(frame_ms > 0)) return;
  last_ = shown;
  last_ms_ = frame_ms;
  last_work_ = work;
  started_ = true;
}

std::optional<Knobs> AdaptController::prime_plan(AdaptMode mode, const FrameSituation& s, const CostPredictor& predictor) {
  if (!started_) return std::nullopt;
  const Knobs k = plan(mode, s, predictor);
  planned_jump_ = false;  // not a frame the margin will see
  if (k.foveation_level == last_.foveation_level && k.resolution_scale == last_.resolution_scale) return std::nullopt;
  return k;
}

void AdaptController::observe(const Knobs& shown, double frame_ms, std::optional<double> predicted_ms, double work) {
  last_ = shown;
  last_ms_ = frame_ms;
  last_work_ = work;
  started_ = true;
  // A frame whose work jumped is the model meeting something new, not the noise the margin is for.
  const bool jumped = planned_jump_;
  planned_jump_ = false;
  // Nor are the first frames', while the regressor has seen only a few (on the Mandelbulb run
  // their +-30% errors held the aim at 0.6 T for the next 12 frames; a shorter window than 24
  // instead left 7% of the unit test's frames over T).
  ++observed_;
  if (predicted_ms && *predicted_ms > 0 && frame_ms > 0 && !jumped && observed_ > config_.margin_learning_frames) {
    ratios_.push_back(frame_ms / *predicted_ms);
    while (static_cast<int>(ratios_.size()) > config_.margin_window) ratios_.pop_front();
  }
}

}  // namespace gazecast::renderer
