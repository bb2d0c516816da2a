#include "gazecast/renderer/foveated_session.hpp"

#include "window_swapchain.hpp"

#define GLFW_INCLUDE_NONE
#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>
#include <sstream>

#include "gazecast/common/files.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/renderer/adaptive.hpp"
#include "gazecast/renderer/camera_path.hpp"

namespace gazecast::renderer {
namespace {

using Clock = std::chrono::steady_clock;

// Window and swapchain plumbing shared with the dense viewer (window_swapchain.hpp).
using detail::create_frame_sync;
using detail::create_swapchain;
using detail::FrameSync;
using detail::GlfwSession;
using detail::Surface;
using detail::Swapchain;
using detail::Window;


// Input state shared with the GLFW callbacks.
struct Controls {
  Camera camera;
  bool foveated = true, show_fixation = true, sparse = false, temporal = true;
  int preset_request = -1;
  bool dragging = false;
  double last_x = 0, last_y = 0;
  double mouse_x = 0, mouse_y = 0;
};

Controls* controls_of(GLFWwindow* w) { return static_cast<Controls*>(glfwGetWindowUserPointer(w)); }

void install_callbacks(GLFWwindow* window) {
  glfwSetMouseButtonCallback(window, [](GLFWwindow* w, int button, int action, int) {
    Controls* c = controls_of(w);
    if (button == GLFW_MOUSE_BUTTON_LEFT) c->dragging = action == GLFW_PRESS;
    glfwGetCursorPos(w, &c->last_x, &c->last_y);
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* w, double x, double y) {
    Controls* c = controls_of(w);
    c->mouse_x = x;
    c->mouse_y = y;
    if (c->dragging) {
      c->camera.azimuth_deg -= static_cast<float>((x - c->last_x) * 0.4);
      c->camera.elevation_deg = std::clamp(c->camera.elevation_deg + static_cast<float>((y - c->last_y) * 0.4), -89.0f, 89.0f);
    }
    c->last_x = x;
    c->last_y = y;
  });
  glfwSetScrollCallback(window, [](GLFWwindow* w, double, double yoff) {
    Controls* c = controls_of(w);
    c->camera.distance = std::clamp(c->camera.distance * static_cast<float>(std::pow(0.9, yoff)), 0.3f, 50.0f);
  });
  glfwSetKeyCallback(window, [](GLFWwindow* w, int key, int, int action, int) {
    if (action != GLFW_PRESS) return;
    Controls* c = controls_of(w);
    if (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q) glfwSetWindowShouldClose(w, GLFW_TRUE);
    if (key == GLFW_KEY_F) c->foveated = !c->foveated;
    if (key == GLFW_KEY_G) c->show_fixation = !c->show_fixation;
    if (key == GLFW_KEY_P) c->sparse = !c->sparse;
    if (key == GLFW_KEY_T) c->temporal = !c->temporal;
    if (key >= GLFW_KEY_1 && key <= GLFW_KEY_9) c->preset_request = key - GLFW_KEY_1;
  });
}

void draw_cross(ImageRGBA8& img, int gx, int gy) {
  for (int d = -12; d <= 12; ++d) {
    if (std::abs(d) <= 3) continue;
    for (int t = -1; t <= 1; ++t) {
      auto put = [&](int x, int y) {
        if (x >= 0 && y >= 0 && x < img.width && y < img.height) img.set(x, y, 255, 40, 40, 255);
      };
      put(gx + d, gy + t);
      put(gx + t, gy + d);
    }
  }
}

// --record-sequence: a key whenever the camera moved (at most every 0.1 s) or the transfer
// function changed, and one for the final view.
class SequenceRecorder {
 public:
  SequenceRecorder(std::string volume, std::string tf) : pending_tf_(std::move(tf)) { path_.volume = std::move(volume); }
  void transfer_function(std::string spec) { pending_tf_ = std::move(spec); }
  void frame(double now_s, const Camera& cam) {
    if (origin_ < 0) origin_ = now_s;  // the path starts with the first frame shown
    const double t_s = now_s - origin_;
    last_cam_ = cam;
    last_t_ = t_s;
    if (!path_.keys.empty()) {
      const CameraKey& k = path_.keys.back();
      CameraKey now = key_from_camera(t_s, cam);
      bool moved = now.eye != k.eye || now.target != k.target || now.up != k.up || now.fov_y_deg != k.fov_y_deg;
      if (pending_tf_.empty() && (!moved || t_s - k.time_s < 0.1)) return;
      if (!(t_s > k.time_s)) return;  // the same instant: the next frame takes it
    }
    CameraKey key = key_from_camera(t_s, cam);
    key.transfer_function = std::exchange(pending_tf_, std::string());
    path_.keys.push_back(std::move(key));
  }
  Status save(const std::filesystem::path& file) {
    if (!path_.keys.empty() && last_t_ > path_.keys.back().time_s) path_.keys.push_back(key_from_camera(last_t_, last_cam_));
    auto s = save_camera_path(file, path_);
    if (s) log::info("view: recorded ", path_.keys.size(), " key frames (", path_.duration_s(), " s) to ", file.string());
    return s;
  }

