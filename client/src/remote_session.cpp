#include "gazecast/client/remote_session.hpp"

#include <chrono>
#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "gazecast/client/display.hpp"
#include "gazecast/client/remote_levels.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/encoder/wall_encoder.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/source.hpp"
#include "gazecast/renderer/foveated_session.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::client {
namespace gr = gazecast::renderer;

namespace {

struct LoadedMask {
  stippling::SamplingMask mask;
  std::uint64_t hash = 0;
};

Result<LoadedMask> load_mask(const std::filesystem::path& file) {
  auto mask = stippling::load_sampling_mask(file);
  if (!mask) return mask.error().wrap("--mask");
  auto hash = mask_file_hash(file);
  if (!hash) return hash.error().wrap("--mask");
  return LoadedMask{std::move(mask).value(), *hash};
}

}  // namespace

Status serve_remote(const RemoteServeConfig& cfg) {
  auto m = load_mask(cfg.mask_file);
  if (!m) return m.error();
  const auto& mask = m->mask;
  gr::ContextOptions co;
  co.device = cfg.device;
  auto ctx = gr::VulkanContext::create(co);
  if (!ctx) return ctx.error();
  auto vol = gr::load_volume(cfg.volume);
  if (!vol) return vol.error().wrap("--volume");
  auto tf = gr::transfer_function_from_spec(cfg.transfer_function);
  if (!tf) return tf.error().wrap("--tf");
  auto renderer = gr::Renderer::create(*ctx, *vol, *tf);
  if (!renderer) return renderer.error();
  auto fov = gr::FoveatedRenderer::create(*ctx, *renderer, mask);
  if (!fov) return fov.error();
  RemoteServerConfig sc;
  sc.address = cfg.address;
  sc.port = cfg.port;
  sc.send_to = cfg.send_to;
  sc.rate_mbps = cfg.rate_mbps;
  sc.codec.coder = cfg.coder;
  auto server = RemoteServer::start(sc, m->hash);
  if (!server) return server.error();
  log::info("remote server: ", mask.screen_width, "x", mask.screen_height, ", mask ", cfg.mask_file.string(), " (hash ",
            hash_hex(m->hash), ", ", mask.ray_count(), " rays), listening on ", cfg.address, ":", (*server)->port());
  std::printf("listening on %s:%d\n", cfg.address.c_str(), (*server)->port());
  std::fflush(stdout);
  const gr::Camera base =
      gr::frame_box(vol->half_extent(), static_cast<float>(mask.screen_width) / static_cast<float>(mask.screen_height));
  gr::FoveatedOptions fo;
  fo.render.early_termination = true;
  fo.render.empty_space_skipping = true;
  // x264-levels: the level-packed picture's stream, the wall's ramp shape, the mask held
  // during fixations (remote_levels.hpp).
  std::optional<LevelSamplesCoder> levels;
  std::optional<MaskHold> hold;
  if (cfg.coder == SamplesCoder::x264_levels) {
    auto lc = LevelSamplesCoder::create(mask, encoder::SessionConfig{}.fovea, LevelCoderOptions{});
    if (!lc) return lc.error();
    levels.emplace(std::move(lc).value());
    hold.emplace(levels->options().hold_deg * mask.view.display.pixels_per_degree());
  }
  std::int64_t last_seq = -1;
  int served = 0;
  std::int64_t last_gaze_us = 0;
  std::vector<double> bytes, server_ms;
  while (cfg.frames == 0 || served < cfg.frames) {
    auto g = (*server)->wait_gaze(last_seq, std::chrono::milliseconds(200));
    if (!g) {
      if (cfg.idle_exit_s > 0 && last_gaze_us > 0 && now_us() - last_gaze_us > cfg.idle_exit_s * 1e6) {
        log::info("remote server: no gaze for ", cfg.idle_exit_s, " s, stopping");
        break;
      }
      continue;
    }
    last_seq = g->seq;
    last_gaze_us = now_us();
    const auto t0 = std::chrono::steady_clock::now();
    gr::Camera cam = base;
    cam.azimuth_deg += static_cast<float>(cfg.orbit_deg_per_frame * served);
    const auto at = hold ? hold->apply(g->x_px, g->y_px, g->saccade) : std::array<double, 2>{g->x_px, g->y_px};
    auto cast = fov->cast_samples(cam, {at[0], at[1], g->saccade}, fo);
    if (!cast) return cast.error();
    SamplesFrameInfo info;
    info.frame_index = static_cast<std::uint32_t>(served);
    info.gaze_x = static_cast<std::int16_t>(cast->gaze_x);
    info.gaze_y = static_cast<std::int16_t>(cast->gaze_y);
    info.gaze_capture_us = g->capture_us;
    info.restart_history = cast->restart_history;
    Result<SentFrame> sent = Error{""};
    if (levels) {
      if ((*server)->take_keyframe_request()) levels->request_keyframe();
      auto coded = levels->encode(cast->colours, cast->gaze_x, cast->gaze_y, g->x_px, g->y_px);
      if (!coded) return coded.error();
      sent = (*server)->send_bitstream(info, coded->data);
    } else {
      sent = (*server)->send_samples(info, cast->colours);
    }
    if (!sent) return sent.error();
    bytes.push_back(static_cast<double>(sent->bytes));
    server_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ++served;
  }
  // Answer NACKs for the last frame a little longer before the sockets close.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  auto c = (*server)->counters();
  (*server)->stop();
  std::printf("served %d frames, %llu gaze messages, %llu NACK messages, %llu retransmitted, %llu not in history, "
              "%llu garbage, %llu mask mismatches\n",
              served, static_cast<unsigned long long>(c.gaze_messages), static_cast<unsigned long long>(c.nack_messages),
              static_cast<unsigned long long>(c.retransmitted), static_cast<unsigned long long>(c.not_in_history),
              static_cast<unsigned long long>(c.garbage), static_cast<unsigned long long>(c.mask_mismatches));
  if (!cfg.report.empty()) {
    nlohmann::json j{{"frames", served},
                     {"coder", to_string(cfg.coder)},
                     {"keyframe_requests", c.keyframe_requests},
                     {"gaze_messages", c.gaze_messages},
                     {"mask_mismatches", c.mask_mismatches},
                     {"retransmitted", c.retransmitted},
                     {"nack_messages", c.nack_messages},
                     {"garbage", c.garbage},
                     {"not_in_history", c.not_in_history},
                     {"bytes_per_frame", to_json(summarize(bytes))},
                     {"server_ms", to_json(summarize(server_ms))},
                     {"mask_hash", hash_hex(m->hash)}};
    if (auto s = write_json_atomic(cfg.report, j); !s) return s;
  }
  return ok_status();
}

