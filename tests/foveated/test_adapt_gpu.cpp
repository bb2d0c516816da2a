// The frame-time adaption on lavapipe (issue 15, label gpu, small): the cost model's samples
// against the renderer's own count; a short interaction sequence with a switch to an expensive
// transfer function, replayed without adaption to choose the target (1.5x the cheap part), then
// with the predictive controller. Frame times of 2-40 ms on a shared machine are the machine's
// as much as the controller's (a preempted frame takes 20-40 ms), so what is asserted is the
// closed loop on the times the controller measured, which load cannot make wrong: after a frame
// measured well under its aim the next samples finer (the budget is used), after a late frame it
// never samples finer at the same work, and - from the prediction, before anything under the new
// function was measured - the switch frame is cast with much less work. Fewer frames over
// 1.6 T than without adaption is asserted too (no adaption misses by 2x there). 128^2, a 96^3
// volume, about 100 frames per test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <vector>

#include "../renderer/gpu_fixture.hpp"
#include "fixtures.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/renderer/adaptive.hpp"
#include "gazecast/renderer/camera_path.hpp"
#include "gazecast/renderer/cost_model.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

namespace {

constexpr int kSize = 128;

// 4 s: a quarter turn while zooming in; first an opaque function (rays terminate within a few
// samples: cheap), from 2 s on the shipped haze (nothing empty, little termination: expensive).
struct TempDir {
  fs::path path = fs::temp_directory_path() / ("gazecast-adapt-gpu-" + std::to_string(::getpid()));
  TempDir() { fs::create_directories(path); }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

gr::CameraPath short_sequence(const fs::path& dir) {
  {
    std::ofstream(dir / "opaque.txt") << "0 0.8 0.7 0.6 0.35\n1 1 1 1 0.35\n";
  }
  const std::string haze = (fs::path(GAZECAST_SOURCE_DIR) / "renderer" / "transfer_functions" / "haze.txt").string();
  std::string text = "gazecast-sequence 1\n"
                     "key 0   0.0 0.8 2.9   0 0 0  0 1 0  35  opaque.txt\n"
                     "key 2   1.8 0.6 1.8   0 0 0  0 1 0  35  " + haze + "\n"
                     "key 4   2.2 0.5 0.4   0 0 0  0 1 0  35\n";
  return gr::parse_camera_path(text, "short.seq", dir).value();
}

// The replay tests' scene: the 96^3 Mandelbulb, the short sequence and a renderer with the
// sequence's first transfer function. Held by pointer and never moved or copied: the renderer keeps
// references into the volume (members are built in this order, the renderer last).
struct SequenceScene {
  explicit SequenceScene(const gr::VulkanContext& ctx)
      : renderer(gr::Renderer::create(ctx, vol, gr::transfer_function_from_spec(path.keys[0].transfer_function).value())
                     .value()) {}
  SequenceScene(const SequenceScene&) = delete;
  SequenceScene& operator=(const SequenceScene&) = delete;
  gr::Volume vol = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 96);
  TempDir tmp;
  const gr::CameraPath path = short_sequence(tmp.path);
  gr::Renderer renderer;
};

// Two foveation levels over a renderer: the small test mask at density scale 1 and at `other`,
// in ascending density (`levels()`). Held by pointer and never moved: the foveated renderers keep
// references to the masks.
struct TwoMasks {
  TwoMasks(const gr::VulkanContext& ctx, gr::Renderer& renderer, double other)
      : scale_other(other),
        mask1(gazecast::foveated_testing::build_mask(config(1.0))),
        mask_other(gazecast::foveated_testing::build_mask(config(other))),
        fov1(gr::FoveatedRenderer::create(ctx, renderer, mask1).value()),
        fov_other(gr::FoveatedRenderer::create(ctx, renderer, mask_other).value()) {}
  TwoMasks(const TwoMasks&) = delete;
  TwoMasks& operator=(const TwoMasks&) = delete;
  static gazecast::stippling::StippleConfig config(double scale) {
    auto cfg = gazecast::foveated_testing::small_config(kSize, kSize);
    cfg.acuity.user_scale = scale;
    return cfg;
  }
  std::vector<gr::FoveationLevel> levels() {
    gr::FoveationLevel a{&fov1, &mask1, 1.0}, b{&fov_other, &mask_other, scale_other};
    return scale_other < 1.0 ? std::vector<gr::FoveationLevel>{b, a} : std::vector<gr::FoveationLevel>{a, b};
  }
  double scale_other;
  gazecast::stippling::SamplingMask mask1, mask_other;
  gr::FoveatedRenderer fov1, fov_other;
};

struct Replay {
  std::vector<double> ms, step, t, work, aim;
  std::vector<gr::AdaptiveFrame> frames;  // without images
};

Replay replay(gr::Renderer& renderer, gr::AdaptiveRenderer& adaptive, const gr::CameraPath& path, double fps) {
  Replay out;
  int key = -2;
  static std::map<std::string, gr::TransferFunction> tfs;
  for (int i = 0; i <= static_cast<int>(path.duration_s() * fps); ++i) {
    double t = i / fps;
    int k = path.transfer_function_key_at(t);
    if (k != key) {
      key = k;
      const auto& spec = path.keys[static_cast<std::size_t>(k)].transfer_function;
      if (!tfs.count(spec)) tfs.emplace(spec, gr::transfer_function_from_spec(spec).value());
      const auto& tf = tfs.at(spec);
      EXPECT_TRUE(renderer.set_transfer_function(tf).ok());
      adaptive.set_transfer_function(tf);
    }
    auto f = adaptive.render(path.camera_at(t), {kSize / 2.0, kSize / 2.0, i == 0}, false);
    EXPECT_TRUE(f.ok()) << f.error().message;
    if (!f.ok()) break;
    if (std::getenv("ADAPT_DEBUG")) std::printf("t %.2f ms %.1f pred %.1f step %.2f res %.3f lvl %d est %.1f\n", t, f->frame_ms, f->predicted_ms.value_or(-1), f->knobs.step_factor, f->knobs.resolution_scale, f->knobs.foveation_level, f->estimated_samples_per_ray);
    out.ms.push_back(f->frame_ms);
    out.step.push_back(f->knobs.step_factor);
    out.work.push_back(f->rays * f->estimated_samples_per_ray);
    out.t.push_back(t);
    out.aim.push_back(adaptive.controller().aim_ms());
    out.frames.push_back(std::move(f).value());
  }
  return out;
}

// Sampling finer: a smaller step, a higher resolution or a denser mask.
bool finer(const gr::Knobs& next, const gr::Knobs& last) {
  return next.step_factor < last.step_factor * 0.999 || next.resolution_scale > last.resolution_scale + 1e-9 ||
         next.foveation_level > last.foveation_level;
}
bool coarser_or_same(const gr::Knobs& next, const gr::Knobs& last) {
  return next.step_factor >= last.step_factor * 0.999 && next.resolution_scale <= last.resolution_scale + 1e-9 &&
         next.foveation_level <= last.foveation_level;
}

// The closed loop on what the controller measured. For consecutive frames i, i+1 whose work at
// frame i's knobs is about the same (within the controller's own 0.85-1.18: nothing visible
// changed much), with aim_i the predictive aim after frame i:
//  - frame i measured under 0.6 aim_i and not at the finest sampling that fits: frame i+1
//    samples finer;
//  - frame i measured over 1.25 T: frame i+1 does not sample finer.
// Returns how many frames each rule applied to.
std::pair<int, int> expect_closed_loop(const Replay& r, const gr::AdaptiveRenderer& a, double target, const char* what) {
  const std::vector<double>& aims = r.aim;
  const auto& c = a.controller().config();
  int fast = 0, late = 0;
  for (std::size_t i = 0; i + 1 < r.frames.size(); ++i) {
    const auto& f = r.frames[i];
    const auto& n = r.frames[i + 1];
    double w = gr::CostPredictor::work(f.situation, f.knobs);
    double ratio = gr::CostPredictor::work(n.situation, f.knobs) / w;
    if (!(ratio > 0.85 && ratio < 1.18)) continue;
    // At the finest step the only finer choice is a denser mask (dense frames: none at full
    // resolution). It is required only when it clearly fits on the measured cost: frame i's time
    // scaled by the denser mask's work, under 0.8 x the aim (the model may judge it a little
    // differently; a frame at the finest step under 0.6 aim on a sparse mask may rightly stay).
    bool finest = false;
    if (f.knobs.step_factor <= c.min_step * 1.0001) {
      if (!a.foveated()) {
        finest = f.knobs.resolution_scale >= 1.0;
      } else if (f.knobs.foveation_level + 1 >= static_cast<int>(f.situation.levels.size())) {
        finest = true;
      } else {
        gr::Knobs denser = f.knobs;
        denser.foveation_level += 1;
        finest = f.frame_ms * gr::CostPredictor::work(n.situation, denser) / w > 0.8 * aims[i];
      }
    }
    if (f.frame_ms < 0.6 * aims[i] && !finest) {
      ++fast;
      EXPECT_TRUE(finer(n.knobs, f.knobs)) << what << ": frame " << i << " took " << f.frame_ms << " ms (aim " << aims[i]
                                           << ") at step " << f.knobs.step_factor << ", the next sampled at step "
                                           << n.knobs.step_factor;
    }
    if (f.frame_ms > 1.25 * target) {
      ++late;
      EXPECT_TRUE(coarser_or_same(n.knobs, f.knobs)) << what << ": frame " << i << " took " << f.frame_ms
                                                     << " ms (T " << target << ") at step " << f.knobs.step_factor
                                                     << ", the next sampled finer, at step " << n.knobs.step_factor;
    }
  }
  std::printf("%s: closed loop checked on %d fast and %d late frames\n", what, fast, late);
  return {fast, late};
}

double mean_over(const Replay& r, double t0, double t1, const std::vector<double>& v) {
  double s = 0;
  int n = 0;
  for (std::size_t i = 0; i < r.t.size(); ++i) {
    if (r.t[i] >= t0 && r.t[i] < t1) s += v[i], ++n;
  }
  return n ? s / n : 0;
}

// After 10 frames of learning: the share of frames above the band (1.6 T), and the median frame
// relative to T. The band's lower side is not checked: under load the controller aims below T
// by the spread of its recent errors (0.5-0.8 T on this machine), which is by design; what the
// issue's band is about is late frames. The checks compare with no adaption on the same frames.
struct Band {
  double over = 0, median = 0, in_band = 0;
};
Band band(const Replay& r, double target) {
  std::vector<double> rel;
  int over = 0, in = 0, n = 0;
  for (std::size_t i = 10; i < r.ms.size(); ++i) {
    rel.push_back(r.ms[i] / target);
    over += r.ms[i] > 1.6 * target;
    in += r.ms[i] > 0.4 * target && r.ms[i] < 1.6 * target;
    ++n;
  }
  return {static_cast<double>(over) / n, gazecast::percentile(rel, 50), static_cast<double>(in) / n};
}

void expect_holds(const Replay& adapted, const Replay& none, double target, const char* what) {
  Band a = band(adapted, target), b = band(none, target);
  std::printf("%s: %.0f%% of frames in [0.4 T, 1.6 T], %.0f%% above (no adaption: %.0f%%), median %.2f T\n", what,
              100 * a.in_band, 100 * a.over, 100 * b.over, a.median);
  // Fewer late frames than without adaption on the same frames (an absolute share is the
  // machine's: at load 17 one run in three had 15% of its 128^2 frames preempted past 1.6 T).
  EXPECT_LT(a.over, b.over) << what;
  EXPECT_GT(a.median, 0.3) << what << ": the budget is used";
  // The expensive part is drawn with much less work than without adaption.
  EXPECT_LT(mean_over(adapted, 2.5, 4.1, adapted.work), 0.6 * mean_over(none, 2.5, 4.1, none.work)) << what;
}

}  // namespace

