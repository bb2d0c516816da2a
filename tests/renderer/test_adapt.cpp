// Unit tests of the frame-time adaption (issue 15), no GPU: KRLS learns a known non-linear
// function, the cost model's probe march against analytic path lengths, and the controller
// holding a simulated cost model through a jump it can see (a transfer-function change) and
// one it cannot (the machine slowing down).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "gazecast/renderer/adapt.hpp"
#include "gazecast/renderer/cost_model.hpp"
#include "gazecast/renderer/krls.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gr = gazecast::renderer;

namespace {

double rmse(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s / static_cast<double>(a.size()));
}

}  // namespace

TEST(AdaptKrls, LearnsANonLinearFunctionWithTheThesisParameters) {
  // A bump plus a ridge on [0, 100]^2 (the feature scale the thesis' gamma is meant for).
  auto f = [](double x, double y) {
    return 40.0 * std::exp(-((x - 60) * (x - 60) + (y - 35) * (y - 35)) / 900.0) + 0.004 * x * y + 10.0 * std::sin(y / 25.0);
  };
  gr::Krls krls({0.00025, 0.006, 1000});
  gr::LinearRls lin(3, 1.0);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 100);
  for (int i = 0; i < 400; ++i) {
    double x = u(rng), y = u(rng);
    krls.train({x, y}, f(x, y));
    lin.train({x, y, 1.0}, f(x, y));
  }
  std::vector<double> truth, by_krls, by_linear;
  for (int i = 0; i < 300; ++i) {
    double x = u(rng), y = u(rng);
    truth.push_back(f(x, y));
    by_krls.push_back(krls.predict({x, y}));
    by_linear.push_back(lin.predict({x, y, 1.0}));
  }
  double range = *std::max_element(truth.begin(), truth.end()) - *std::min_element(truth.begin(), truth.end());
  double e_krls = rmse(truth, by_krls), e_lin = rmse(truth, by_linear);
  EXPECT_LT(e_krls, 0.03 * range) << "KRLS RMSE " << e_krls << " of range " << range;
  EXPECT_LT(e_krls, 0.25 * e_lin) << "KRLS " << e_krls << " vs the best plane " << e_lin;
  // Sparse: the ALD test keeps far fewer entries than samples.
  EXPECT_LT(krls.dictionary_size(), 100u);
  EXPECT_GT(krls.dictionary_size(), 3u);
  EXPECT_EQ(krls.samples(), 400u);
}

TEST(AdaptKrls, ReproducesItsTrainingPointsAndIsZeroUntrained) {
  gr::Krls k;
  EXPECT_EQ(k.predict({1.0, 2.0}), 0.0);
  // Points far apart (distance 300: kernel e^-22) join the dictionary and are fitted exactly.
  k.train({0, 0}, 5.0);
  k.train({300, 0}, -2.0);
  k.train({0, 300}, 7.0);
  EXPECT_EQ(k.dictionary_size(), 3u);
  EXPECT_NEAR(k.predict({0, 0}), 5.0, 1e-6);
  EXPECT_NEAR(k.predict({300, 0}), -2.0, 1e-6);
  EXPECT_NEAR(k.predict({0, 300}), 7.0, 1e-6);
}

TEST(AdaptLinearRls, RecoversALinearModel) {
  gr::LinearRls lin(3, 1.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-5, 5);
  for (int i = 0; i < 50; ++i) {
    double a = u(rng), b = u(rng);
    lin.train({a, b, 1.0}, 3.0 * a - 2.0 * b + 0.5);
  }
  EXPECT_NEAR(lin.predict({1.0, 1.0, 1.0}), 1.5, 1e-3);
  EXPECT_NEAR(lin.predict({-2.0, 4.0, 1.0}), -13.5, 1e-3);
}

TEST(AdaptCostModel, ProbeSamplesFollowPathLengthThroughAUniformBox) {
  // A uniform box with a transparent-ish function: no termination, every probe samples the
  // whole chord, so samples = chord / base step.
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 32, 128);
  auto m = gr::VolumeCostModel::create(v);
  m.set_transfer_function(gr::constant_transfer_function({1, 1, 1, 0.001f}));
  gr::Camera cam;
  cam.azimuth_deg = 0;
  cam.elevation_deg = 0;
  cam.distance = 3;
  std::vector<gr::ProbeRay> centre{{32.0f, 32.0f, 1.0f}};
  auto e = m.estimate(cam, 64, 64, centre);
  // The centre ray crosses the unit cube along z: length 1; base step 1/64.
  EXPECT_NEAR(e.box_depth, 1.0, 1e-6);
  EXPECT_NEAR(e.samples_per_ray, 1.0 / m.base_step(), 0.5);
  EXPECT_EQ(e.hit_fraction, 1.0);
  // A per-ray step factor of 2 halves the samples.
  std::vector<gr::ProbeRay> coarse{{32.0f, 32.0f, 2.0f}};
  EXPECT_NEAR(m.estimate(cam, 64, 64, coarse).samples_per_ray, 0.5 / m.base_step(), 0.5);
  // An opaque function terminates early: alpha 0.5 per base step passes 0.99 after 7 steps.
  m.set_transfer_function(gr::constant_transfer_function({1, 1, 1, 0.5f}));
  auto opaque = m.estimate(cam, 64, 64, centre);
  EXPECT_LT(opaque.samples_per_ray, 12.0);
  EXPECT_GT(opaque.samples_per_ray, 4.0);
  // Without early termination the whole chord again.
  EXPECT_NEAR(m.estimate(cam, 64, 64, centre, false).samples_per_ray, 1.0 / m.base_step(), 0.5);
  // A fully transparent function empties every block: nothing to sample.
  m.set_transfer_function(gr::constant_transfer_function({1, 1, 1, 0.0f}));
  EXPECT_EQ(m.estimate(cam, 64, 64, centre).samples_per_ray, 0.0);
  // A probe that misses the box.
  std::vector<gr::ProbeRay> corner{{0.5f, 0.5f, 1.0f}};
  cam.distance = 20;
  EXPECT_EQ(m.estimate(cam, 64, 64, corner).hit_fraction, 0.0);
}