 private:
  CameraPath path_;
  std::string pending_tf_;
  Camera last_cam_;
  double last_t_ = 0;
  double origin_ = -1;
};

}  // namespace

Result<SessionReport> run_session(const SessionOptions& opt, const Volume& volume, const TransferFunction& tf,
                                  const Camera& camera, const stippling::SamplingMask& mask, gaze::GazeSource* source) {
  if (!source && !(opt.mouse_gaze && !opt.headless)) return Error{"view: no gaze source (mouse gaze needs a window)"};
  if (opt.headless && opt.max_frames <= 0) return Error{"view: a headless session needs --frames > 0"};
  const int w = mask.screen_width, h = mask.screen_height;
  GazeMapper mapper{mask.view, opt.gaze_display_width, opt.gaze_display_height, opt.gaze_in_viewport};
  SaccadeDetector saccades(mask.view.display.pixels_per_degree());
  SessionReport report;
  Controls controls;
  controls.camera = camera;
  controls.foveated = opt.foveated;
  controls.show_fixation = opt.show_fixation;
  controls.sparse = opt.sparse_only;
  controls.temporal = opt.foveated_options.temporal;
  std::array<double, 2> gaze{w / 2.0, h / 2.0};
  const auto start = Clock::now();
  const std::vector<std::string> presets = preset_names();

  // Samples the gaze for this frame; returns whether a saccade began since the last frame.
  auto next_gaze = [&]() -> bool {
    std::int64_t now_us = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - start).count();
    if (opt.mouse_gaze && !opt.headless) {
      gaze = {controls.mouse_x, controls.mouse_y};
      saccades.add({now_us, gaze[0] + mask.view.origin_x_px, gaze[1] + mask.view.origin_y_px, true, std::nullopt});
    } else if (auto s = source->sample_at(now_us)) {
      if (s->valid && std::isfinite(s->x_px) && std::isfinite(s->y_px)) {
        gaze = mapper.to_viewport(s->x_px, s->y_px);
        auto d = *s;
        d.x_px = gaze[0] + mask.view.origin_x_px;
        d.y_px = gaze[1] + mask.view.origin_y_px;
        saccades.add(d);
      }
    }
    bool jumped = saccades.took_saccade();
    report.saccades += jumped;
    return jumped;
  };