// The cost model walks a ray the way raycast.comp does (4^3 skipping blocks, distance-field
// jumps, samples only in occupied blocks, early termination): its samples per ray at step 1 are
// checked against the samples the renderer counts for the same view, under transfer functions
// that leave much of the volume empty (the default, bone), nothing empty (haze) and opaque
// surfaces (early termination decides).
TEST(AdaptGpu, CostModelSamplesMatchWhatTheRendererTakes) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto vol = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 96);
  TempDir tmp;
  { std::ofstream(tmp.path / "opaque.txt") << "0 0.8 0.7 0.6 0.35\n1 1 1 1 0.35\n"; }
  const std::string haze = (fs::path(GAZECAST_SOURCE_DIR) / "renderer" / "transfer_functions" / "haze.txt").string();
  const std::string opaque = (tmp.path / "opaque.txt").string();
  auto model = gr::VolumeCostModel::create(vol);
  auto probes = gr::grid_probes(kSize, kSize, 24);
  auto renderer = gr::Renderer::create(*ctx, vol, gr::transfer_function_from_spec("default").value()).value();
  for (const std::string& spec : {std::string("default"), std::string("bone"), haze, opaque}) {
    auto tf = gr::transfer_function_from_spec(spec).value();
    ASSERT_TRUE(renderer.set_transfer_function(tf).ok());
    model.set_transfer_function(tf);
    for (double az : {0.0, 50.0, 130.0}) {
      for (float dist : {2.5f, 1.6f}) {
        gr::Camera cam;
        cam.azimuth_deg = static_cast<float>(az);
        cam.elevation_deg = 20;
        cam.distance = dist;
        gr::RenderOptions ro;
        ro.count_samples = true;
        auto f = renderer.render(cam, kSize, kSize, ro).value();
        auto e = model.estimate(cam, kSize, kSize, probes);
        std::printf("%-10s az %5.0f d %.1f: renderer %.1f samples/ray, model %.1f (shaded %.1f, jumps %.1f)\n",
                    fs::path(spec).filename().c_str(), az, dist, f.stats.samples_per_ray, e.samples_per_ray,
                    e.shaded_per_ray, e.jumps_per_ray);
        // Deterministic on both sides (no timing): within 15%. The model's cells average the
        // opacity over 4^3 voxels (expected transmittance), so it terminates a little late on
        // opaque surfaces (+9-12% seen); a model of 16^3 blocks counts the transparent
        // samples of the occupied big blocks the renderer skips in small ones.
        EXPECT_NEAR(e.samples_per_ray / f.stats.samples_per_ray, 1.0, 0.15) << spec << " az " << az << " d " << dist;
        EXPECT_LE(e.shaded_per_ray, e.samples_per_ray + 1e-9);
      }
    }
  }
}