// A probe's own termination alpha (the foveated renderer's coarse rays stop at 0.95, its fovea's
// at the frame's 0.99): through a uniform box of alpha a per base step a ray stops after
// log(1 - alpha) / log(1 - a) base steps, by its own alpha where it has one (>= 0), by the
// estimate's otherwise, and not at all without early termination.
TEST(AdaptCostModel, EachProbeStopsAtItsOwnTerminationAlpha) {
  auto v = gr::make_synthetic(gr::SyntheticKind::uniform, 128, 128);
  auto m = gr::VolumeCostModel::create(v);
  const float a = 0.05f;
  m.set_transfer_function(gr::constant_transfer_function({1, 1, 1, a}));
  gr::Camera cam;
  cam.azimuth_deg = 0;
  cam.elevation_deg = 0;
  cam.distance = 3;
  auto steps_to = [&](double alpha) { return std::log(1.0 - alpha) / std::log(1.0 - a); };
  auto samples = [&](float own_alpha, float frame_alpha, bool early = true) {
    std::vector<gr::ProbeRay> p{{64.0f, 64.0f, 1.0f, own_alpha}};
    return m.estimate(cam, 128, 128, p, early, frame_alpha).samples_per_ray;
  };
  // The model marches a voxel (two base steps) at a time: within one march of the analytic count.
  EXPECT_NEAR(samples(-1.0f, 0.99f), steps_to(0.99), 2.0) << "no alpha of its own: the estimate's";
  EXPECT_NEAR(samples(0.95f, 0.99f), steps_to(0.95), 2.0) << "its own, coarser than the frame's";
  EXPECT_NEAR(samples(0.99f, 0.95f), steps_to(0.99), 2.0) << "its own, finer than the frame's";
  EXPECT_LT(samples(0.95f, 0.99f), 0.75 * samples(-1.0f, 0.99f));
  // Two probes, one of each: their mean.
  std::vector<gr::ProbeRay> both{{64.0f, 64.0f, 1.0f, 0.95f}, {64.0f, 64.0f, 1.0f, -1.0f}};
  EXPECT_NEAR(m.estimate(cam, 128, 128, both, true, 0.99f).samples_per_ray,
              0.5 * (samples(0.95f, 0.99f) + samples(-1.0f, 0.99f)), 1e-9);
  // Without early termination no probe stops: the whole chord (one world unit) for every alpha.
  EXPECT_NEAR(samples(0.95f, 0.99f, false), 1.0 / m.base_step(), 0.5);
}

namespace {

// A simulated renderer: the true cost per unit of work depends non-linearly on the step (a
// per-sample overhead that does not shrink with the step) and on a hidden machine speed.
struct SimulatedFrame {
  double samples_per_ray = 40;   // what the cost model sees (changes with the "transfer function")
  double hidden_slowdown = 1.0;  // what it cannot see
};

// The simulated machine: its own work count (rays x (samples per ray at the step + jumps + 2
// setup)), not the predictor's (CostPredictor::work weighs a ray's setup differently), so the
// regressors meet a cost they do not model exactly.
double true_ms(const gr::FrameSituation& s, const gr::Knobs& k, double slowdown, double noise) {
  const gr::CoverageLevel& l = s.levels[static_cast<std::size_t>(k.foveation_level)];
  const double rays = l.rays * (s.dense ? k.resolution_scale * k.resolution_scale : 1.0);
  double work = rays * (l.samples_per_ray / k.step_factor + l.jumps_per_ray + 2.0);
  double sigma_ns = 30.0 * (1.0 + 0.4 / k.step_factor);
  return (2.0 + sigma_ns * work * 1e-6) * slowdown * noise;
}

struct RunResult {
  std::vector<double> ms, step;
};

// The machine's noise: normal around 1 of sd `sd`, and with probability `preempt_p` a frame that lost
// a core for part of its time (x 1 to 1.6, uniform), as the logged runs' tail (docs/benchmarks/adapt.md).
struct SimNoise {
  double sd = 0.02;
  double preempt_p = 0;
  unsigned seed = 11;
};

RunResult simulate(gr::AdaptMode mode, double target, int frames, int jump_at, int slow_at,
                   gr::PredictorKind kind = gr::PredictorKind::krls, SimNoise sn = {},
                   gr::AdaptConfig cfg = gr::AdaptConfig{}) {
  cfg.target_ms = target;
  gr::AdaptController ctl(cfg);
  gr::CostPredictor pred(kind);
  std::mt19937 rng(sn.seed);
  std::normal_distribution<double> base_noise(1.0, sn.sd);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto noise = [&](std::mt19937& g) {
    double f = std::max(0.3, base_noise(g));
    if (sn.preempt_p > 0 && u(g) < sn.preempt_p) f *= 1.0 + 0.6 * u(g);
    return f;
  };
  RunResult out;
  for (int i = 0; i < frames; ++i) {
    gr::FrameSituation s;
    double spr = i >= jump_at ? 160.0 : 40.0;  // a transfer-function change: 4x the samples
    s.levels = {{1.0, 65536.0, spr}};
    s.dense = true;
    s.box_depth = 1.2;
    s.hit_fraction = 0.8;
    s.azimuth_deg = 3.0 * i;
    double slow = i >= slow_at ? 1.4 : 1.0;
    gr::Knobs k = ctl.plan(mode, s, pred);
    auto predicted = pred.predict_ms(s, k);
    double ms = true_ms(s, k, slow, noise(rng));
    if (mode == gr::AdaptMode::two_pass) {
      if (auto k2 = ctl.second_pass(s, k, ms)) {
        ms += true_ms(s, *k2, slow, noise(rng));
        k = *k2;
      }
    }
    pred.train(s, k, ms);
    ctl.observe(k, ms, predicted, gr::CostPredictor::work(s, k));
    out.ms.push_back(ms);
    out.step.push_back(k.step_factor);
    if (std::getenv("ADAPT_DEBUG") && mode == gr::AdaptMode::predictive) std::printf("%d ms %.1f pred %.1f step %.3f aim %.1f\n", i, ms, predicted.value_or(-1), k.step_factor, ctl.aim_ms());
  }
  return out;
}

}  // namespace

class AdaptControllerByPredictor : public ::testing::TestWithParam<gr::PredictorKind> {};

