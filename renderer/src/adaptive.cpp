#include "gazecast/renderer/adaptive.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>

#include <sys/resource.h>

#include "gazecast/foveation/acuity.hpp"
#include "gazecast/renderer/gpu_resources.hpp"

namespace gazecast::renderer {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The process's minor page faults so far (all threads, lavapipe's workers included).
long minor_faults_now() {
  rusage u{};
  return getrusage(RUSAGE_SELF, &u) == 0 ? u.ru_minflt : 0;
}

}  // namespace

struct AdaptiveRenderer::Impl {
  const VulkanContext* ctx = nullptr;
  Renderer* renderer = nullptr;
  int width = 0, height = 0;
  std::vector<FoveationLevel> levels;
  int default_level = 0;
  AdaptiveOptions options;
  VolumeCostModel cost;
  CostPredictor active, alternative;
  AdaptController controller;
  std::vector<ProbeRay> dense_probes;
  // Foveated: per level, the probes of the last mask offset (the gaze) and its on-screen rays.
  struct LevelProbes {
    bool valid = false;
    double ox = 0, oy = 0;
    std::size_t on_screen = 0;
    std::vector<ProbeRay> probes;
  };
  mutable std::vector<LevelProbes> probe_cache;
  Buffer readback;

  Impl(AdaptiveOptions o)
      : options(o),
        active(o.predictor),
        alternative(o.predictor == PredictorKind::krls ? PredictorKind::linear : PredictorKind::krls),
        controller(o.config) {}

  bool foveated() const { return !levels.empty(); }

  FrameSituation situation(const Camera& camera, const GazeInput& gaze) const {
    FrameSituation s;
    s.azimuth_deg = camera.azimuth_deg;
    s.elevation_deg = camera.elevation_deg;
    const RenderOptions& ro = options.render;
    if (!foveated()) {
      auto e = cost.estimate(camera, width, height, dense_probes, ro.early_termination, ro.termination_alpha);
      s.levels = {{1.0, static_cast<double>(width) * height, e.samples_per_ray, e.shaded_per_ray, e.jumps_per_ray}};
      s.dense = true;
      s.box_depth = e.box_depth;
      s.hit_fraction = e.hit_fraction;
      s.max_samples = e.max_samples;
      return s;
    }
    s.dense = false;
    s.default_level = default_level;
    const std::size_t want = static_cast<std::size_t>(options.probes) * options.probes;
    if (probe_cache.size() != levels.size()) probe_cache.assign(levels.size(), {});
    for (std::size_t li = 0; li < levels.size(); ++li) {
      const stippling::SamplingMask& m = *levels[li].mask;
      auto g = mask_gaze(m, gaze.x_px, gaze.y_px);
      const double ox = g[0] - m.screen_width, oy = g[1] - m.screen_height;
      LevelProbes& lp = probe_cache[li];
      if (!lp.valid || lp.ox != ox || lp.oy != oy) {
        // Which mask rays land on screen (the compaction's rule) and a strided sample of about
        // `want` of them, with their step factors: a walk over every ray of the mask, so kept
        // while the gaze stays on the same mask offset (a fixation; the benchmark's fixed gaze).
        // About a third of the mask's rays land on screen, so this stride gives about want / 3
        // probes per level and about want over three levels, what a dense frame walks: the
        // earlier stride (a third of it, want per level) made the estimate of three levels
        // 5.4 ms a frame on the 2ffc766 foveated run, 4.7% of T; the walks are the cost, and the
        // same rays every frame of a fixation make the sparser sample a steady bias the
        // regressor learns rather than frame-to-frame jitter.
        const std::size_t n = m.ray_count();
        const std::size_t stride = std::max<std::size_t>(1, n / std::max<std::size_t>(1, want));
        lp = LevelProbes{};
        lp.valid = true;
        lp.ox = ox;
        lp.oy = oy;
        lp.probes.reserve(want + 1);
        for (std::size_t i = 0; i < n; ++i) {
          double sx = std::floor(m.ray_x[i]) + ox, sy = std::floor(m.ray_y[i]) + oy;
          if (sx < 0 || sy < 0 || sx >= m.screen_width || sy >= m.screen_height) continue;
          ++lp.on_screen;
          if (i % stride != 0) continue;
          double x = m.ray_x[i] + ox, y = m.ray_y[i] + oy;
          float f = 1.0f;
          const double ecc = m.view.eccentricity_deg(x, y, g[0], g[1]);
          if (options.foveated.step_factors) {
            // The renderer's own rule (its step table): the options' start and periphery floor.
            f = static_cast<float>(foveated_step_factor(m.acuity, ecc, options.foveated.step_start_deg,
                                                        options.foveated.step_periphery_start_deg));
          }
          lp.probes.push_back({static_cast<float>(x), static_cast<float>(y), f,
                               // The renderer's own rule for where each ray stops (its band rules).
                               foveated_termination_alpha(options.foveated, f, ecc)});
        }
      }
      const std::vector<ProbeRay>& probes = lp.probes;
      const std::size_t on_screen = lp.on_screen;
      auto e = cost.estimate(camera, width, height, probes, ro.early_termination, ro.termination_alpha);
      s.levels.push_back({levels[li].density_scale, static_cast<double>(on_screen), e.samples_per_ray,
                          e.shaded_per_ray, e.jumps_per_ray});
      if (static_cast<int>(li) == default_level) {
        s.box_depth = e.box_depth;
        s.hit_fraction = e.hit_fraction;
        s.max_samples = e.max_samples;
      }
    }
    return s;
  }