// Foveated frames: the probes walk a stride of the rays the mask casts with the step factors
// the renderer gives them (its step table: FoveatedOptions' start and periphery floor) and the
// alpha each stops at (coarse_termination_alpha beyond the fovea's edge), so the estimated
// samples per ray follow the renderer's count on every mask level.
TEST(AdaptGpu, FoveatedCostModelSamplesMatchWhatTheRendererTakes) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto vol = gr::make_synthetic(gr::SyntheticKind::mandelbulb, 96);
  auto renderer = gr::Renderer::create(*ctx, vol, gr::transfer_function_from_spec("default").value()).value();
  auto cfg = gazecast::foveated_testing::small_config(kSize, kSize);
  auto mask1 = gazecast::foveated_testing::build_mask(cfg);
  auto fov1 = gr::FoveatedRenderer::create(*ctx, renderer, mask1).value();
  std::vector<gr::FoveationLevel> levels{{&fov1, &mask1, 1.0}};
  gr::AdaptiveOptions o;
  o.mode = gr::AdaptMode::none;
  o.config.target_ms = 1000;
  o.count_samples = true;
  auto a = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, levels, 0, o).value();
  for (double az : {0.0, 70.0}) {
    for (float dist : {2.5f, 1.6f}) {
      gr::Camera cam;
      cam.azimuth_deg = static_cast<float>(az);
      cam.elevation_deg = 20;
      cam.distance = dist;
      auto f = a.render(cam, {kSize / 2.0, kSize / 2.0, true}, false).value();
      std::printf("foveated az %3.0f d %.1f: renderer %.2f samples/ray, model %.2f\n", az, dist,
                  f.measured_samples_per_ray, f.estimated_samples_per_ray);
      ASSERT_GT(f.measured_samples_per_ray, 0.0);
      // Within 3% here (0.970-1.001 on these four views). Without the coarse rays' own
      // termination alpha in the probes (every probe at 0.99) the model counted 4.0-6.8% more than
      // the renderer took (the bound was 8% for that); without the periphery floor in the probes
      // (foveation::step_factor alone) 21-22% more.
      EXPECT_NEAR(f.estimated_samples_per_ray / f.measured_samples_per_ray, 1.0, 0.05) << "az " << az << " d " << dist;
    }
  }
}