  ContextOptions co = opt.context;
  std::optional<GlfwSession> glfw;
  Window window;
  if (!opt.headless) {
    glfw.emplace();
    if (!glfw->ok) return Error{"view: GLFW could not start (is DISPLAY set and an X server running?)"};
    if (!glfwVulkanSupported()) return Error{"view: GLFW finds no Vulkan loader"};
    glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
    glfwWindowHint(GLFW_RESIZABLE, GLFW_FALSE);
    window.w = glfwCreateWindow(w, h, opt.title.c_str(), nullptr, nullptr);
    if (!window.w) return Error{"view: could not create a " + std::to_string(w) + "x" + std::to_string(h) + " window"};
    std::uint32_t n_ext = 0;
    const char** exts = glfwGetRequiredInstanceExtensions(&n_ext);
    if (!exts) return Error{"view: GLFW reports no Vulkan surface extensions for this window system"};
    for (std::uint32_t i = 0; i < n_ext; ++i) co.instance_extensions.emplace_back(exts[i]);
    co.swapchain = true;
  }
  auto ctx = VulkanContext::create(co);
  if (!ctx) return ctx.error().wrap("view");
  auto renderer = Renderer::create(*ctx, volume, tf);
  if (!renderer) return renderer.error();
  auto fov = FoveatedRenderer::create(*ctx, *renderer, mask);
  if (!fov) return fov.error();
  FoveatedOptions fo = opt.foveated_options;
  RenderOptions ro = fo.render;
  std::optional<SequenceRecorder> recorder;
  if (!opt.record_sequence.empty()) recorder.emplace(opt.volume_name, opt.tf_spec);
  // Frame-time target: one adaptive front end per mode (F switches between them).
  std::optional<AdaptiveRenderer> adapt_dense, adapt_fov;
  if (opt.target_ms > 0) {
    AdaptiveOptions ao;
    ao.mode = opt.adapt;
    ao.config.target_ms = opt.target_ms;
    ao.render = ro;
    ao.foveated = fo;
    auto d = AdaptiveRenderer::create(*ctx, *renderer, volume, w, h, {}, 0, ao);
    if (!d) return d.error();
    adapt_dense.emplace(std::move(d).value());
    auto f = AdaptiveRenderer::create(*ctx, *renderer, volume, w, h, {{&*fov, &mask, 1.0}}, 0, ao);
    if (!f) return f.error();
    adapt_fov.emplace(std::move(f).value());
    log::info("view: holding ", opt.target_ms, " ms per frame (", to_string(opt.adapt), ")");
  }

  auto apply_preset = [&]() -> Status {
    if (controls.preset_request < 0) return ok_status();
    int i = std::exchange(controls.preset_request, -1);
    if (i >= static_cast<int>(presets.size())) return ok_status();
    auto p = preset(presets[static_cast<std::size_t>(i)]);
    if (!p) return p.error();
    log::info("view: transfer function ", p->name);
    if (recorder) recorder->transfer_function(p->name);
    if (auto s = renderer->set_transfer_function(*p); !s) return s;  // the foveated renderer sees it itself
    for (auto* a : {adapt_dense ? &*adapt_dense : nullptr, adapt_fov ? &*adapt_fov : nullptr}) {
      if (a) a->set_transfer_function(*p);
    }
    return ok_status();
  };
  auto session_time = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  auto adaptive_for = [&]() -> AdaptiveRenderer* {
    if (opt.target_ms <= 0) return nullptr;
    return controls.foveated ? &*adapt_fov : &*adapt_dense;
  };