// KRLS (the thesis') and the combined predictor (the default) both steer it.
TEST_P(AdaptControllerByPredictor, PredictiveHoldsTheTargetThroughAVisibleJump) {
  const double target = 100.0;
  const int jump = 80, slow = 160, frames = 240;
  const gr::PredictorKind kind = GetParam();
  auto none = simulate(gr::AdaptMode::none, target, frames, jump, slow, kind);
  auto pred = simulate(gr::AdaptMode::predictive, target, frames, jump, slow, kind);
  auto last = simulate(gr::AdaptMode::last_frame, target, frames, jump, slow, kind);
  auto two = simulate(gr::AdaptMode::two_pass, target, frames, jump, slow, kind);
  // The simulation is one where no adaption misses by 2x or more.
  EXPECT_GT(*std::max_element(none.ms.begin(), none.ms.end()), 2.0 * target);
  // Predictive, once it has seen 20 frames: close to the target and rarely over it, also on the
  // frame of the jump (it sees the samples per ray quadruple before drawing).
  int over = 0, n = 0;
  double se = 0, max_over = 0;
  for (int i = 20; i < frames; ++i) {
    if (i >= slow && i < slow + 10) continue;  // the hidden slowdown: allowed to re-learn
    ++n;
    se += (pred.ms[i] - target) * (pred.ms[i] - target);
    over += pred.ms[i] > target;
    max_over = std::max(max_over, pred.ms[i] - target);
  }
  EXPECT_LE(std::sqrt(se / n), 0.10 * target);
  EXPECT_LE(max_over, 0.25 * target) << "frame of the jump: " << pred.ms[jump];
  EXPECT_LE(static_cast<double>(over) / n, 0.05);
  // Last-frame cannot see the jump: its jump frame is about 4x its previous frame.
  EXPECT_GT(last.ms[jump], 2.0 * target);
  EXPECT_LT(pred.ms[jump], 1.25 * target);
  // The step follows the work: about 4x coarser after the jump.
  double before = pred.step[jump - 5], after = pred.step[jump + 20];
  EXPECT_GT(after / before, 2.5);
  // After the hidden slowdown it is back within the band in 10 frames.
  for (int i = slow + 10; i < frames; ++i) EXPECT_LT(pred.ms[i], 1.25 * target) << "frame " << i;
  // Two-pass pays a first pass: a coarser mean step than predictive.
  double ms_pred = 0, ms_two = 0;
  for (int i = 20; i < frames; ++i) {
    ms_pred += pred.step[i];
    ms_two += two.step[i];
  }
  EXPECT_GT(ms_two, ms_pred);
}

INSTANTIATE_TEST_SUITE_P(Kinds, AdaptControllerByPredictor,
                         ::testing::Values(gr::PredictorKind::krls, gr::PredictorKind::combined, gr::PredictorKind::geometric),
                         [](const auto& param_info) { return std::string(gr::to_string(param_info.param)); });

// The margin on a noisy machine (predictive mode, the combined predictor, a 4x jump in work at
// frame 100, six seeds pooled, the first 20 frames left out): frames over T, RMSE, median frame.
struct NoisyHold {
  double over = 0, rmse = 0, median = 0;
};
NoisyHold hold_on_noise(const gr::AdaptConfig& cfg, SimNoise sn = {0.06, 0.05, 0}) {
  const double target = 100.0;
  std::vector<double> frames;
  int over = 0;
  double se = 0;
  for (unsigned seed : {3u, 5u, 7u, 13u, 17u, 19u}) {
    auto r = simulate(gr::AdaptMode::predictive, target, 200, 100, 1 << 30, gr::PredictorKind::combined, {sn.sd, sn.preempt_p, seed}, cfg);
    for (std::size_t i = 20; i < r.ms.size(); ++i) {
      frames.push_back(r.ms[i] / target);
      over += r.ms[i] > target;
      se += (r.ms[i] - target) * (r.ms[i] - target);
    }
  }
  const double n = static_cast<double>(frames.size());
  std::sort(frames.begin(), frames.end());
  return {over / n, std::sqrt(se / n) / target, frames[frames.size() / 2]};
}

TEST(AdaptController, TheMarginHoldsFivePercentOverOnANoisyMachineWithoutWastingTheBudget) {
  // 5% jitter and 2% of frames preempted: the default margin keeps <= 5% of frames over T with
  // the median frame at 0.89 T or above. Too narrow a margin (z 1.5) leaves 6-7% over; too wide
  // (z 2) puts the median frame at 0.88 T; the earlier 1.75 over 24 frames left 5.6% over.
  const NoisyHold h = hold_on_noise(gr::AdaptConfig{}, {0.05, 0.02, 0});
  std::printf("default margin: %.1f%% over, RMSE %.1f%% of T, median frame %.3f T\n", 100 * h.over, 100 * h.rmse, h.median);
  EXPECT_LE(h.over, 0.05);
  EXPECT_GE(h.median, 0.89);
  // Heavier noise (6% jitter, 5% preempted) widens the margin with it: still near T's tail, not at
  // the floor of 0.6 T. 5% over is not asked there: with 5% of frames preempted by up to 1.6x no
  // margin that keeps the median near T can hold it (the six seeds give 7.9% over), so the bound
  // is 10%, twice the target, and the test asks that the median frame moved down, not up.
  const NoisyHold heavy = hold_on_noise(gr::AdaptConfig{}, {0.06, 0.05, 0});
  std::printf("heavier noise: %.1f%% over, RMSE %.1f%% of T, median frame %.3f T\n", 100 * heavy.over, 100 * heavy.rmse,
              heavy.median);
  EXPECT_LT(heavy.median, h.median);
  EXPECT_GT(heavy.median, 0.8);
  EXPECT_LE(heavy.over, 0.10);
}