TEST(AdaptGpu, PredictiveHoldsTheTargetThroughATransferFunctionSwitch) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto scene = std::make_unique<SequenceScene>(*ctx);
  auto& [vol, tmp, path, renderer] = *scene;
  (void)renderer.render(path.camera_at(0), kSize, kSize, {}).value();  // pipeline warm-up

  gr::AdaptiveOptions o;
  o.mode = gr::AdaptMode::none;
  o.config.target_ms = 1000;
  auto none = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, {}, 0, o).value();
  Replay base = replay(renderer, none, path, 12);
  // A target both parts can meet: 1.5x the cheap part (the expensive one misses it by > 2x).
  const double target = 1.5 * mean_over(base, 0.0, 2.0, base.ms);
  // The switch makes frames clearly more expensive without adaption.
  EXPECT_GT(mean_over(base, 2.5, 4.1, base.ms), 2.0 * mean_over(base, 0.0, 2.0, base.ms));

  o.mode = gr::AdaptMode::predictive;
  o.config.target_ms = target;
  // The first frame at the coarsest step: frames far under the aim that the loop must follow.
  o.config.start_step = o.config.max_step;
  auto pred = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, {}, 0, o).value();
  Replay r = replay(renderer, pred, path, 12);
  expect_holds(r, base, target, "dense");
  auto [fast, late] = expect_closed_loop(r, pred, target, "dense");
  EXPECT_GE(fast, 1) << "the coarse start gives frames far under the aim";
  (void)late;
  // Chosen from the prediction: already the first frame after the switch, before anything under
  // the new function was measured, is cast with far less work than without adaption.
  std::size_t sw = 0;
  while (sw < r.t.size() && r.t[sw] < 2.0) ++sw;
  ASSERT_LT(sw, r.t.size());
  EXPECT_LT(r.work[sw], 0.6 * base.work[sw]) << "the frame of the switch";
}