  if (opt.headless) {
    std::ostringstream csv;
    csv << "frame,t_ms,mode,gaze_x,gaze_y,saccade,frames_averaged,frame_ms,compact_ms,raycast_ms,recon_ms,temporal_ms,"
           "rays_cast,step_factor,resolution_scale,predicted_ms\n";
    if (!opt.record_dir.empty()) std::filesystem::create_directories(opt.record_dir);
    double total = 0;
    for (int i = 0; i < opt.max_frames; ++i) {
      if (opt.spin) controls.camera.azimuth_deg += 2.0f;
      bool jumped = next_gaze();
      double t_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
      ImageRGBA8 img;
      FoveatedStats st;
      double ms = 0;
      fo.sparse_only = controls.sparse;
      fo.readback = opt.record_png && !opt.record_dir.empty();
      fo.count_rays = true;
      if (recorder) recorder->frame(session_time(), controls.camera);
      Knobs knobs;
      knobs.step_factor = ro.step_scale;
      double predicted = -1;
      if (AdaptiveRenderer* ad = adaptive_for()) {
        auto f = ad->render(controls.camera, {gaze[0], gaze[1], jumped}, fo.readback);
        if (!f) return f.error();
        ms = f->frame_ms;
        knobs = f->knobs;
        predicted = f->predicted_ms.value_or(-1);
        st.rays_cast = f->rays;
        st.cpu_ms = ms;
        img = std::move(f->image);
      } else if (controls.foveated) {
        auto f = fov->render(controls.camera, {gaze[0], gaze[1], jumped}, fo);
        if (!f) return f.error();
        st = f->stats;
        ms = st.cpu_ms;
        img = std::move(f->image);
      } else {
        RenderOptions r = ro;
        r.readback = fo.readback;
        auto f = renderer->render(controls.camera, w, h, r);
        if (!f) return f.error();
        ms = f->stats.cpu_ms;
        st.raycast_gpu_ms = f->stats.raycast_gpu_ms;
        st.rays_cast = static_cast<std::uint32_t>(w * h);
        img = std::move(f->image);
      }
      total += ms;
      auto g = mask_gaze(mask, gaze[0], gaze[1]);
      if (!img.pixels.empty()) {
        for (std::size_t k = 3; k < img.pixels.size(); k += 4) img.pixels[k] = 255;
        if (controls.show_fixation) draw_cross(img, g[0], g[1]);
        char name[64];
        std::snprintf(name, sizeof(name), "frame_%05d.png", i);
        if (auto s = write_png(opt.record_dir / name, img); !s) return s.error();
      }
      csv << i << ',' << t_ms << ',' << (controls.foveated ? (controls.sparse ? "sparse" : "foveated") : "regular") << ','
          << g[0] << ',' << g[1] << ',' << jumped << ',' << st.frames_averaged << ',' << ms << ',' << st.compact_gpu_ms
          << ',' << st.raycast_gpu_ms << ',' << st.reconstruct_gpu_ms << ',' << st.temporal_gpu_ms << ',' << st.rays_cast
          << ',' << knobs.step_factor << ',' << knobs.resolution_scale << ',' << predicted << '\n';
      ++report.frames;
      if (opt.on_frame) opt.on_frame(report.frames);
    }
    report.mean_frame_ms = report.frames ? total / report.frames : 0;
    if (recorder) {
      if (auto s = recorder->save(opt.record_sequence); !s) return s.error();
    }
    if (!opt.record_dir.empty()) {
      if (auto s = write_text_atomic(opt.record_dir / "frames.csv", csv.str()); !s) return s.error();
    }
    return report;
  }

  // ---- Window ----
  if (!ctx->queue_has_graphics()) return Error{"view: the chosen device's queue cannot blit (no graphics queue)"};
  Surface surface{ctx->instance()};
  VkResult r = glfwCreateWindowSurface(ctx->instance(), window.w, nullptr, &surface.s);
  if (r != VK_SUCCESS) return vk_error("view: glfwCreateWindowSurface", r);
  VkBool32 present_ok = VK_FALSE;
  vkGetPhysicalDeviceSurfaceSupportKHR(ctx->physical_device(), ctx->queue_family(), surface.s, &present_ok);
  if (!present_ok) return Error{"view: the device's queue cannot present to this window"};
  if (!ctx->supports_optimal_features(VK_FORMAT_R8G8B8A8_UNORM, VK_FORMAT_FEATURE_BLIT_SRC_BIT)) {
    return Error{"view: RGBA8 images cannot be blit sources on this device"};
  }
  Swapchain swapchain;
  if (auto s = create_swapchain(*ctx, surface.s, window.w, swapchain, "view", false); !s) return s.error();
  glfwSetWindowUserPointer(window.w, &controls);
  install_callbacks(window.w);