  std::array<int, 2> cast_size(const Knobs& k) const {
    if (foveated()) return {width, height};
    return {std::max(16, static_cast<int>(std::lround(width * k.resolution_scale))),
            std::max(16, static_cast<int>(std::lround(height * k.resolution_scale)))};
  }

  struct PassResult {
    double ms = 0;
    double gpu_ms = -1;
    long minor_faults = 0;  // while the pass was recorded, submitted and waited for
    std::uint32_t rays = 0;
    double samples_per_ray = -1;  // count_samples only
  };
  // One pass: host submit -> fence time, rays cast.
  Result<PassResult> pass(const Camera& camera, const GazeInput& gaze, const Knobs& k) {
    RenderOptions ro = options.render;
    ro.step_scale = static_cast<float>(k.step_factor);
    ro.readback = false;
    ro.count_samples = options.count_samples;
    const long faults0 = minor_faults_now();
    if (!foveated()) {
      auto sz = cast_size(k);
      auto f = renderer->render(camera, sz[0], sz[1], ro);
      if (!f) return f.error();
      return PassResult{f->stats.cpu_ms, f->stats.frame_gpu_ms, minor_faults_now() - faults0,
                        static_cast<std::uint32_t>(sz[0] * sz[1]), f->stats.samples_per_ray};
    }
    FoveatedOptions fo = options.foveated;
    fo.render = ro;
    fo.readback = false;
    fo.count_rays = false;
    const FoveationLevel& lv = levels[static_cast<std::size_t>(std::clamp(k.foveation_level, 0, static_cast<int>(levels.size()) - 1))];
    auto f = lv.renderer->render(camera, gaze, fo);
    if (!f) return f.error();
    return PassResult{f->stats.cpu_ms, f->stats.frame_gpu_ms, minor_faults_now() - faults0, 0u, f->stats.samples_per_ray};
  }