// The frame's own variance: host work in the timed part that differs from frame to frame. A
// minor page fault there (a first touch of fresh memory: a buffer or image allocated for the
// frame, a vector grown) is time the frame pays and no feature of the cost model sees. After the
// first frames, at frames without a transfer-function switch (its tables are fresh buffers), the
// passes must fault nothing; a frame cast at a new size (a new output image) shows the counter
// sees such memory.
TEST(AdaptGpu, TheTimedPassTouchesNoFreshMemoryInTheSteadyState) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto scene = std::make_unique<SequenceScene>(*ctx);
  auto& [vol, tmp, path, renderer] = *scene;
  (void)renderer.render(path.camera_at(0), kSize, kSize, {}).value();  // pipeline warm-up
  gr::AdaptiveOptions o;
  o.mode = gr::AdaptMode::none;
  o.config.target_ms = 1000;
  auto none = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, {}, 0, o).value();
  Replay r = replay(renderer, none, path, 12);
  ASSERT_GT(r.frames.size(), 40u);
  long steady = 0;
  int counted = 0;
  for (std::size_t i = 3; i < r.frames.size(); ++i) {
    ASSERT_GE(r.frames[i].minor_faults, 0) << "frame " << i << ": not counted";
    if (path.transfer_function_key_at(r.t[i]) != path.transfer_function_key_at(r.t[i - 1])) continue;
    EXPECT_EQ(r.frames[i].minor_faults, 0) << "frame " << i << " at t " << r.t[i];
    steady += r.frames[i].minor_faults;
    ++counted;
  }
  std::printf("steady state: %ld minor faults in the timed passes of %d frames\n", steady, counted);
  // The same renderer at another size: the first frame draws into a new output image.
  auto other = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize + 64, kSize + 64, {}, 0, o).value();
  auto f = other.render(path.camera_at(r.t.back()), {kSize / 2.0, kSize / 2.0, false}, false).value();
  EXPECT_GT(f.minor_faults, 0) << "a frame into a fresh image";
}