Status run_remote_viewer(const RemoteViewerConfig& cfg) {
  if (cfg.headless && cfg.frames <= 0) return Error{"--headless needs --frames N (N > 0)"};
  if (cfg.headless && cfg.gaze == "mouse") return Error{"--gaze mouse needs a window (not --headless)"};
  auto m = load_mask(cfg.mask_file);
  if (!m) return m.error();
  const auto& mask = m->mask;
  const int w = mask.screen_width, h = mask.screen_height;
  // The gaze: a recording (display pixels, moved into the viewport), the simulator, or the mouse.
  std::unique_ptr<gaze::GazeSource> source;
  gr::GazeMapper mapper{mask.view, 0, 0, true};
  if (cfg.gaze == "simulate") {
    gaze::ViewingParams vp;
    vp.seed = cfg.seed;
    vp.width_px = w;
    vp.height_px = h;
    vp.pixels_per_degree = mask.view.display.pixels_per_degree();
    source = std::make_unique<gaze::SimulatedSource>(vp, gaze::PlaybackClock::real_time);
  } else if (cfg.gaze != "mouse") {
    gaze::ReadOptions ro;
    ro.screen_width_px = mask.view.display.width_px;
    ro.screen_height_px = mask.view.display.height_px;
    auto rec = gaze::read_recording(cfg.gaze, ro);
    if (!rec) return Error{"--gaze: " + rec.error()};
    mapper = {mask.view, rec->stream.screen_width_px, rec->stream.screen_height_px, false};
    gaze::PlaybackOptions po;
    po.loop = true;
    po.hold_last_valid = true;
    source = std::make_unique<gaze::PlaybackSource>(std::move(rec->stream), po);
  }
  gr::ContextOptions co;
  co.device = cfg.device;
  auto ctx = gr::VulkanContext::create(co);
  if (!ctx) return ctx.error();
  auto recon = gr::FoveatedRenderer::create_reconstructor(*ctx, mask);
  if (!recon) return recon.error();
  RemoteClientConfig cc;
  cc.server = cfg.server;
  cc.address = cfg.address;
  cc.port = cfg.port;
  cc.deadline_us = static_cast<std::int64_t>(cfg.deadline_ms * 1000);
  auto client = RemoteClient::create(cc, m->hash);
  if (!client) return client.error();
  std::optional<Window> window;
  if (!cfg.headless) {
    auto win = Window::open(w, h, "gazecast-client", 0, 0);
    if (!win) return win.error().wrap("window (use --headless without a display)");
    window.emplace(std::move(win).value());
  }
  if (!cfg.save_frames.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(cfg.save_frames, ec);
    if (ec) return Error{cfg.save_frames.string() + ": " + ec.message()};
  }
  gr::SaccadeDetector saccades(mask.view.display.pixels_per_degree());
  gr::FoveatedOptions show;
  show.readback = true;
  ImageRGBA8 previous, spare;
  std::optional<LevelSamplesCoder> levels;  // x264-levels frames: the stream's decoder
  int shown = 0, complete = 0, attempts = 0, damaged = 0;
  std::vector<double> latency, bytes;
  double gx = w / 2.0, gy = h / 2.0;
  std::int64_t last_frame_us = now_us();
  while (cfg.frames == 0 || attempts < cfg.frames) {
    if (window && window->should_close()) break;
    const std::int64_t capture = now_us();
    bool saccade = false;
    if (source) {
      if (auto s = source->sample_at(capture); s && s->valid && std::isfinite(s->x_px) && std::isfinite(s->y_px)) {
        const auto [x, y] = mapper.to_viewport(s->x_px, s->y_px);
        gx = std::clamp(x, 0.0, w - 1.0);
        gy = std::clamp(y, 0.0, h - 1.0);
        gaze::GazeSample in = *s;
        in.x_px = gx;
        in.y_px = gy;
        saccades.add(in);
        saccade = saccades.took_saccade();
      }
    } else if (window) {
      auto c = window->cursor();
      gx = std::clamp(c[0], 0.0, w - 1.0);
      gy = std::clamp(c[1], 0.0, h - 1.0);
    }
    GazeSampleMsg g;
    g.capture_us = static_cast<std::uint64_t>(capture);
    g.x_px = static_cast<float>(gx);
    g.y_px = static_cast<float>(gy);
    g.saccade = saccade;
    if (auto s = client->send_gaze(g); !s) return s;
    ++attempts;
    auto fr = client->receive_frame(static_cast<std::int64_t>(std::min(cfg.timeout_s, 1.0) * 1e6));
    if (!fr) return fr.error();
    if (!*fr) {
      // Still connecting (the server may start after us): the gaze is sent again, not counted.
      if (shown == 0) --attempts;
      if (now_us() - last_frame_us > cfg.timeout_s * 1e6)
        return Error{"no frame from " + cfg.server.host + ":" + std::to_string(cfg.server.port) + " for " +
                     std::to_string(cfg.timeout_s) + " s (is gazecast-server --remote running there?)"};
      if (window) window->swap();  // keep the window responsive; the last picture stays
      continue;
    }
    const ReceivedFrame& f = **fr;
    std::vector<std::uint32_t> colours;
    if (f.info.coder == SamplesCoder::x264_levels) {
      // The stream's decoder lives as long as the session (P-frames need their references).
      if (!levels) {
        auto lc = LevelSamplesCoder::create(mask, encoder::SessionConfig{}.fovea, LevelCoderOptions{});
        if (!lc) return lc.error();
        levels.emplace(std::move(lc).value());
      }
      auto lf = levels->decode_frame(f, previous.width > 0 ? &previous : nullptr);
      if (!lf) return lf.error();
      if (lf->damaged) {
        ++damaged;
        if (auto s = client->request_keyframe(); !s) return s;
      }
      colours = std::move(lf->mask_colours);
    } else {
      colours = gr::mask_order_samples(mask, f.info.gaze_x, f.info.gaze_y, f.colours,
                                       f.complete ? std::span<const std::uint8_t>() : std::span<const std::uint8_t>(f.received),
                                       previous.width > 0 ? &previous : nullptr);
    }
    // The picture before `previous` lends its storage to the read-back (no fresh pages per frame).
    auto img = recon->reconstruct_samples({f.info.gaze_x, f.info.gaze_y, f.info.restart_history, colours, &spare}, show);
    if (!img) return img.error();
    spare = std::move(previous);
    previous = std::move(img->image);
    if (window) {
      window->draw(previous);
      window->swap();
    }
    latency.push_back(static_cast<double>(now_us() - capture) / 1000.0);
    bytes.push_back(static_cast<double>(f.bytes));
    last_frame_us = now_us();
    if (!cfg.save_frames.empty()) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.png", shown);
      if (auto s = write_png(cfg.save_frames / name, previous); !s) return s;
    }
    ++shown;
    complete += f.complete ? 1 : 0;
  }
  const auto c = client->counters();
  std::printf("shown %d of %d frames (%d complete, %d damaged), %llu NACKed datagrams\n", shown, attempts, complete, damaged,
              static_cast<unsigned long long>(c.nack_requests));
  if (!cfg.report.empty()) {
    nlohmann::json j{{"frames_requested", attempts}, {"frames_shown", shown}, {"frames_complete", complete},
                     {"frames_damaged", damaged},
                     {"latency_ms", to_json(summarize(latency))}, {"bytes_per_frame", to_json(summarize(bytes))},
                     {"nack_requests", c.nack_requests}, {"garbage", c.garbage}, {"stale", c.stale},
                     {"mask_hash", hash_hex(m->hash)}};
    if (auto s = write_json_atomic(cfg.report, j); !s) return s;
  }
  return ok_status();
}

}  // namespace gazecast::client