TEST(AdaptPredictor, GeometricIsTheMeanAndCombinedWeighsEachByItsRecentErrors) {
  gr::CostPredictor p(gr::PredictorKind::combined);
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  EXPECT_FALSE(p.predict_ms(s, {1.0, 1.0, 0}).has_value()) << "nothing before the first frame";
  // Frames whose time is not proportional to the work: the two regressors disagree a little.
  // Each one's error on a frame is taken before it learns that frame (what a plan would have seen).
  std::vector<double> ek, el;
  for (int i = 0; i < 12; ++i) {
    s.levels[0].samples_per_ray = 20.0 + 5.0 * i;
    gr::Knobs k{1.0 + 0.1 * i, 1.0, 0};
    const double ms = 5.0 + 0.002 * gr::CostPredictor::work(s, k) * 1e-3;
    if (i > 0) {
      ek.push_back(std::log(ms / p.predict_ms(s, k, gr::PredictorKind::krls).value()));
      el.push_back(std::log(ms / p.predict_ms(s, k, gr::PredictorKind::linear).value()));
    }
    p.train(s, k, ms);
  }
  s.levels[0].samples_per_ray = 60.0;
  const gr::Knobs k{1.5, 0.75, 0};
  const double a = p.predict_ms(s, k, gr::PredictorKind::krls).value();
  const double b = p.predict_ms(s, k, gr::PredictorKind::linear).value();
  EXPECT_GT(std::fabs(a - b), 1e-6 * a) << "the test needs two different predictions";
  EXPECT_NEAR(p.predict_ms(s, k, gr::PredictorKind::geometric).value(), std::sqrt(a * b), 1e-9 * a);
  // Inverse mean squared log error over the last 8 frames, each plus 1e-3.
  double mk = 0, ml = 0;
  for (std::size_t i = ek.size() - 8; i < ek.size(); ++i) mk += ek[i] * ek[i] / 8, ml += el[i] * el[i] / 8;
  const double w = (1 / (mk + 1e-3)) / (1 / (mk + 1e-3) + 1 / (ml + 1e-3));
  EXPECT_NEAR(p.krls_weight(), w, 1e-9);
  EXPECT_NEAR(p.predict_ms(s, k).value(), std::pow(a, w) * std::pow(b, 1 - w), 1e-9 * a);
  EXPECT_EQ(p.kind(), gr::PredictorKind::combined);
  EXPECT_EQ(gr::parse_predictor_kind("combined").value(), gr::PredictorKind::combined);
  EXPECT_EQ(gr::parse_predictor_kind("geometric").value(), gr::PredictorKind::geometric);
  auto bad = gr::parse_predictor_kind("mean");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("combined"), std::string::npos);
  // Until 4 errors are known the two count the same.
  gr::CostPredictor q(gr::PredictorKind::combined);
  for (int i = 0; i < 4; ++i) q.train(s, {1.0 + 0.2 * i, 1.0, 0}, 10.0 + i);
  EXPECT_EQ(q.krls_weight(), 0.5);
}

// The cost per unit of work follows the view direction (a side of the volume that costs more per
// sample), which KRLS sees through its azimuth features and the linear model cannot: the
// weighted combination leans on KRLS and predicts better than the plain geometric mean.
TEST(AdaptPredictor, CombinedLeansOnTheRegressorThatHasBeenRight) {
  gr::CostPredictor p(gr::PredictorKind::combined);
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  s.dense = true;
  s.box_depth = 1.2;
  s.hit_fraction = 0.8;
  double err_combined = 0, err_geometric = 0;
  int n = 0;
  for (int i = 0; i < 160; ++i) {
    s.azimuth_deg = 9.0 * i;  // 2.5 turns, 40 frames a turn
    s.levels[0].samples_per_ray = 40.0 + 10.0 * std::sin(0.37 * i);
    const gr::Knobs k{1.0 + 0.5 * std::sin(0.23 * i) * std::sin(0.23 * i), 1.0, 0};
    const double per_unit = 4e-6 * (1.0 + 0.6 * std::sin(s.azimuth_deg * 3.14159265358979 / 180.0));
    const double ms = per_unit * gr::CostPredictor::work(s, k);
    if (i >= 80) {
      err_combined += std::fabs(std::log(ms / p.predict_ms(s, k).value()));
      err_geometric += std::fabs(std::log(ms / p.predict_ms(s, k, gr::PredictorKind::geometric).value()));
      ++n;
    }
    p.train(s, k, ms);
  }
  const double krls_weight = p.krls_weight();
  std::printf("mean |log error| over the last 80 frames: combined %.4f, geometric %.4f; KRLS weight %.2f\n",
              err_combined / n, err_geometric / n, krls_weight);
  EXPECT_GT(krls_weight, 0.6);
  EXPECT_LT(err_combined, 0.8 * err_geometric);
}

namespace {

// 40 frames at full resolution (steps 0.5-2.4, samples per ray 10-50) timed by `truth`: what a run
// has learnt before its first frame below full resolution. Leaves the samples per ray at 40.
template <class Truth>
void train_at_full_resolution(gr::CostPredictor& p, gr::FrameSituation& s, const Truth& truth) {
  for (int i = 0; i < 40; ++i) {
    s.levels[0].samples_per_ray = 30.0 + 20.0 * std::sin(0.3 * i);
    gr::Knobs k{0.5 + 0.1 * (i % 20), 1.0, 0};
    p.train(s, k, truth(k));
  }
  s.levels[0].samples_per_ray = 40.0;
}

}  // namespace

// Time = a x work + b x rays (a per-ray cost the work does not count). Trained at full
// resolution only, the linear predictor must carry the per-ray part to a lower resolution: with
// a constant term beside the rays term (the same column while the resolution stays put) it
// split b x rays between the two and mispredicted the first frame at another resolution.
TEST(AdaptPredictor, LinearCarriesAPerRayCostToAnotherResolution) {
  gr::CostPredictor p(gr::PredictorKind::linear);
  gr::FrameSituation s;
  s.levels = {{1.0, 262144.0, 40.0, -1, 3.0}};
  auto truth = [&](const gr::Knobs& k) {
    const double rays = 262144.0 * k.resolution_scale * k.resolution_scale;
    return 4e-6 * gr::CostPredictor::work(s, k) + 1.2e-4 * rays;
  };
  train_at_full_resolution(p, s, truth);
  for (double res : {0.75, 0.5}) {
    gr::Knobs k{2.0, res, 0};
    EXPECT_NEAR(p.predict_ms(s, k).value() / truth(k), 1.0, 0.03) << "resolution " << res;
  }
}