  // Untimed: copies the shown image (GENERAL layout) to the host.
  Result<ImageRGBA8> read_back(const Knobs& k) {
    const Image* img = nullptr;
    std::array<int, 2> sz = cast_size(k);
    if (foveated()) {
      img = &levels[static_cast<std::size_t>(std::clamp(k.foveation_level, 0, static_cast<int>(levels.size()) - 1))]
                 .renderer->output_image();
    } else {
      img = &renderer->output_image();
    }
    VkDeviceSize bytes = static_cast<VkDeviceSize>(sz[0]) * sz[1] * 4;
    if (!readback || readback.size() < bytes) {
      auto b = Buffer::create(*ctx, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback);
      if (!b) return b.error();
      readback = std::move(b).value();
    }
    VkImage image = img->get();
    VkBuffer dst = readback.get();
    auto s = ctx->submit_and_wait([&](VkCommandBuffer c) {
      VkMemoryBarrier mb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
      mb.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
      vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &mb, 0, nullptr,
                           0, nullptr);
      VkBufferImageCopy region{};
      region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      region.imageExtent = {static_cast<std::uint32_t>(sz[0]), static_cast<std::uint32_t>(sz[1]), 1};
      vkCmdCopyImageToBuffer(c, image, VK_IMAGE_LAYOUT_GENERAL, dst, 1, &region);
      VkMemoryBarrier hb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      hb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      hb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &hb, 0, nullptr, 0,
                           nullptr);
    });
    if (!s) return s.error().wrap("adaptive: reading the frame back");
    readback.invalidate();
    ImageRGBA8 out(sz[0], sz[1]);
    std::memcpy(out.pixels.data(), readback.mapped(), out.pixels.size());
    if (sz[0] != width || sz[1] != height) return scale_image(out, width, height);
    return out;
  }

  std::array<double, 4> predicted_by(const FrameSituation& s, const Knobs& k) const {
    std::array<double, 4> out{-1, -1, -1, -1};
    const PredictorKind kinds[] = {PredictorKind::krls, PredictorKind::linear, PredictorKind::combined,
                                   PredictorKind::geometric};
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = active.predict_ms(s, k, kinds[i]).value_or(-1);
    return out;
  }

  void train(const FrameSituation& s, const Knobs& k, double ms) {
    active.train(s, k, ms);
    alternative.train(s, k, ms);
  }
};

AdaptiveRenderer::AdaptiveRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AdaptiveRenderer::AdaptiveRenderer(AdaptiveRenderer&&) noexcept = default;
AdaptiveRenderer& AdaptiveRenderer::operator=(AdaptiveRenderer&&) noexcept = default;
AdaptiveRenderer::~AdaptiveRenderer() = default;

Result<AdaptiveRenderer> AdaptiveRenderer::create(const VulkanContext& ctx, Renderer& renderer, const Volume& volume,
                                                  int width, int height, std::vector<FoveationLevel> levels,
                                                  int default_level, AdaptiveOptions options) {
  if (width < 16 || height < 16) return Error{"adaptive: viewport must be at least 16x16"};
  if (!(options.config.target_ms > 0)) return Error{"adaptive: the target frame time must be > 0 ms"};
  for (const auto& l : levels) {
    if (!l.renderer || !l.mask) return Error{"adaptive: a foveation level without renderer or mask"};
    if (l.mask->screen_width != width || l.mask->screen_height != height) {
      return Error{"adaptive: a foveation level's mask serves " + std::to_string(l.mask->screen_width) + "x" +
                   std::to_string(l.mask->screen_height) + ", not the " + std::to_string(width) + "x" +
                   std::to_string(height) + " viewport"};
    }
  }
  if (!levels.empty() && (default_level < 0 || default_level >= static_cast<int>(levels.size()))) {
    return Error{"adaptive: default foveation level out of range"};
  }
  auto impl = std::make_unique<Impl>(options);
  impl->ctx = &ctx;
  impl->renderer = &renderer;
  impl->width = width;
  impl->height = height;
  impl->levels = std::move(levels);
  impl->default_level = impl->levels.empty() ? 0 : default_level;
  impl->cost = VolumeCostModel::create(volume);
  impl->cost.set_transfer_function(renderer.transfer_function());
  impl->dense_probes = grid_probes(width, height, std::max(2, options.probes));
  return AdaptiveRenderer(std::move(impl));
}

void AdaptiveRenderer::set_transfer_function(const TransferFunction& tf) { impl_->cost.set_transfer_function(tf); }