// The warm start: prime() renders the first view at prime_knobs() and trains the predictor, so
// the first frame shown is predicted and planned from the model and that measurement; without
// it the first frame has no prediction and is drawn at start_step.
TEST(AdaptGpu, PrimeTrainsThePredictorBeforeTheFirstFrame) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto scene = std::make_unique<SequenceScene>(*ctx);
  auto& [vol, tmp, path, renderer] = *scene;
  (void)renderer.render(path.camera_at(0), kSize, kSize, {}).value();  // pipeline warm-up
  const gr::GazeInput gaze{kSize / 2.0, kSize / 2.0, true};
  gr::AdaptiveOptions o;
  o.mode = gr::AdaptMode::predictive;
  o.config.start_step = o.config.max_step;
  o.config.target_ms = 1000;
  auto cold = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, {}, 0, o).value();
  auto c = cold.render(path.camera_at(0), gaze, false).value();
  EXPECT_FALSE(c.predicted_ms.has_value());
  EXPECT_EQ(c.knobs.step_factor, o.config.max_step);
  // A target 4x the coarsest step's frame: the primed first frame samples finer than that.
  o.config.target_ms = 4.0 * c.frame_ms;
  auto warm = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, {}, 0, o).value();
  const auto knobs = warm.prime_knobs();
  ASSERT_EQ(knobs.size(), 3u);
  EXPECT_EQ(knobs.back().step_factor, o.config.max_step) << "last: what the unprimed start draws";
  auto n = warm.prime(path.camera_at(0), gaze);
  ASSERT_TRUE(n.ok()) << n.error().message;
  EXPECT_EQ(*n, 3);
  auto w = warm.render(path.camera_at(0), gaze, false).value();
  ASSERT_TRUE(w.predicted_ms.has_value());
  EXPECT_GT(*w.predicted_ms, 0.0);
  EXPECT_LT(w.knobs.step_factor, o.config.max_step);
}