  // A 1x1 red image, blitted (scaled) into two bars for the fixation cross.
  Image::Desc md;
  md.extent = {1, 1, 1};
  md.usage = VK_IMAGE_USAGE_TRANSFER_SRC_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
  auto marker = Image::create(*ctx, md);
  if (!marker) return marker.error();
  VkImage marker_img = marker->get();
  if (auto s = ctx->submit_and_wait([&](VkCommandBuffer c) {
        transition_image(c, marker_img, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                         VK_ACCESS_TRANSFER_WRITE_BIT);
        VkClearColorValue red{};
        red.float32[0] = 1.0f;
        red.float32[1] = 0.15f;
        red.float32[2] = 0.15f;
        red.float32[3] = 1.0f;
        VkImageSubresourceRange range{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        vkCmdClearColorImage(c, marker_img, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &red, 1, &range);
        transition_image(c, marker_img, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL,
                         VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_TRANSFER_READ_BIT);
      });
      !s) {
    return s.error();
  }

  VkDevice dev = ctx->device();
  FrameSync frame;
  if (auto s = create_frame_sync(*ctx, frame, "view"); !s) return s.error();
  VkCommandBuffer cmd = frame.cmd;

  double total_ms = 0, smoothed = 0;
  Knobs last_knobs;
  double last_adapt_ms = -1;
  auto last_title = Clock::now();
  bool need_recreate = false;
  while (!glfwWindowShouldClose(window.w)) {
    glfwPollEvents();
    if (auto s = apply_preset(); !s) return s.error();
    if (opt.spin) controls.camera.azimuth_deg += 2.0f;
    if (need_recreate) {
      vkDeviceWaitIdle(dev);
      if (auto s = create_swapchain(*ctx, surface.s, window.w, swapchain, "view", false); !s) return s.error();
      need_recreate = false;
    }
    bool jumped = next_gaze();
    auto t0 = Clock::now();
    std::uint32_t index = 0;
    r = vkAcquireNextImageKHR(dev, swapchain.sc, UINT64_MAX, frame.acquired.get(), VK_NULL_HANDLE, &index);
    if (r == VK_ERROR_OUT_OF_DATE_KHR) {
      need_recreate = true;
      continue;
    }
    if (r != VK_SUCCESS && r != VK_SUBOPTIMAL_KHR) return vk_error("vkAcquireNextImageKHR", r);
    VkImage target = swapchain.images[index];
    vkResetCommandBuffer(cmd, 0);
    VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    vkBeginCommandBuffer(cmd, &bi);
    fo.sparse_only = controls.sparse;
    fo.temporal = controls.temporal;
    fo.readback = false;
    fo.count_rays = false;
    VkImage source_img = VK_NULL_HANDLE;
    int src_w = w, src_h = h;
    if (recorder) recorder->frame(session_time(), controls.camera);
    if (AdaptiveRenderer* ad = adaptive_for()) {
      // Planned, cast and timed by the adaptive front end (its own submission); this command
      // buffer only scales the result onto the swapchain.
      auto f = ad->render(controls.camera, {gaze[0], gaze[1], jumped}, false);
      if (!f) return f.error();
      last_knobs = f->knobs;
      last_adapt_ms = f->frame_ms;
      if (controls.foveated) {
        source_img = fov->output_image().get();
      } else {
        source_img = renderer->output_image().get();
        src_w = renderer->width();
        src_h = renderer->height();
      }
    } else if (controls.foveated) {
      if (auto s = fov->record(cmd, controls.camera, {gaze[0], gaze[1], jumped}, fo); !s) return s.error();
      source_img = fov->output_image().get();
    } else {
      if (auto s = renderer->resize(w, h); !s) return s.error();
      if (auto s = renderer->record_dense(cmd, controls.camera, ro); !s) return s.error();
      source_img = renderer->output_image().get();
    }
    transition_image(cmd, target, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                     VK_ACCESS_TRANSFER_WRITE_BIT);
    const int dw = static_cast<int>(swapchain.extent.width), dh = static_cast<int>(swapchain.extent.height);
    VkImageBlit blit{};
    blit.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.srcOffsets[1] = {src_w, src_h, 1};
    blit.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    blit.dstOffsets[1] = {dw, dh, 1};
    vkCmdBlitImage(cmd, source_img, VK_IMAGE_LAYOUT_GENERAL, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &blit,
                   src_w == w && src_h == h ? VK_FILTER_NEAREST : VK_FILTER_LINEAR);
    if (controls.show_fixation) {
      auto g = mask_gaze(mask, gaze[0], gaze[1]);
      int gx = g[0] * dw / w, gy = g[1] * dh / h;
      VkMemoryBarrier waw{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      waw.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      waw.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &waw, 0, nullptr, 0,
                           nullptr);
      for (auto [x0, y0, x1, y1] : {std::array<int, 4>{gx - 12, gy - 1, gx + 13, gy + 2}, {gx - 1, gy - 12, gx + 2, gy + 13}}) {
        x0 = std::clamp(x0, 0, dw);
        x1 = std::clamp(x1, 0, dw);
        y0 = std::clamp(y0, 0, dh);
        y1 = std::clamp(y1, 0, dh);
        if (x1 <= x0 || y1 <= y0) continue;
        VkImageBlit mb{};
        mb.srcSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        mb.srcOffsets[1] = {1, 1, 1};
        mb.dstSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        mb.dstOffsets[0] = {x0, y0, 0};
        mb.dstOffsets[1] = {x1, y1, 1};
        vkCmdBlitImage(cmd, marker_img, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, target,
                       VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &mb, VK_FILTER_NEAREST);
      }
    }
    transition_image(cmd, target, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR,
                     VK_ACCESS_TRANSFER_WRITE_BIT, 0);
    vkEndCommandBuffer(cmd);
    auto presented = submit_present_wait(*ctx, swapchain, cmd, frame.acquired.get(), index, frame.fence.get(), "view");
    if (!presented) return presented.error();
    if (*presented) need_recreate = true;
    double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    ++report.frames;
    total_ms += ms;
    smoothed = report.frames == 1 ? ms : 0.8 * smoothed + 0.2 * ms;
    if (Clock::now() - last_title > std::chrono::milliseconds(250) || report.frames == 1) {
      last_title = Clock::now();
      char title[320];
      if (controls.foveated) {
        FoveatedStats st = fov->read_stats();
        std::snprintf(title, sizeof(title),
                      "%s - foveated%s - %.1f ms/frame (compact %.1f, raycast %.1f, recon %.1f, temporal %.1f ms GPU; "
                      "%d frames averaged)",
                      opt.title.c_str(), controls.sparse ? " (sparse samples)" : "", smoothed, st.compact_gpu_ms,
                      st.raycast_gpu_ms, st.reconstruct_gpu_ms, st.temporal_gpu_ms, st.frames_averaged);
      } else {
        FoveatedStats none;
        std::snprintf(title, sizeof(title), "%s - regular - %.1f ms/frame (raycast %.1f ms GPU)", opt.title.c_str(),
                      smoothed, renderer->read_timings().raycast_gpu_ms);
        (void)none;
      }
      if (opt.target_ms > 0) {
        char more[160];
        std::snprintf(more, sizeof(more), " - target %.0f ms (%s): cast %.1f ms, step %.2f, resolution %.2f", opt.target_ms,
                      to_string(opt.adapt), last_adapt_ms, last_knobs.step_factor, last_knobs.resolution_scale);
        std::strncat(title, more, sizeof(title) - std::strlen(title) - 1);
      }
      glfwSetWindowTitle(window.w, title);
    }
    if (opt.on_frame) opt.on_frame(report.frames);
    if (opt.max_frames > 0 && report.frames >= opt.max_frames) break;
  }
  vkDeviceWaitIdle(dev);
  report.mean_frame_ms = report.frames ? total_ms / report.frames : 0;
  if (recorder) {
    if (auto s = recorder->save(opt.record_sequence); !s) return s.error();
  }
  return report;
}

}  // namespace gazecast::renderer