std::vector<Knobs> AdaptiveRenderer::prime_knobs() const {
  const AdaptConfig& c = impl_->options.config;
  const int def = impl_->default_level;
  const double start = std::clamp(c.start_step, c.min_step, c.max_step);
  std::vector<Knobs> out;
  for (int l = 0; l < static_cast<int>(std::max<std::size_t>(1, impl_->levels.size())); ++l) {
    if (l != def) out.push_back({start, 1.0, l});
  }
  out.push_back({std::clamp(2.0 * start, c.min_step, c.max_step), 1.0, def});
  out.push_back({std::clamp(0.5 * start, c.min_step, c.max_step), 1.0, def});
  out.push_back({start, 1.0, def});
  return out;
}

Result<int> AdaptiveRenderer::prime(const Camera& camera, const GazeInput& gaze) {
  const FrameSituation s = impl_->situation(camera, gaze);
  int n = 0;
  auto measure = [&](const Knobs& k) -> Status {
    auto r = impl_->pass(camera, gaze, k);
    if (!r) return r.error().wrap("adaptive: priming the predictor");
    impl_->train(s, k, r->ms);
    impl_->controller.seed(k, r->ms, CostPredictor::work(s, k));
    ++n;
    return ok_status();
  };
  for (const Knobs& k : prime_knobs()) {
    if (auto st = measure(k); !st) return st.error();
  }
  // Where the first plan moves to another mask or resolution, that frame too, so that the first
  // frame shown has a measurement at its own mask to go by (AdaptController::prime_plan).
  if (auto k = impl_->controller.prime_plan(impl_->options.mode, s, impl_->active)) {
    if (auto st = measure(*k); !st) return st.error();
  }
  return n;
}

AdaptivePlan AdaptiveRenderer::plan(const Camera& camera, const GazeInput& gaze) {
  auto t0 = Clock::now();
  AdaptivePlan p;
  p.situation = impl_->situation(camera, gaze);
  p.knobs = impl_->controller.plan(impl_->options.mode, p.situation, impl_->active);
  p.predicted_ms = impl_->active.predict_ms(p.situation, p.knobs);
  p.alternative_ms = impl_->alternative.predict_ms(p.situation, p.knobs);
  p.plan_ms = ms_since(t0);
  p.predicted_by = impl_->predicted_by(p.situation, p.knobs);
  return p;
}

void AdaptiveRenderer::observe(const AdaptivePlan& plan, const Knobs& shown, double frame_ms) {
  impl_->train(plan.situation, shown, frame_ms);
  impl_->controller.observe(shown, frame_ms, plan.predicted_ms, CostPredictor::work(plan.situation, shown));
}