// Foveated, with a budget that fits a denser mask: the first plan moves to it, so prime() renders
// that plan as well (AdaptController::prime_plan) and the first frame shown is planned from a
// measurement on its own mask. At 50x a frame the budget fits the denser mask whatever the
// machine's load; in mode none the plan stays on the default mask and nothing more is rendered.
TEST(AdaptGpu, PrimeMeasuresTheFirstPlanOnTheMaskItMovesTo) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto scene = std::make_unique<SequenceScene>(*ctx);
  auto& [vol, tmp, path, renderer] = *scene;
  auto masks = std::make_unique<TwoMasks>(*ctx, renderer, 1.4);
  ASSERT_GT(masks->mask_other.ray_count(), masks->mask1.ray_count());
  const std::vector<gr::FoveationLevel> levels = masks->levels();
  const gr::GazeInput gaze{kSize / 2.0, kSize / 2.0, true};
  const gr::Camera cam = path.camera_at(0);
  auto frame = masks->fov1.render(cam, gaze, {}).value();  // warm-up
  frame = masks->fov1.render(cam, gaze, {}).value();
  gr::AdaptiveOptions o;
  o.config.target_ms = 50.0 * std::max(frame.stats.cpu_ms, 1.0);
  for (gr::AdaptMode mode : {gr::AdaptMode::predictive, gr::AdaptMode::none}) {
    o.mode = mode;
    auto a = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, levels, 0, o).value();
    const std::size_t knobs = a.prime_knobs().size();
    auto n = a.prime(cam, gaze);
    ASSERT_TRUE(n.ok()) << n.error().message;
    auto f = a.render(cam, gaze, false).value();
    if (mode == gr::AdaptMode::predictive) {
      EXPECT_EQ(static_cast<std::size_t>(*n), knobs + 1) << "the first plan's mask measured too";
      EXPECT_EQ(f.knobs.foveation_level, 1) << "the first frame on the denser mask";
    } else {
      EXPECT_EQ(static_cast<std::size_t>(*n), knobs) << "none: the seed's mask";
      EXPECT_EQ(f.knobs.foveation_level, 0);
    }
  }
}

TEST(AdaptGpu, FoveatedFramesAdaptStepAndLevel) {
  auto* ctx = gr::testing::shared_context();
  ASSERT_NE(ctx, nullptr);
  auto scene = std::make_unique<SequenceScene>(*ctx);
  auto& [vol, tmp, path, renderer] = *scene;
  auto masks = std::make_unique<TwoMasks>(*ctx, renderer, 0.6);
  ASSERT_LT(masks->mask_other.ray_count(), masks->mask1.ray_count());
  const std::vector<gr::FoveationLevel> levels = masks->levels();
  (void)masks->fov1.render(path.camera_at(0), {kSize / 2.0, kSize / 2.0, true}, {}).value();

  gr::AdaptiveOptions o;
  o.mode = gr::AdaptMode::none;
  o.config.target_ms = 1000;
  auto none = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, levels, 1, o).value();
  ASSERT_TRUE(none.foveated());
  Replay base = replay(renderer, none, path, 12);
  // A foveated frame's cost is mostly reconstruction, which the step does not change: at 1.5x
  // the cheap part a frame at the coarsest step may not be far under the aim. At 3x it is (it
  // costs at most a cheap frame at step 1, a third of T, where "far under" is 0.6 x 0.85 T).
  const double target = 3.0 * mean_over(base, 0.0, 2.0, base.ms);
  o.mode = gr::AdaptMode::predictive;
  o.config.target_ms = target;
  o.config.start_step = o.config.max_step;
  auto pred = gr::AdaptiveRenderer::create(*ctx, renderer, vol, kSize, kSize, levels, 1, o).value();
  Replay r = replay(renderer, pred, path, 12);
  // Foveated frames at this size take 2-10 ms, and on the shared machine a preempted frame takes
  // 20-40 ms: the band says more about the machine than about the controller (seen at load 17:
  // 15-60% in band across runs), and whether the haze part misses T without adaption at all
  // depends on it too (a quiet CI run: it did not). The closed loop on the measured times does
  // not: after a frame far under its aim the next samples finer - by step or a denser mask -,
  // after a late one it never samples finer.
  auto [fast, late] = expect_closed_loop(r, pred, target, "foveated");
  EXPECT_GE(fast, 1) << "the coarse start gives frames far under the aim";
  (void)late;
  Band a = band(r, target);
  std::printf("foveated: %.0f%% of frames in [0.4 T, 1.6 T], %.0f%% above, median %.2f T (T = %.1f ms)\n",
              100 * a.in_band, 100 * a.over, a.median, target);
  (void)base;
}
