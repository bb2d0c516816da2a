#include "gazecast/client/wall_content.hpp"

#include <chrono>
#include <cstring>

#include "gazecast/common/log.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/renderer/camera_path.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::client {

struct WallCamera::Path {
  renderer::CameraPath path;
};

Result<WallCamera> WallCamera::create(const ContentConfig& config, const std::array<double, 3>& half_extent, int wall_width,
                                      int wall_height) {
  WallCamera c;
  c.config_ = config;
  c.half_ = half_extent;
  c.aspect_ = static_cast<float>(wall_width) / static_cast<float>(wall_height);
  if (config.camera != "orbit") {
    auto p = renderer::load_camera_path(config.camera);
    if (!p) return p.error();
    c.path_ = std::make_shared<const Path>(Path{std::move(p).value()});
  }
  return c;
}

renderer::Camera WallCamera::at(std::int64_t frame) const {
  const double t = static_cast<double>(frame) / config_.fps;
  if (path_) return path_->path.camera_at(t);
  renderer::Camera cam = renderer::frame_box(half_, aspect_, static_cast<float>(30.0 + config_.orbit_deg_per_s * t), 20.0f);
  cam.distance /= static_cast<float>(config_.zoom);
  return cam;
}

std::optional<std::string> WallCamera::transfer_function_at(std::int64_t frame) const {
  if (!path_) return std::nullopt;
  return path_->path.transfer_function_at(static_cast<double>(frame) / config_.fps);
}

namespace {

// A Vulkan context, the volume on it, its transfer function and the wall camera: what a rank's
// nodes and the reference render share.
class VolumeScene {
 public:
  static Result<VolumeScene> create(const ContentConfig& c, int wall_width, int wall_height) {
    if (c.volume.empty()) return Error{"volume content needs a volume (--volume FILE or synthetic:<kind>[:<size>])"};
    VolumeScene s;
    s.config_ = c;
    auto tf = renderer::transfer_function_from_spec(c.transfer_function);
    if (!tf) return tf.error().wrap("transfer function '" + c.transfer_function + "'");
    auto vol = renderer::load_volume(c.volume);
    if (!vol) return vol.error();
    auto cam = WallCamera::create(c, vol->half_extent(), wall_width, wall_height);
    if (!cam) return cam.error();
    renderer::ContextOptions co;
    co.device = c.device;
    auto ctx = renderer::VulkanContext::create(co);
    if (!ctx) return ctx.error().wrap("Vulkan");
    s.context_ = std::make_unique<renderer::VulkanContext>(std::move(ctx).value());
    s.info_ = {{"volume", c.volume}, {"volume_name", vol->name}, {"dims", vol->dims}, {"vulkan_device", s.context_->info().name}};
    auto rnd = renderer::Renderer::create(*s.context_, *vol, *tf);
    if (!rnd) return rnd.error().wrap("renderer");
    s.renderer_ = std::make_unique<renderer::Renderer>(std::move(rnd).value());
    s.camera_.emplace(std::move(cam).value());
    return s;
  }

  // Switches the transfer function where the camera path says so.
  Status prepare(std::int64_t frame) {
    auto tf = camera_->transfer_function_at(frame);
    if (tf == current_tf_) return ok_status();
    current_tf_ = tf;
    auto t = renderer::transfer_function_from_spec(tf ? *tf : config_.transfer_function);
    if (!t) return t.error().wrap("camera path's transfer function");
    return renderer_->set_transfer_function(*t);
  }

  Result<renderer::Frame> render(const renderer::Camera& cam, int width, int height, ContentTimes& times,
                                 bool count_samples = false) {
    renderer::RenderOptions ro;
    ro.readback = true;
    ro.count_samples = count_samples;
    const auto t0 = std::chrono::steady_clock::now();
    auto f = renderer_->render(cam, width, height, ro);
    if (!f) return f.error().wrap("render");
    const double total = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double cast = f->stats.raycast_gpu_ms >= 0 ? std::min(total, f->stats.raycast_gpu_ms) : total;
    times.render_ms += cast;
    times.readback_ms += total - cast;
    if (count_samples) {
      // Per column: samples over the rows, plus a few samples' worth per ray (its set-up and
      // empty-space jumps, which take no sample), so empty columns are not free.
      constexpr double kRayWork = 4;
      const auto counts = renderer_->sample_counts(static_cast<std::size_t>(width) * height);
      times.column_work.assign(static_cast<std::size_t>(width), kRayWork * height);
      if (counts.size() == static_cast<std::size_t>(width) * height)
        for (int y = 0; y < height; ++y)
          for (int x = 0; x < width; ++x)
            times.column_work[static_cast<std::size_t>(x)] += counts[static_cast<std::size_t>(y) * width + x];
    }
    return f;
  }

  const WallCamera& camera() const { return *camera_; }
  const nlohmann::json& info() const { return info_; }