// Session 12: a sample costs more at a lower resolution (its rays lie further apart), as
// resolution^-0.14..-0.41 in the logged dense runs; the work counts it
// (CostPredictor::kResolutionSampleExponent). A machine with that cost, learnt at full
// resolution only at several steps: both regressors predict its first frames at 0.75 and 0.5
// within 2%; with the samples counted alike at every resolution they were 7% and 16% low (what the
// MRI's switch to haze at resolution 0.75 met, among the rest).
TEST(AdaptPredictor, ALowerResolutionCostsMorePerSample) {
  gr::FrameSituation s;
  s.levels = {{1.0, 262144.0, 40.0, -1, 3.0}};
  auto truth = [&](const gr::Knobs& k) {
    const double rays = 262144.0 * k.resolution_scale * k.resolution_scale;
    const double samples = s.levels[0].samples_per_ray / k.step_factor * std::pow(k.resolution_scale, -0.3);
    return 4e-6 * rays * (samples + s.levels[0].jumps_per_ray + 2.0);
  };
  for (gr::PredictorKind kind : {gr::PredictorKind::linear, gr::PredictorKind::krls}) {
    gr::CostPredictor p(kind);
    train_at_full_resolution(p, s, truth);
    for (double res : {0.75, 0.5}) {
      gr::Knobs k{2.0, res, 0};
      EXPECT_NEAR(p.predict_ms(s, k).value() / truth(k), 1.0, 0.02) << gr::to_string(kind) << " resolution " << res;
    }
  }
}

// The error split of the accuracy targets: repeats of the same frames with a known log-normal
// noise; frames of very different cost must not add to it (only the spread within a frame counts).
TEST(AdaptNoise, PooledAndRobustSdRecoverAKnownNoise) {
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.03);
  std::vector<std::vector<double>> repeats;
  for (int i = 0; i < 300; ++i) {
    const double mean = 20.0 * std::exp(0.015 * i);  // 20 ms .. 1.8 s
    std::vector<double> r;
    for (int k = 0; k < 3; ++k) r.push_back(mean * std::exp(noise(rng)));
    repeats.push_back(r);
  }
  EXPECT_NEAR(gr::pooled_log_sd(repeats), 0.03, 0.003);
  EXPECT_NEAR(gr::pairwise_robust_log_sd(repeats), 0.03, 0.004);
  // Six frames disturbed by 1.5x once (another process preempting the raycast): the pooled sd
  // grows, the robust one hardly.
  for (int i = 0; i < 300; i += 50) repeats[static_cast<std::size_t>(i)][1] *= 1.5;
  EXPECT_GT(gr::pooled_log_sd(repeats), 0.04);
  EXPECT_NEAR(gr::pairwise_robust_log_sd(repeats), 0.03, 0.005);
  // A pass slowed by 1.3x as a whole (drift, not jitter): pooled sd grows, the pass-corrected
  // one stays at the jitter.
  std::vector<std::vector<double>> drift;
  for (int i = 0; i < 300; ++i) {
    const double mean = 20.0 * std::exp(0.015 * i);
    drift.push_back({mean * std::exp(noise(rng)) * 1.3, mean * std::exp(noise(rng)), mean * std::exp(noise(rng))});
  }
  EXPECT_GT(gr::pooled_log_sd(drift), 0.1);
  EXPECT_NEAR(gr::pass_corrected_log_sd(drift), 0.03, 0.004);
  // Frames seen once carry no noise information.
  EXPECT_EQ(gr::pooled_log_sd({{10.0}, {20.0}}), 0.0);
  EXPECT_NEAR(gr::model_error_sd(0.05, 0.03), 0.04, 1e-12);
  EXPECT_EQ(gr::model_error_sd(0.02, 0.03), 0.0);
  EXPECT_NEAR(gr::log_ratio_sd({100, 200, 50}, {100, 100, 100}), gr::sample_sd({0.0, std::log(2.0), std::log(0.5)}), 1e-12);
}

// The warm start (AdaptiveRenderer::prime): a frame measured before the first one shown is the
// controller's frame before - an unprimed controller draws its first frame at start_step, a
// seeded one plans it from the model and the measurement - and it is not noise for the margin.
TEST(AdaptController, ASeededFrameIsTheFrameBeforeButNotInTheMargin) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  gr::CostPredictor pred;
  const gr::Knobs start{1.0, 1.0, 0};
  // 25 ms at step 1 (time about 1 / step): a quarter of T.
  for (double step : {2.0, 0.5, 1.0}) pred.train(s, {step, 1.0, 0}, 25.0 / step);
  gr::AdaptController cold(cfg);
  EXPECT_EQ(cold.plan(gr::AdaptMode::predictive, s, pred).step_factor, cfg.start_step);
  gr::AdaptController warm(cfg);
  warm.seed(start, 25.0, gr::CostPredictor::work(s, start));
  const gr::Knobs k = warm.plan(gr::AdaptMode::predictive, s, pred);
  // The measured frame says step 1 takes 0.25 T: finer than the damping's 0.8 alone allows,
  // within the start aim.
  EXPECT_LT(k.step_factor, 0.8 * start.step_factor);
  EXPECT_LE(pred.predict_ms(s, k).value(), cfg.start_aim * cfg.target_ms * 1.0001);
  EXPECT_EQ(warm.aim_ms(), cfg.start_aim * cfg.target_ms) << "no ratio counted";
  // Last-frame goes by the seeded frame's time as by a shown one.
  gr::AdaptController last(cfg);
  last.seed(start, 25.0, gr::CostPredictor::work(s, start));
  EXPECT_NEAR(last.plan(gr::AdaptMode::last_frame, s, pred).step_factor,
              std::max(cfg.finer_limit, 25.0 / (cfg.last_frame_aim * cfg.target_ms)), 1e-9);
  // The margin's learning frames start with the first shown frame: after seeding, the first
  // margin_learning_frames observed ratios are still left out, so margin_window / 4 - 1 more are
  // too few for a margin (it needs margin_window / 4), and the aim stays at the start aim (with
  // one more: T / 1.2).
  for (int i = 0; i < cfg.margin_learning_frames; ++i) warm.observe(start, 100.0, 100.0, gr::CostPredictor::work(s, start));
  for (int i = 0; i < cfg.margin_window / 4 - 1; ++i) warm.observe(start, 120.0, 100.0, gr::CostPredictor::work(s, start));
  EXPECT_EQ(warm.aim_ms(), cfg.start_aim * cfg.target_ms);
  warm.observe(start, 120.0, 100.0, gr::CostPredictor::work(s, start));
  EXPECT_NEAR(warm.aim_ms(), cfg.target_ms / 1.2, 1e-9);
}