Result<AdaptiveFrame> AdaptiveRenderer::render(const Camera& camera, const GazeInput& gaze, bool readback) {
  const long faults0 = minor_faults_now();
  AdaptivePlan p = plan(camera, gaze);
  AdaptiveFrame f;
  f.situation = p.situation;
  f.knobs = p.knobs;
  f.predicted_ms = p.predicted_ms;
  f.alternative_ms = p.alternative_ms;
  f.predicted_by = p.predicted_by;
  auto first = impl_->pass(camera, gaze, p.knobs);
  if (!first) return first.error();
  f.frame_ms = first->ms;
  f.gpu_ms = first->gpu_ms;
  f.rays = first->rays;
  f.measured_samples_per_ray = first->samples_per_ray;
  f.minor_faults = first->minor_faults;
  double extra_ms = 0;
  auto t_train = Clock::now();
  if (impl_->options.mode == AdaptMode::two_pass) {
    impl_->train(p.situation, p.knobs, first->ms);
    if (auto k2 = impl_->controller.second_pass(p.situation, p.knobs, first->ms)) {
      auto pred2 = impl_->active.predict_ms(p.situation, *k2);
      auto alt2 = impl_->alternative.predict_ms(p.situation, *k2);
      auto by2 = impl_->predicted_by(p.situation, *k2);
      extra_ms += ms_since(t_train);
      auto second = impl_->pass(camera, gaze, *k2);
      if (!second) return second.error();
      t_train = Clock::now();
      f.frame_ms += second->ms;
      f.minor_faults += second->minor_faults;
      f.gpu_ms = f.gpu_ms > 0 && second->gpu_ms > 0 ? f.gpu_ms + second->gpu_ms : -1;
      for (std::size_t i = 0; i < f.predicted_by.size(); ++i) {
        f.predicted_by[i] = f.predicted_by[i] > 0 && by2[i] > 0 ? f.predicted_by[i] + by2[i] : -1;
      }
      f.rays = second->rays;
      f.measured_samples_per_ray = second->samples_per_ray;
      f.knobs = *k2;
      f.passes = 2;
      if (f.predicted_ms && pred2) f.predicted_ms = *f.predicted_ms + *pred2;
      if (f.alternative_ms && alt2) f.alternative_ms = *f.alternative_ms + *alt2;
      impl_->train(p.situation, *k2, second->ms);
    }
    impl_->controller.observe(f.knobs, f.frame_ms, f.predicted_ms, CostPredictor::work(p.situation, f.knobs));
  } else {
    observe(p, f.knobs, f.frame_ms);
  }
  extra_ms += ms_since(t_train);
  f.predictor_ms = p.plan_ms + extra_ms;
  const auto& lv = p.situation.levels[static_cast<std::size_t>(
      std::clamp(f.knobs.foveation_level, 0, static_cast<int>(p.situation.levels.size()) - 1))];
  f.estimated_samples_per_ray = lv.samples_per_ray / std::max(f.knobs.step_factor, 1e-3);
  f.estimated_shaded_per_ray = std::max(0.0, lv.shaded_per_ray) / std::max(f.knobs.step_factor, 1e-3);
  f.estimated_jumps_per_ray = lv.jumps_per_ray;
  if (impl_->foveated()) f.rays = static_cast<std::uint32_t>(lv.rays);
  f.minor_faults_host = minor_faults_now() - faults0 - f.minor_faults;
  if (readback) {
    auto img = impl_->read_back(f.knobs);
    if (!img) return img.error();
    f.image = std::move(img).value();
  }
  return f;
}

AdaptMode AdaptiveRenderer::mode() const { return impl_->options.mode; }
bool AdaptiveRenderer::foveated() const { return impl_->foveated(); }
const AdaptController& AdaptiveRenderer::controller() const { return impl_->controller; }
std::array<int, 2> AdaptiveRenderer::cast_size(const Knobs& k) const { return impl_->cast_size(k); }

ImageRGBA8 scale_image(const ImageRGBA8& src, int width, int height) {
  ImageRGBA8 out(width, height);
  if (src.width <= 0 || src.height <= 0) return out;
  for (int y = 0; y < height; ++y) {
    double fy = std::clamp((y + 0.5) * src.height / height - 0.5, 0.0, src.height - 1.0);
    int y0 = static_cast<int>(fy), y1 = std::min(y0 + 1, src.height - 1);
    double wy = fy - y0;
    for (int x = 0; x < width; ++x) {
      double fx = std::clamp((x + 0.5) * src.width / width - 0.5, 0.0, src.width - 1.0);
      int x0 = static_cast<int>(fx), x1 = std::min(x0 + 1, src.width - 1);
      double wx = fx - x0;
      const std::uint8_t *a = src.at(x0, y0), *b = src.at(x1, y0), *c = src.at(x0, y1), *d = src.at(x1, y1);
      std::uint8_t px[4];
      for (int ch = 0; ch < 4; ++ch) {
        double v = (1 - wy) * ((1 - wx) * a[ch] + wx * b[ch]) + wy * ((1 - wx) * c[ch] + wx * d[ch]);
        px[ch] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
      }
      out.set(x, y, px[0], px[1], px[2], px[3]);
    }
  }
  return out;
}

}  // namespace gazecast::renderer