 private:
  ContentConfig config_;
  std::unique_ptr<renderer::VulkanContext> context_;
  std::unique_ptr<renderer::Renderer> renderer_;
  std::optional<WallCamera> camera_;
  std::optional<std::string> current_tf_;
  nlohmann::json info_;
};

class SyntheticContent final : public WallContent {
 public:
  explicit SyntheticContent(const ContentConfig& c) : config_(c), scene_(1024, 1) {}
  Result<ContentTimes> render(std::int64_t frame, ImageRGBA8& wall) override {
    const auto t0 = std::chrono::steady_clock::now();
    // The scene draws whole frames; a rank draws it all and encodes its regions of it.
    scene_.render(static_cast<int>(frame), config_.fps, wall.width, wall.height, wall);
    ContentTimes t;
    t.render_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return t;
  }
  nlohmann::json describe() const override { return {{"kind", "synthetic"}}; }

 private:
  ContentConfig config_;
  encoder::SyntheticScene scene_;
};

class VolumeContent final : public WallContent {
 public:
  VolumeContent(VolumeScene scene, const encoder::WallLayout& layout, const std::vector<int>& nodes)
      : scene_(std::move(scene)), layout_(layout), nodes_(nodes) {}
  Result<ContentTimes> render(std::int64_t frame, ImageRGBA8& wall) override {
    ContentTimes t;
    if (auto st = scene_.prepare(frame); !st) return st.error();
    const renderer::Camera cam = scene_.camera().at(frame);
    for (int k : nodes_) {
      const encoder::NodeRegion& n = layout_.nodes[static_cast<std::size_t>(k)];
      auto f = scene_.render(renderer::sub_frustum(cam, layout_.width_px, layout_.height_px, n.x, n.y), n.width, n.height, t);
      if (!f) return f.error().wrap("node " + std::to_string(k));
      const auto row = static_cast<std::size_t>(n.width) * 4;
      for (int y = 0; y < n.height; ++y) std::memcpy(wall.at(n.x, n.y + y), f->image.at(0, y), row);
    }
    return t;
  }
  bool supports_strips() const override { return true; }
  Result<ContentTimes> render_strip(std::int64_t frame, int x0, int x1, ImageRGBA8& wall) override {
    ContentTimes t;
    if (x0 < 0 || x1 > layout_.width_px || x1 <= x0) return Error{"strip [" + std::to_string(x0) + ", " + std::to_string(x1) + ") is outside the wall"};
    if (auto st = scene_.prepare(frame); !st) return st.error();
    const renderer::Camera cam = scene_.camera().at(frame);
    const int w = x1 - x0, h = layout_.height_px;
    auto f = scene_.render(renderer::sub_frustum(cam, layout_.width_px, layout_.height_px, x0, 0), w, h, t, true);
    if (!f) return f.error().wrap("strip [" + std::to_string(x0) + ", " + std::to_string(x1) + ")");
    const auto row = static_cast<std::size_t>(w) * 4;
    for (int y = 0; y < h; ++y) std::memcpy(wall.at(x0, y), f->image.at(0, y), row);
    return t;
  }
  nlohmann::json describe() const override {
    nlohmann::json j = scene_.info();
    j["kind"] = "volume";
    return j;
  }

 private:
  VolumeScene scene_;
  encoder::WallLayout layout_;
  std::vector<int> nodes_;
};

}  // namespace

Result<std::unique_ptr<WallContent>> make_wall_content(const ContentConfig& c, const encoder::WallLayout& layout,
                                                       const std::vector<int>& nodes) {
  if (c.fps <= 0) return Error{"content: fps must be positive"};
  if (c.kind == "synthetic") return std::unique_ptr<WallContent>(std::make_unique<SyntheticContent>(c));
  if (c.kind != "volume") return Error{"unknown content '" + c.kind + "' (synthetic | volume)"};
  auto scene = VolumeScene::create(c, layout.width_px, layout.height_px);
  if (!scene) return scene.error();
  return std::unique_ptr<WallContent>(std::make_unique<VolumeContent>(std::move(scene).value(), layout, nodes));
}

struct ReferenceRenderer::Impl {
  VolumeScene scene;
  int width = 0, height = 0;
};

ReferenceRenderer::ReferenceRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ReferenceRenderer::ReferenceRenderer(ReferenceRenderer&&) noexcept = default;
ReferenceRenderer& ReferenceRenderer::operator=(ReferenceRenderer&&) noexcept = default;
ReferenceRenderer::~ReferenceRenderer() = default;

Result<ReferenceRenderer> ReferenceRenderer::create(const ContentConfig& c, int wall_width, int wall_height) {
  auto scene = VolumeScene::create(c, wall_width, wall_height);
  if (!scene) return scene.error();
  return ReferenceRenderer(std::make_unique<Impl>(Impl{std::move(scene).value(), wall_width, wall_height}));
}

Result<ImageRGBA8> ReferenceRenderer::render(std::int64_t frame) {
  if (auto st = impl_->scene.prepare(frame); !st) return st.error();
  ContentTimes t;
  auto f = impl_->scene.render(impl_->scene.camera().at(frame), impl_->width, impl_->height, t);
  if (!f) return f.error();
  return std::move(f->image);
}

}  // namespace gazecast::client