TEST(AdaptController, DampsSteppingToFinerSamplingButCoarsensAtOnce) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  gr::AdaptController ctl(cfg);
  gr::CostPredictor pred;
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  // Teach it a cost of about 10 ms per unit of 1/step (a trivially cheap frame at step 4). The
  // last frame did 1.3x this frame's work (the view changed): its time says nothing about this
  // one, so the model alone decides - at most 20% finer per frame. (Work that fell by more than
  // 1.5x is a switch to something cheap: the drop margin's, TheFrameOfASwitchToCheapWork...)
  gr::Knobs k{4.0, 1.0, 0};
  pred.train(s, k, 20.0);
  ctl.observe(k, 20.0, std::nullopt, 1.3 * gr::CostPredictor::work(s, k));
  gr::Knobs next = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_NEAR(next.step_factor, 0.8 * 4.0, 1e-9) << "at most 20% finer per frame";
  // A much heavier frame: coarser in one go, beyond 1.25x.
  s.levels = {{1.0, 65536.0, 400.0}};
  gr::Knobs coarse = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_GT(coarse.step_factor, 4.0 * 1.25);
  EXPECT_LE(coarse.step_factor, cfg.max_step);
  EXPECT_LE(pred.predict_ms(s, coarse).value(), ctl.aim_ms() * 1.03);
}

TEST(AdaptController, GoesFinerThanTheDampingOnlyAsFarAsTheLastMeasuredFrameSupports) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  gr::CostPredictor pred;
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  gr::Knobs k{4.0, 1.0, 0};
  pred.train(s, k, 20.0);
  // Same work as the last frame, measured at 20 ms with step 4: time proportional to 1 / step
  // says step 4 x 20 / aim fits; the model (trained on that frame) agrees about as far. (A
  // model that disagrees is overruled only when the measurement is well below the aim: the
  // next test.)
  gr::AdaptController ctl(cfg);
  ctl.observe(k, 20.0, std::nullopt, gr::CostPredictor::work(s, k));
  // Since session 10 the measured time is extrapolated along the cost model's work: rays x (40 /
  // step + 0 jumps + 2 setup) = aim / 20 ms x the work at step 4.
  const double per_ray = ctl.aim_ms() / 20.0 * (40.0 / 4.0 + gr::CostPredictor::kRaySetupUnits) - gr::CostPredictor::kRaySetupUnits;
  const double supported = 40.0 / per_ray;
  gr::Knobs next = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_LT(next.step_factor, 0.8 * 4.0) << "beyond the damping, on the measurement";
  EXPECT_GE(next.step_factor, supported - 1e-9) << "never finer than the measurement supports";
  EXPECT_LE(pred.predict_ms(s, next).value(), ctl.aim_ms() * 1.0001) << "and never finer than the model says fits";
}

// A switch from an expensive section (frames 0-19: 300 samples per ray at step 1, nothing empty)
// to a cheap one with empty-space jumps, whose cost does not shrink with the step (from 20: 20
// samples and `jumps`), on a machine whose time is work-proportional (30 ns a unit), no noise.
namespace {
struct SwitchToCheap {
  std::vector<double> ms, aim, step, res;
};
SwitchToCheap switch_to_cheap(bool work_evidence, double drop_margin, double jumps, double heavy_spr = 300.0) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  cfg.work_evidence = work_evidence;
  cfg.drop_margin = drop_margin;
  gr::AdaptController ctl(cfg);
  gr::CostPredictor pred(gr::PredictorKind::linear);
  SwitchToCheap out;
  for (int i = 0; i < 40; ++i) {
    gr::FrameSituation s;
    s.levels = {i < 20 ? gr::CoverageLevel{1.0, 65536.0, heavy_spr, -1, 0.0} : gr::CoverageLevel{1.0, 65536.0, 20.0, -1, jumps}};
    s.dense = true;
    s.box_depth = 1.2;
    s.hit_fraction = 0.8;
    const gr::Knobs k = ctl.plan(gr::AdaptMode::predictive, s, pred);
    const auto predicted = pred.predict_ms(s, k);
    const double t = 30e-6 * gr::CostPredictor::work(s, k);
    pred.train(s, k, t);
    ctl.observe(k, t, predicted, gr::CostPredictor::work(s, k));
    out.ms.push_back(t);
    out.aim.push_back(ctl.aim_ms());
    out.step.push_back(k.step_factor);
    out.res.push_back(k.resolution_scale);
    if (std::getenv("ADAPT_DEBUG")) std::printf("%d %.1f ms step %.3f res %.3f aim %.1f\n", i, t, k.step_factor, k.resolution_scale, ctl.aim_ms());
  }
  return out;
}

int frames_below_after_switch(const SwitchToCheap& r) {
  int n = 0;
  for (std::size_t i = 21; i < 40; ++i) n += r.ms[i] < 0.9 * r.aim[i];
  return n;
}
}  // namespace

// Session 10: beyond the damping, the last frame's measured time is extrapolated along the cost
// model's work (rays x (samples / step + jumps + setup)), not as 1 / step. On a work-proportional
// machine - what the logged lavapipe frames show for steps 1.35x finer or more
// (docs/benchmarks/adapt.md "Session 10") - the frames after a switch to cheap work with many
// jumps come back to the aim within a frame or two; 1 / step, which takes the jumps and the
// rays' setup for samples, crawls back over several frames well below T (frames 50-55 of the
// 34a2669 Mandelbulb and MRI runs). (The switch frame itself is the drop margin's: off here.)
TEST(AdaptController, AfterASwitchToCheapWorkTheMeasuredWorkBringsTheStepBackQuickly) {
  // 30 jumps: the work at the last knobs falls to 0.7x, not below 1 / 1.5 (the drop margin's).
  const SwitchToCheap work = switch_to_cheap(true, 1.0, 30.0), step = switch_to_cheap(false, 1.0, 30.0);
  // From the fifth frame (the first, untrained, is cast at the start step into 300 samples).
  for (std::size_t i = 4; i < 40; ++i) EXPECT_LE(work.ms[i], 100.0) << "frame " << i << " over T";
  EXPECT_LE(frames_below_after_switch(work), 1) << "the measured work brings the step back within a frame or two";
  EXPECT_GE(frames_below_after_switch(step), 3) << "1 / step (the rule before) takes several frames";
}

// Session 10 (AdaptConfig::drop_margin > 1; the default since session 11): the frame of a switch
// to cheaper work follows the model past the damping, at the aim / drop_margin; with the damping
// alone (drop margin 1) it is cast at 0.8x the last step into a frame far below T.
TEST(AdaptController, TheFrameOfASwitchToCheapWorkFollowsTheModelBelowTheAim) {
  // 10 jumps: the work at the last knobs falls to 0.3x.
  const SwitchToCheap follow = switch_to_cheap(true, 1.4, 10.0), damped = switch_to_cheap(true, 1.0, 10.0);
  const double aim = follow.aim[19];
  EXPECT_GE(follow.ms[20], 0.9 * aim / 1.4) << "near the aim less the drop margin";
  EXPECT_LE(follow.ms[20], 1.05 * aim / 1.4) << "and not above it";
  EXPECT_LT(damped.ms[20], 0.75 * aim) << "the damping alone: 0.8x the last step, far below the aim";
  for (std::size_t i = 4; i < 40; ++i) EXPECT_LE(follow.ms[i], 100.0) << "frame " << i << " over T";
  EXPECT_LE(frames_below_after_switch(follow), 1);
}

// Session 11: the drop margin is the default (1.1), and it also lifts the hold of a resolution
// step up. The Mandelbulb's switch from haze back to the default function (frame 50): the haze
// section ran at the coarsest step and a reduced resolution; the switch frame raised the
// resolution and, by "a finer resolution: hold the step", stayed at step 7.8 - 0.48 T while the
// model, within 11% there, said ~0.9 T fitted at step ~2.
TEST(AdaptController, ASwitchToCheapWorkAtAReducedResolutionFollowsTheModelByDefault) {
  // 1200 samples per ray: over the aim at step 8 and full resolution, so the resolution drops (to
  // its floor, 0.5, where the step can be finer than 8 again).
  const SwitchToCheap r = switch_to_cheap(true, gr::AdaptConfig{}.drop_margin, 10.0, 1200.0);
  ASSERT_LT(r.res[19], 1.0) << "the heavy section at a reduced resolution";
  const double aim = r.aim[19];
  EXPECT_EQ(r.res[20], 1.0) << "full resolution on the switch frame";
  EXPECT_LT(r.step[20], 0.5 * r.step[19]) << "and a finer step: not held";
  EXPECT_GE(r.ms[20], 0.9 * aim / gr::AdaptConfig{}.drop_margin) << "near the aim less the drop margin";
  EXPECT_LE(r.ms[20], 1.02 * aim / gr::AdaptConfig{}.drop_margin);
  for (std::size_t i = 4; i < 40; ++i) EXPECT_LE(r.ms[i], 100.0) << "frame " << i << " over T";
  // With the damping (drop margin 1: session 10's default) the step is held: far below T.
  const SwitchToCheap held = switch_to_cheap(true, 1.0, 10.0, 1200.0);
  EXPECT_EQ(held.step[20], held.step[19]);
  EXPECT_LT(held.ms[20], 0.5 * aim);
}

namespace {
// A foveated frame with three masks (density 0.7 / 1 / 1.4: 20k / 30k / 45k rays, the default
// the middle one) and a machine whose time is 30 ns a unit of the cost model's work.
gr::FrameSituation three_masks(double spr) {
  gr::FrameSituation s;
  s.dense = false;
  s.default_level = 1;
  s.levels = {{0.7, 20000.0, spr, -1, 0.0}, {1.0, 30000.0, spr, -1, 0.0}, {1.4, 45000.0, spr, -1, 0.0}};
  s.box_depth = 1.2;
  s.hit_fraction = 0.8;
  return s;
}
double masks_ms(const gr::FrameSituation& s, const gr::Knobs& k) { return 30e-6 * gr::CostPredictor::work(s, k); }
}  // namespace

// Session 11: a denser mask (or a finer resolution) gets a finer step as far as the last frame's
// time, scaled along the work with the new rays, supports. Until then the step was held: the
// foveated run's first frame, primed and seeded at step 1 on the default mask (0.33 T), moved to
// the 1.4 mask at step 1 and was cast at 0.49 T.
TEST(AdaptController, ADenserMaskSamplesFinerAsFarAsTheMeasuredWorkSupports) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  const gr::FrameSituation s = three_masks(40.0);
  gr::CostPredictor pred(gr::PredictorKind::linear);
  // Primed as AdaptiveRenderer::prime does: step 1 on the other masks, then steps 2, 0.5, 1 on the default.
  const std::vector<gr::Knobs> prime{{1.0, 1.0, 0}, {1.0, 1.0, 2}, {2.0, 1.0, 1}, {0.5, 1.0, 1}, {1.0, 1.0, 1}};
  gr::AdaptController ctl(cfg);
  for (const gr::Knobs& k : prime) {
    pred.train(s, k, masks_ms(s, k));
    ctl.seed(k, masks_ms(s, k), gr::CostPredictor::work(s, k));
  }
  ASSERT_LT(masks_ms(s, prime.back()), 0.5 * cfg.target_ms);
  const gr::Knobs k = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_EQ(k.foveation_level, 2) << "the denser mask";
  EXPECT_LT(k.step_factor, 0.8) << "finer than the seeded step, beyond the damping";
  EXPECT_GE(masks_ms(s, k), 0.9 * ctl.aim_ms()) << "near the aim";
  EXPECT_LE(masks_ms(s, k), ctl.aim_ms() * 1.0001);
}

// Session 12: the warm start measures the first plan too where it moves to another mask
// (AdaptController::prime_plan). A foveated frame has fixed passes the work does not count (here
// 10 ms, at 512^2 an estimated 9 of the default mask's 33 ms): the seeded default-mask frame's time scaled
// along the work to the denser mask scales them too, so that evidence alone held the first frame
// on the 1.4 mask well under the aim (the published foveated runs: 0.68-0.77 T); measured on the
// mask itself, the first frame is planned near the aim.
TEST(AdaptController, TheWarmStartMeasuresTheFirstPlanOnTheMaskItMovesTo) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  const gr::FrameSituation s = three_masks(20.0);  // the default mask at step 1: 0.3 T
  auto frame_ms = [&](const gr::Knobs& k) { return 10.0 + masks_ms(s, k); };
  const std::vector<gr::Knobs> prime{{1.0, 1.0, 0}, {1.0, 1.0, 2}, {2.0, 1.0, 1}, {0.5, 1.0, 1}, {1.0, 1.0, 1}};
  auto first_frame = [&](bool prime_plan) {
    gr::CostPredictor pred(gr::PredictorKind::combined);
    gr::AdaptController ctl(cfg);
    auto measure = [&](const gr::Knobs& k) {
      pred.train(s, k, frame_ms(k));
      ctl.seed(k, frame_ms(k), gr::CostPredictor::work(s, k));
    };
    for (const gr::Knobs& k : prime) measure(k);
    std::optional<gr::Knobs> extra = ctl.prime_plan(gr::AdaptMode::predictive, s, pred);
    EXPECT_TRUE(extra.has_value()) << "the first plan leaves the default mask";
    if (extra && prime_plan) {
      EXPECT_EQ(extra->foveation_level, 2);
      measure(*extra);
      EXPECT_FALSE(ctl.prime_plan(gr::AdaptMode::predictive, s, pred).has_value()) << "now on its own mask";
    }
    const gr::Knobs k = ctl.plan(gr::AdaptMode::predictive, s, pred);
    EXPECT_EQ(k.foveation_level, 2);
    std::printf("prime_plan %d: first frame at step %.3f, %.1f ms (aim %.1f)\n", prime_plan, k.step_factor,
                frame_ms(k), ctl.aim_ms());
    return frame_ms(k) / ctl.aim_ms();
  };
  const double without = first_frame(false), with = first_frame(true);
  EXPECT_LT(without, 0.85) << "the scene has the problem: the seed's evidence holds the first frame back";
  EXPECT_GE(with, 0.9) << "near the aim";
  EXPECT_LE(with, 1.02);
  // Dense frames, or a plan on the seed's own mask: nothing more to measure.
  gr::CostPredictor pred;
  gr::AdaptController ctl(cfg);
  EXPECT_FALSE(ctl.prime_plan(gr::AdaptMode::predictive, s, pred).has_value()) << "nothing seeded";
  for (const gr::Knobs& k : {gr::Knobs{2.0, 1.0, 1}, gr::Knobs{1.0, 1.0, 1}}) {
    pred.train(s, k, 0.9 * cfg.target_ms * k.step_factor);
    ctl.seed(k, 0.9 * cfg.target_ms * k.step_factor, gr::CostPredictor::work(s, k));
  }
  EXPECT_FALSE(ctl.prime_plan(gr::AdaptMode::none, s, pred).has_value()) << "none stays where it was seeded";
}

// Session 11: a sparser mask (or a lower resolution) gets a finer step than the damping's as far
// as the last frame's time, scaled along the work with the fewer rays, supports. By the damping
// alone the drift back from the 1.4 mask to the default cast the foveated run's frame after the
// switch to haze (frame 35) at 0.55 T: the 1.0 mask at 0.8x the 1.4 mask's step.
TEST(AdaptController, TheDriftBackToTheDefaultMaskUsesTheBudget) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  const gr::FrameSituation s = three_masks(150.0);
  gr::CostPredictor pred(gr::PredictorKind::linear);
  gr::AdaptController ctl(cfg);
  // Learnt on frames like it, the last one on the 1.4 mask at step 3 at 0.7 T.
  for (const gr::Knobs& k : {gr::Knobs{2.0, 1.0, 1}, gr::Knobs{4.0, 1.0, 2}, gr::Knobs{3.0, 1.0, 2}}) {
    pred.train(s, k, masks_ms(s, k));
    ctl.seed(k, masks_ms(s, k), gr::CostPredictor::work(s, k));
  }
  const gr::Knobs k = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_EQ(k.foveation_level, 1) << "back to the default mask (the step on the 1.4 mask is past 1)";
  EXPECT_GE(masks_ms(s, k), 0.9 * ctl.aim_ms()) << "and uses the budget";
  EXPECT_LE(masks_ms(s, k), ctl.aim_ms() * 1.0001);
}

// Session 11: the first frames (before the margin has 10 ratios) aim at 0.92 T, not 0.85 T, and
// the margin's aim is at most 0.95 T. On a quiet machine (1% jitter) the first frames sat at
// 0.85 T and the later ones within a percent or two of T, where a model miss of a few percent
// goes over it (the box's 13% of frames over T on 0e46be4).
TEST(AdaptController, TheFirstFramesAimNearTAndTheMarginStopsShortOfIt) {
  const auto r = simulate(gr::AdaptMode::predictive, 100.0, 120, 1 << 30, 1 << 30, gr::PredictorKind::combined, {0.01, 0, 5});
  std::vector<double> first(r.ms.begin() + 5, r.ms.begin() + 14), later(r.ms.begin() + 30, r.ms.end());
  std::sort(first.begin(), first.end());
  std::sort(later.begin(), later.end());
  std::printf("first frames' median %.3f T, later median %.3f T, max %.3f T\n", first[first.size() / 2] / 100,
              later[later.size() / 2] / 100, later.back() / 100);
  EXPECT_GE(first[first.size() / 2], 90.0) << "the first frames near T";
  EXPECT_LE(later[later.size() / 2], 95.5) << "the margin's aim stops short of T";
  EXPECT_GE(later[later.size() / 2], 92.0);
}

TEST(AdaptController, AMeasuredFastFrameOverridesAPessimisticModel) {
  gr::AdaptConfig cfg;
  cfg.target_ms = 100;
  gr::AdaptController ctl(cfg);
  gr::CostPredictor pred;
  gr::FrameSituation s;
  s.levels = {{1.0, 65536.0, 40.0}};
  gr::Knobs k{4.0, 1.0, 0};
  pred.train(s, k, 200.0);  // the model believes step 4 costs 200 ms...
  // ...but the last frame at step 4, same work, took 50 ms (the machine got faster).
  ctl.observe(k, 50.0, 200.0, gr::CostPredictor::work(s, k));
  gr::Knobs next = ctl.plan(gr::AdaptMode::predictive, s, pred);
  EXPECT_NEAR(next.step_factor, 4.0 * 50.0 / ctl.aim_ms(), 1e-9) << "finer, as far as the measured frame supports";
  // With a visible change (4x the samples) the model decides: coarser.
  s.levels = {{1.0, 65536.0, 160.0}};
  EXPECT_GT(ctl.plan(gr::AdaptMode::predictive, s, pred).step_factor, 4.0);
}

TEST(AdaptController, ModesParse) {
  EXPECT_EQ(gr::parse_adapt_mode("last-frame").value(), gr::AdaptMode::last_frame);
  EXPECT_EQ(gr::parse_adapt_mode("two-pass").value(), gr::AdaptMode::two_pass);
  auto bad = gr::parse_adapt_mode("fast");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().message.find("'fast'"), std::string::npos);
}
