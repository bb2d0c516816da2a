// gazecast-bench remote (issue 16): the remote eye-tracked session against sending pixels, on
// the same gaze and camera sequence, over real UDP on loopback (server and client in threads of
// this process, each with its own Vulkan device). Modes:
//   samples        the server casts the mask's rays for the client's gaze and sends their colours
//                  (zstd-delta payload); the client reconstructs and smooths them
//   foveated-h264  the server renders the whole foveated frame and sends it as H.264 with the
//                  foveal QP map around the same gaze (the wall's defaults), the client decodes
//   medium-h264    the same frame at fixed QP 31
// Lockstep: the client captures a gaze, sends it, waits for the frame rendered for it and shows
// it; gaze-to-photon is capture to picture ready on the client's clock. Each mode also runs at
// 1% and 5% random loss (gazecast's LossyRelay on the stream), with NACK. Quality against the
// dense render of the same frame on every --quality-every-th frame. A coder table compares the
// samples coders: raw, zstd-delta and x264 over the samples packed into a picture with a QP that
// follows eccentricity.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <future>
#include <random>
#include <thread>

#include <sys/resource.h>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "gazecast/client/assembler.hpp"
#include "gazecast/client/h264_rtp.hpp"
#include "gazecast/client/relay.hpp"
#include "gazecast/client/remote.hpp"
#include "gazecast/client/remote_levels.hpp"
#include "gazecast/client/samples_payload.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/wall_encoder.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/source.hpp"
#include "gazecast/renderer/foveated_session.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/foveated_quality.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::bench {
namespace {

namespace fs = std::filesystem;
namespace gr = gazecast::renderer;
namespace gc = gazecast::client;

struct RemoteConfig {
  std::string volume;  // default synthetic:mandelbulb:256
  std::string tf = "default";
  std::string gaze_file;  // default: the simulator
  int width = 1024, height = 1024;
  int frames = 30;
  int quality_every = 5;
  double fps = 60;              // nominal rate for bits per second
  double orbit_deg_per_frame = 0.5;
  std::vector<std::string> modes = {"samples", "foveated-h264", "medium-h264"};
  std::vector<double> losses = {0.01, 0.05};
  int medium_qp = 31;
  double region_deg = 10;       // foveated-h264: the foveal region's half-size around the gaze
  double deadline_ms = 60;      // after a frame's first datagram
  double rate_mbps = 400;       // pacing
  bool no_coders = false;       // skip the coder table
  // Frames each end's GPU work runs before the session's first gaze, in every mode (lavapipe
  // compiles a pipeline on its first dispatch: 50-70 ms each, and the samples mode has twice
  // the devices to warm). Their cameras are none of the session's, so frame 0 restarts the
  // history as before; x264 is not warmed (its stream would start with another picture).
  int warm_up = 2;
  // The clean runs' fairness (the latency's distribution): every mode's clean session runs
  // `rounds` times, round r in the mode order rotated by r (so with rounds a multiple of the
  // modes each mode leads as many rounds, and none always pays for what the process does first),
  // each timed session right after an untimed session of the same mode of `lead_in` frames
  // (set-up, warm-up and the lockstep on the real path, as the timed one; its frames are not
  // counted). Latency, bits, times and quality pool the rounds' frames. 0 rounds: one per mode.
  int rounds = 0;
  int lead_in = 3;
  std::string samples_coder = "x264-levels";  // the samples mode's wire coder (or zstd-delta)
  // x264 rows of the coder table (parse_slot_variant): the cast-order and mask-slot layouts with
  // the mask following the gaze and held for 1 deg, at the wall's ramp, and the held cast-order
  // stream at the ramp that meets foveated-h264's foveal PSNR; then the screen-aligned level
  // packing following the gaze and held, with ultrafast and veryfast, at QP 29-45 (and with 1 QP
  // less per level: the periphery's coarse cells), at QP 29-40 (the live session's until session
  // 9) and at QP 31-42 (the live session's since).
  std::vector<std::string> slots = {"order=cast,hold=0", "order=cast,hold=1", "hold=0", "hold=1",
                                    "order=cast,hold=1,qp=31,worst=45,preset=veryfast",
                                    "order=levels,hold=0", "order=levels,hold=1", "order=levels,hold=1,preset=veryfast",
                                    "order=levels,hold=1,preset=veryfast,worst=45",
                                    "order=levels,hold=1,preset=veryfast,worst=45,lq=1",
                                    "order=levels,hold=1,preset=veryfast,worst=40",
                                    "order=levels,hold=1,preset=veryfast,qp=31,worst=42"};
  std::uint32_t seed = 1;
  std::string device = "auto";
  std::string mask_cache;
  double diagonal_in = 0;       // the display's diagonal for width x height pixels (0: the stippler's default display)
  std::string json_path = "remote.json";
};

constexpr int kContentAlpha = 26;

// Minor page faults of the calling thread so far: a fresh page costs 10-30 us on this VM, and
// a frame that faults in a picture's pages pays for it on its gaze-to-photon path; unlike a
// time, the count does not depend on the load.
double thread_minor_faults() {
  rusage u{};
  if (getrusage(RUSAGE_THREAD, &u) != 0) return NAN;
  return static_cast<double>(u.ru_minflt);
}

struct RunResult;
nlohmann::json timeline_json(const std::vector<RunResult>& rounds);

// The foveal QP ramp the wall streams with today (encoder::SessionConfig's defaults).
foveation::QpMapParams wall_fovea() { return encoder::SessionConfig{}.fovea; }  // as bench render: 10% opacity is content

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

// Foveal content pixels (within fovea_deg of the gaze, content in the reference, or also in the
// test when use_test) and their squared errors.
gr::QualitySum foveal_content(const ImageRGBA8& test, const ImageRGBA8& ref, const foveation::View& view, int gx, int gy,
                              bool use_test, double fovea_deg = 2.5) {
  quality::PixelMask fovea(ref.width, ref.height);
  const int reach = static_cast<int>(std::ceil(fovea_deg * view.display.pixels_per_degree() * 2.0)) + 2;
  for (int y = std::max(0, gy - reach); y < std::min(ref.height, gy + reach); ++y) {
    for (int x = std::max(0, gx - reach); x < std::min(ref.width, gx + reach); ++x) {
      const bool content = ref.at(x, y)[3] >= kContentAlpha || (use_test && test.at(x, y)[3] >= kContentAlpha);
      if (!content) continue;
      if (view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy) <= fovea_deg) fovea.set(x, y);
    }
  }
  gr::QualitySum q;
  if (auto m = quality::measure(test, ref, &fovea)) q = *m;
  return q;
}

struct Gaze {
  double x = 0, y = 0;
  bool valid = true;
  bool saccade = false;
};

// The per-frame gaze: the simulator (frame-locked at fps) or a recording mapped onto the viewport.
std::vector<Gaze> gaze_sequence(const RemoteConfig& cfg, const stippling::SamplingMask& mask) {
  std::vector<Gaze> out;
  std::unique_ptr<gaze::GazeSource> src;
  gr::GazeMapper mapper{mask.view, 0, 0, true};
  if (cfg.gaze_file.empty()) {
    gaze::ViewingParams vp;
    vp.seed = cfg.seed;
    vp.width_px = cfg.width;
    vp.height_px = cfg.height;
    vp.pixels_per_degree = mask.view.display.pixels_per_degree();
    src = std::make_unique<gaze::SimulatedSource>(vp, gaze::PlaybackClock::frame_locked, cfg.fps);
  } else {
    gaze::ReadOptions ro;
    ro.screen_width_px = mask.view.display.width_px;
    ro.screen_height_px = mask.view.display.height_px;
    auto rec = gaze::read_recording(cfg.gaze_file, ro);
    if (!rec) throw ErrorException(Error{"--gaze: " + rec.error()});
    mapper = {mask.view, rec->stream.screen_width_px, rec->stream.screen_height_px, false};
    gaze::PlaybackOptions po;
    po.clock = gaze::PlaybackClock::frame_locked;
    po.frame_rate_hz = cfg.fps;
    po.loop = true;
    po.hold_last_valid = true;
    src = std::make_unique<gaze::PlaybackSource>(std::move(rec->stream), po);
  }
  gr::SaccadeDetector saccades(mask.view.display.pixels_per_degree());
  Gaze last{cfg.width / 2.0, cfg.height / 2.0, true, false};
  for (int k = 0; k < cfg.frames; ++k) {
    auto s = src->sample_at(0);
    Gaze g = last;
    g.saccade = false;
    if (s && s->valid && std::isfinite(s->x_px) && std::isfinite(s->y_px)) {
      const auto [x, y] = mapper.to_viewport(s->x_px, s->y_px);
      g.x = std::clamp(x, 0.0, cfg.width - 1.0);
      g.y = std::clamp(y, 0.0, cfg.height - 1.0);
      gaze::GazeSample in = *s;
      in.x_px = g.x;
      in.y_px = g.y;
      saccades.add(in);
      g.saccade = saccades.took_saccade();
    }
    out.push_back(g);
    last = g;
  }
  return out;
}

gr::Camera camera_at(const gr::Camera& base, const RemoteConfig& cfg, int k) {
  gr::Camera c = base;
  c.azimuth_deg += static_cast<float>(cfg.orbit_deg_per_frame * k);
  return c;
}

foveation::QpMap foveal_qp_map(const RemoteConfig& cfg, const foveation::View& view, int gx, int gy) {
  const double r = cfg.region_deg * view.display.pixels_per_degree();
  foveation::PixelRect rect{gx - r, gy - r, gx + r, gy + r};
  return foveation::qp_map(cfg.width, cfg.height, {rect}, wall_fovea());
}

struct FrameRecord {
  bool shown = false;
  bool complete = false;
  double rays_fraction = 1;  // samples: rays that arrived (after repair) / cast
  double latency_ms = NAN;
  double client_ms = NAN;
  // samples: the client's time split (ms): datagrams (first to last, payload decoding included),
  // mask order (CPU), reconstruct_samples on the host (upload copy to fence and read-back
  // copy), of which submit-to-fence, and the GPU's passes.
  double wire_ms = NAN, order_ms = NAN, recon_ms = NAN, fence_ms = NAN, gpu_ms = NAN;
  double gpu_reconstruct_ms = NAN, gpu_temporal_ms = NAN, gpu_upsample_ms = NAN;
  // H.264 modes: the client's decode and YUV-to-RGBA conversion of the shown picture (ms).
  double decode_ms = NAN, convert_ms = NAN;
  // The client's minor page faults from the frame's payload to its picture (samples: decode,
  // mask order, reconstruct_samples with its read-back; H.264: decode and YUV-to-RGBA).
  double faults = NAN;
  // samples over x264-levels: the decode's stages (LevelSamplesCoder::Stages; NaN on a frame
  // not decoded).
  double level_x264_ms = NAN, level_convert_ms = NAN, level_assign_ms = NAN, level_pack_ms = NAN;
  int gaze_x = 0, gaze_y = 0;
  // The client's stamps along the gaze-to-photon path (now_us(), one clock with the server's):
  // the gaze's capture, the frame's first and last datagram, its payload decoded (samples:
  // levels decode and mask order; H.264: decode and YUV-to-RGBA), reconstructed (samples:
  // reconstruct_samples with its read-back; H.264: = decoded) and shown (the latency's end).
  std::int64_t capture_us = 0, first_us = 0, last_us = 0, decoded_us = 0, reconstructed_us = 0, shown_us = 0;
  ImageRGBA8 image;          // kept on quality frames only
};

// The server's stamps for one frame (now_us()): the gaze off the socket, the frame's start,
// render, encode and last datagram handed to the socket.
struct ServerStamps {
  int frame = -1;
  std::int64_t arrival_us = 0, start_us = 0, render_us = 0, encode_us = 0, sent_us = 0;
};
std::int64_t stamp_us(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::microseconds>(t.time_since_epoch()).count();
}

struct RunResult {
  std::vector<double> bytes;      // per frame sent (first transmissions)
  std::vector<double> server_ms;  // per frame
  // The server's time split per frame (ms): render (samples: cast_samples; H.264: the foveated
  // render with its read-back), encode (samples: level packing, fill and x264; H.264: x264 of
  // the frame, NAL split and packetizing), send (pacing onto the socket).
  std::vector<double> server_render_ms, server_encode_ms, server_send_ms;
  // samples over x264-levels: the encode's stages (LevelSamplesCoder::Stages), per frame.
  std::vector<double> level_assign_ms, level_pack_ms, level_fill_ms, level_convert_ms, level_x264_ms;
  // The server's GPU timestamps (ms): the cast's raycast, the reconstruction passes (H.264
  // modes; the samples server runs none), first to last.
  std::vector<double> gpu_raycast_ms, gpu_reconstruct_ms, gpu_temporal_ms, gpu_upsample_ms, gpu_frame_ms;
  std::vector<double> fence_ms;  // the render's submit to fence
  std::vector<double> server_faults;  // minor page faults of the server's render and encode
  std::vector<ServerStamps> stamps;  // per frame served
  std::vector<FrameRecord> frames;
  gc::RemoteServerCounters server;
  std::uint64_t relay_dropped = 0;
  std::size_t nacked = 0, repaired = 0;
  std::size_t damaged = 0;  // samples over x264-levels: frames with slices missing or undecodable (a key frame asked for)
  nlohmann::json client_counters;  // what the client's socket saw (diagnosis of lost frames)
  double shown_fraction() const {
    double n = 0;
    for (const auto& f : frames) n += f.shown ? 1 : 0;
    return frames.empty() ? NAN : n / static_cast<double>(frames.size());
  }
  double complete_fraction() const {
    double n = 0;
    for (const auto& f : frames) n += f.complete ? 1 : 0;
    return frames.empty() ? NAN : n / static_cast<double>(frames.size());
  }
};

struct Shared {
  RemoteConfig cfg;
  gr::VulkanContext* server_ctx = nullptr;
  gr::VulkanContext* client_ctx = nullptr;
  gr::Renderer* renderer = nullptr;
  const stippling::SamplingMask* mask = nullptr;
  std::uint64_t mask_hash = 0;
  gr::Camera base_camera;
  std::vector<Gaze> gazes;
  gr::FoveatedOptions fo;
};

// Lockstep: a frame not seen at all this long after its gaze was sent counts as not shown (the
// server renders a 1024^2 frame in well under a second on lavapipe, even under load).
constexpr std::int64_t kFrameTimeoutUs = 5'000'000;
constexpr std::int64_t kProbeUs = 25'000;
constexpr int kProbeCount = 4;

bool quality_frame(const RemoteConfig& cfg, int k) { return cfg.quality_every > 0 && k % cfg.quality_every == 0; }

// The server's half of one run: serves every gaze until the client's last frame.
// `ready` is set once the server is set up and warmed (or has failed): the client's first gaze
// waits for it, so no mode's frame 0 carries the other side's set-up.
void serve(const Shared& sh, const std::string& mode, int frames, gc::RemoteServer& server, RunResult& result,
           std::string& error, std::promise<void>& ready) {
  bool announced = false;
  try {
    const RemoteConfig& cfg = sh.cfg;
    auto fov = gr::FoveatedRenderer::create(*sh.server_ctx, *sh.renderer, *sh.mask).value();
    std::optional<encoder::H264Encoder> enc;
    std::optional<gc::H264Packetizer> pack;
    std::optional<gc::LevelSamplesCoder> levels;  // samples over x264-levels: the session's defaults
    std::optional<gc::MaskHold> hold;
    if (mode == "samples" && cfg.samples_coder == "x264-levels") {
      levels.emplace(gc::LevelSamplesCoder::create(*sh.mask, wall_fovea(), gc::LevelCoderOptions{}).value());
      hold.emplace(levels->options().hold_deg * sh.mask->view.display.pixels_per_degree());
    }
    if (mode != "samples") {
      encoder::EncoderConfig ec;
      ec.width = cfg.width;
      ec.height = cfg.height;
      ec.fps = static_cast<int>(cfg.fps);
      ec.base_qp = mode == "medium-h264" ? cfg.medium_qp : wall_fovea().worst_qp;
      ec.threads = 1;
      enc.emplace(encoder::H264Encoder::create(ec).value());
      gc::PacketizerConfig pc;
      pc.ssrc = 0x48323634;  // "H264"
      pack.emplace(pc);
    }
    for (int i = 0; i < cfg.warm_up; ++i) {
      gr::Camera cam = sh.base_camera;
      cam.azimuth_deg += 180.0f + 7.0f * static_cast<float>(i);
      const gr::GazeInput centre{cfg.width / 2.0, cfg.height / 2.0, false};
      if (mode == "samples") {
        (void)fov.cast_samples(cam, centre, sh.fo).value();
      } else {
        gr::FoveatedOptions o = sh.fo;
        o.readback = true;
        (void)fov.render(cam, centre, o).value();
      }
    }
    announced = true;
    ready.set_value();
    std::int64_t last_seq = -1;
    for (;;) {
      std::int64_t arrival_us = 0;
      auto g = server.wait_gaze(last_seq, std::chrono::milliseconds(20000), &arrival_us);
      if (!g) throw ErrorException(Error{"server: no gaze for 20 s"});
      last_seq = g->seq;
      const int k = static_cast<int>(g->seq);
      if (k >= frames) break;  // the client's goodbye
      const auto t0 = std::chrono::steady_clock::now();
      const double faults0 = thread_minor_faults();
      const gr::Camera cam = camera_at(sh.base_camera, cfg, k);
      gr::GazeInput gi{g->x_px, g->y_px, g->saccade};
      gc::SentFrame sent;
      std::chrono::steady_clock::time_point t_render, t_encode;
      if (mode == "samples") {
        const auto at = hold ? hold->apply(g->x_px, g->y_px, g->saccade) : std::array<double, 2>{g->x_px, g->y_px};
        auto cast = fov.cast_samples(cam, {at[0], at[1], g->saccade}, sh.fo).value();
        t_render = std::chrono::steady_clock::now();
        result.gpu_raycast_ms.push_back(cast.stats.raycast_gpu_ms);
        result.gpu_frame_ms.push_back(cast.stats.frame_gpu_ms);
        result.fence_ms.push_back(cast.stats.cpu_ms);
        gc::SamplesFrameInfo info;
        info.frame_index = static_cast<std::uint32_t>(k);
        info.gaze_x = static_cast<std::int16_t>(cast.gaze_x);
        info.gaze_y = static_cast<std::int16_t>(cast.gaze_y);
        info.gaze_capture_us = g->capture_us;
        info.restart_history = cast.restart_history;
        if (levels) {
          if (server.take_keyframe_request()) levels->request_keyframe();
          auto coded = levels->encode(cast.colours, cast.gaze_x, cast.gaze_y, g->x_px, g->y_px).value();
          t_encode = std::chrono::steady_clock::now();
          const auto& st = levels->last_stages();
          result.level_assign_ms.push_back(st.assign_ms);
          result.level_pack_ms.push_back(st.pack_ms);
          result.level_fill_ms.push_back(st.fill_ms);
          result.level_convert_ms.push_back(st.convert_ms);
          result.level_x264_ms.push_back(st.x264_ms);
          sent = server.send_bitstream(info, coded.data).value();
        } else {
          t_encode = std::chrono::steady_clock::now();
          sent = server.send_samples(info, cast.colours).value();
        }
      } else {
        gr::FoveatedOptions o = sh.fo;
        o.readback = true;
        auto frame = fov.render(cam, gi, o).value();
        t_render = std::chrono::steady_clock::now();
        result.gpu_raycast_ms.push_back(frame.stats.raycast_gpu_ms);
        result.gpu_reconstruct_ms.push_back(frame.stats.reconstruct_gpu_ms);
        result.gpu_temporal_ms.push_back(frame.stats.temporal_gpu_ms);
        result.gpu_upsample_ms.push_back(frame.stats.upsample_gpu_ms);
        result.gpu_frame_ms.push_back(frame.stats.frame_gpu_ms);
        result.fence_ms.push_back(frame.stats.cpu_ms);
        std::optional<foveation::QpMap> qp;
        if (mode == "foveated-h264") qp = foveal_qp_map(cfg, sh.mask->view, frame.stats.gaze_x, frame.stats.gaze_y);
        auto coded = enc->encode(encoder::RgbaView::of(frame.image), qp ? &*qp : nullptr).value();
        auto nals = gc::split_annex_b(coded.data);
        // The RTP timestamp carries the gaze's capture time (90 kHz is not needed here): the
        // client matches the frame to the gaze it sent, as the samples header's echo does.
        auto dgs = pack->packetize(nals, static_cast<std::uint32_t>(k), g->capture_us, static_cast<std::uint32_t>(k));
        t_encode = std::chrono::steady_clock::now();
        sent = server.send_datagrams(dgs).value();
      }
      result.server_faults.push_back(thread_minor_faults() - faults0);
      result.bytes.push_back(static_cast<double>(sent.bytes));
      const auto t_sent = std::chrono::steady_clock::now();
      auto ms = [](auto a, auto b) { return std::chrono::duration<double, std::milli>(b - a).count(); };
      result.server_ms.push_back(ms(t0, t_sent));
      result.server_render_ms.push_back(ms(t0, t_render));
      result.server_encode_ms.push_back(ms(t_render, t_encode));
      result.server_send_ms.push_back(ms(t_encode, t_sent));
      result.stamps.push_back({k, arrival_us, stamp_us(t0), stamp_us(t_render), stamp_us(t_encode), stamp_us(t_sent)});
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  if (!announced) ready.set_value();
}

// One session of `frames` frames (the gaze and camera sequence's first ones); `keep_images`:
// the quality frames' pictures kept (not for a lead-in).
RunResult run_mode(const Shared& sh, const std::string& mode, double loss, int frames,
                   bool keep_images = true) {
  const RemoteConfig& cfg = sh.cfg;
  RunResult result;
  // Server first (any free port), then the client that sends to it, then the relay that
  // forwards the stream to the client; the server learns where its stream goes last.
  gc::RemoteServerConfig sc;
  sc.rate_mbps = cfg.rate_mbps;
  auto server = gc::RemoteServer::start(sc, sh.mask_hash).value();
  gc::RemoteClientConfig cc;
  cc.server = {"127.0.0.1", server->port()};
  cc.deadline_us = static_cast<std::int64_t>(cfg.deadline_ms * 1000);
  auto client = gc::RemoteClient::create(cc, sh.mask_hash).value();
  std::unique_ptr<gc::LossyRelay> relay;
  if (loss > 0) {
    int relay_port = 0;
    {
      auto probe = gc::UdpSocket::bind("127.0.0.1", 0).value();  // a free port for the relay to bind
      relay_port = probe.port();
    }
    gc::RelayConfig rc;
    rc.listen_base = relay_port;
    rc.forward_base = client.port();
    rc.impair.drop = loss;
    rc.seed = cfg.seed + 17;
    relay = gc::LossyRelay::start(rc).value();
    server->set_destination(gc::Endpoint{"127.0.0.1", relay_port}).value();
  } else {
    server->set_destination(gc::Endpoint{"127.0.0.1", client.port()}).value();
  }
  std::string server_error;
  std::promise<void> server_ready;
  std::thread server_thread([&] { serve(sh, mode, frames, *server, result, server_error, server_ready); });

  auto recon = gr::FoveatedRenderer::create_reconstructor(*sh.client_ctx, *sh.mask).value();
  auto decoder = encoder::H264Decoder::create().value();
  gc::AssemblerConfig ac;
  ac.deadline_us = cc.deadline_us;
  gc::FrameAssembler assembler(ac);
  ImageRGBA8 previous;
  std::optional<gc::LevelSamplesCoder> levels;  // x264-levels frames: the stream's decoder
  std::vector<std::uint8_t> buf;
  std::optional<std::uint16_t> next_seq;  // H.264: the sequence number after the newest datagram
  gr::FoveatedOptions show = sh.fo;
  show.readback = true;
  // samples: pictures whose storage the next read-backs reuse (the one before `previous`, and
  // the warm-up's), so no frame pays for fresh pages.
  std::vector<ImageRGBA8> free_pictures;
  if (mode == "samples") {
    // The client's set-up: its stream decoder, and its reconstruction passes warmed on blank
    // frames (what a client would do while it connects).
    if (cfg.samples_coder == "x264-levels") levels.emplace(gc::LevelSamplesCoder::create(*sh.mask, wall_fovea(), gc::LevelCoderOptions{}).value());
    const std::vector<std::uint32_t> blank(sh.mask->ray_count(), gr::kSampleNotCast);
    for (int i = 0; i < cfg.warm_up; ++i)
      free_pictures.push_back(
          recon.reconstruct_samples({sh.mask->screen_width / 2, sh.mask->screen_height / 2, true, blank}, show).value().image);
  }
  server_ready.get_future().wait();
  try {
    for (int k = 0; k < frames; ++k) {
      const Gaze& g = sh.gazes[static_cast<std::size_t>(k)];
      gc::GazeSampleMsg m;
      m.capture_us = static_cast<std::uint64_t>(gc::now_us());
      m.x_px = static_cast<float>(g.x);
      m.y_px = static_cast<float>(g.y);
      m.valid = g.valid;
      m.saccade = g.saccade;
      client.send_gaze(m).value();
      FrameRecord rec;
      rec.capture_us = static_cast<std::int64_t>(m.capture_us);
      if (mode == "samples") {
        auto fr = client.receive_frame(kFrameTimeoutUs).value();
        if (fr) {
          const auto t0 = std::chrono::steady_clock::now();
          const double faults0 = thread_minor_faults();
          std::vector<std::uint32_t> colours;
          if (fr->info.coder == gc::SamplesCoder::x264_levels) {
            if (!levels) levels.emplace(gc::LevelSamplesCoder::create(*sh.mask, wall_fovea(), gc::LevelCoderOptions{}).value());
            auto lf = levels->decode_frame(*fr, previous.width > 0 ? &previous : nullptr).value();
            if (lf.decoded) {
              const auto& st = levels->last_stages();
              rec.level_x264_ms = st.x264_ms;
              rec.level_convert_ms = st.convert_ms;
              rec.level_assign_ms = st.assign_ms;
              rec.level_pack_ms = st.pack_ms;
            }
            if (lf.damaged) {
              ++result.damaged;
              client.request_keyframe().value();
            }
            colours = std::move(lf.mask_colours);
          } else {
            colours = gr::mask_order_samples(*sh.mask, fr->info.gaze_x, fr->info.gaze_y, fr->colours,
                                             fr->complete ? std::span<const std::uint8_t>() : std::span<const std::uint8_t>(fr->received),
                                             previous.width > 0 ? &previous : nullptr);
          }
          const auto t1 = std::chrono::steady_clock::now();
          ImageRGBA8 storage;
          if (!free_pictures.empty()) {
            storage = std::move(free_pictures.back());
            free_pictures.pop_back();
          }
          auto img = recon.reconstruct_samples({fr->info.gaze_x, fr->info.gaze_y, fr->info.restart_history, colours, &storage}, show)
                         .value();
          const auto t2 = std::chrono::steady_clock::now();
          rec.faults = thread_minor_faults() - faults0;
          const double recon_ms = std::chrono::duration<double, std::milli>(t2 - t0).count();
          rec.wire_ms = static_cast<double>(fr->done_us - fr->first_us) / 1000.0;
          rec.order_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
          rec.recon_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
          rec.fence_ms = img.stats.cpu_ms;
          rec.gpu_ms = img.stats.frame_gpu_ms;
          rec.gpu_reconstruct_ms = img.stats.reconstruct_gpu_ms;
          rec.gpu_temporal_ms = img.stats.temporal_gpu_ms;
          rec.gpu_upsample_ms = img.stats.upsample_gpu_ms;
          rec.shown = true;
          rec.complete = fr->complete;
          rec.rays_fraction = fr->info.rays_cast ? static_cast<double>(fr->rays_received) / fr->info.rays_cast : 1.0;
          rec.shown_us = gc::now_us();
          rec.latency_ms = static_cast<double>(rec.shown_us - static_cast<std::int64_t>(m.capture_us)) / 1000.0;
          rec.client_ms = static_cast<double>(fr->done_us - fr->first_us) / 1000.0 + recon_ms;
          rec.first_us = fr->first_us;
          rec.last_us = fr->done_us;
          rec.decoded_us = stamp_us(t1);
          rec.reconstructed_us = stamp_us(t2);
          // Quality around the true gaze (a held mask's offset lags it by up to the hold).
          const auto tg = gr::mask_gaze(*sh.mask, g.x, g.y);
          rec.gaze_x = tg[0];
          rec.gaze_y = tg[1];
          result.nacked += fr->nacked;
          result.repaired += fr->repaired;
          if (previous.width > 0) free_pictures.push_back(std::move(previous));
          previous = std::move(img.image);
        }
      } else {
        const std::int64_t start = gc::now_us();
        std::int64_t last_heard = start, last_probe = start;
        bool done = false;
        while (!done && gc::now_us() - start < kFrameTimeoutUs) {
          auto n = client.receive_datagram(buf, 2000);
          const std::int64_t now = gc::now_us();
          if (n) {
            if (auto pkt = gc::parse_rtp(std::span<const std::uint8_t>(buf.data(), *n))) {
              const std::uint16_t next = static_cast<std::uint16_t>(pkt->header.sequence + 1);
              if (!next_seq || static_cast<std::int16_t>(next - *next_seq) > 0) next_seq = next;
            }
            last_heard = now;
            assembler.push(std::span<const std::uint8_t>(buf.data(), *n), now);
          } else if (next_seq && now - last_heard > kProbeUs && now - last_probe > kProbeUs) {
            // Silence: a frame lost whole leaves no gap to see. Ask for the next few sequence
            // numbers; the server answers those it has sent (the rest: not in its history).
            last_probe = now;
            std::vector<std::uint16_t> probe;
            for (int i = 0; i < kProbeCount; ++i) probe.push_back(static_cast<std::uint16_t>(*next_seq + i));
            client.send_nack(assembler.ssrc(), probe).value();
          }
          assembler.poll(now);
          auto nacks = assembler.take_nacks(now);
          if (!nacks.empty()) {
            result.nacked += nacks.size();
            client.send_nack(assembler.ssrc(), nacks).value();
          }
          for (auto& d : assembler.take_drops())
            if (d.frame_index == static_cast<std::uint32_t>(k)) done = true;
          for (auto& f : assembler.take_frames()) {
            if (f.frame_index != static_cast<std::uint32_t>(k)) continue;
            done = true;
            const auto d0 = std::chrono::steady_clock::now();
            const double faults0 = thread_minor_faults();
            auto pics = decoder.decode(f.data.annex_b.data(), f.data.annex_b.size());
            if (!pics || pics->empty()) break;
            const auto d1 = std::chrono::steady_clock::now();
            auto rgba = encoder::yuv420_to_rgba(pics->back().picture.view());
            if (!rgba) break;
            rec.faults = thread_minor_faults() - faults0;
            rec.decode_ms = std::chrono::duration<double, std::milli>(d1 - d0).count();
            rec.convert_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - d1).count();
            rec.shown = true;
            rec.complete = !pics->back().damaged;
            rec.shown_us = gc::now_us();
            rec.latency_ms = static_cast<double>(rec.shown_us - static_cast<std::int64_t>(m.capture_us)) / 1000.0;
            rec.client_ms = static_cast<double>(rec.shown_us - f.first_packet_us) / 1000.0;
            rec.first_us = f.first_packet_us;
            rec.last_us = f.complete_us > 0 ? f.complete_us : stamp_us(d0);
            rec.decoded_us = rec.shown_us;
            rec.reconstructed_us = rec.shown_us;
            previous = std::move(rgba).value();
          }
        }
        auto gz = gr::mask_gaze(*sh.mask, g.x, g.y);
        rec.gaze_x = gz[0];
        rec.gaze_y = gz[1];
      }
      if (keep_images && rec.shown && quality_frame(cfg, k)) rec.image = previous;
      result.frames.push_back(std::move(rec));
    }
  } catch (...) {
    gc::GazeSampleMsg bye;
    bye.capture_us = static_cast<std::uint64_t>(gc::now_us());
    (void)client.send_gaze(bye);
    server_thread.join();
    throw;
  }
  // Goodbye: a gaze past the last frame ends the server loop. The frame counter is the seq.
  for (int extra = 0; extra < 1; ++extra) {
    gc::GazeSampleMsg bye;
    bye.capture_us = static_cast<std::uint64_t>(gc::now_us());
    client.send_gaze(bye).value();
  }
  server_thread.join();
  result.server = server->counters();
  {
    const auto c = client.counters();
    result.client_counters = {{"datagrams", c.datagrams}, {"garbage", c.garbage}, {"stale", c.stale},
                              {"nack_requests", c.nack_requests}, {"damaged_frames", result.damaged},
                              {"keyframe_requests_at_server", result.server.keyframe_requests}};
    if (mode != "samples") result.client_counters["h264_assembler"] = gc::to_json(assembler.stats());
  }
  server->stop();
  if (relay) {
    relay->stop();
    auto c = relay->counters();
    result.relay_dropped = c.dropped_random + c.dropped_burst;
  }
  if (!server_error.empty()) throw ErrorException(Error{mode + " server: " + server_error});
  return result;
}

// Where each frame's gaze-to-photon time went, along the critical path of the lockstep: the
// gaze's way to the server, its wait there for the frame to start, render, encode, send (the
// last datagram handed to the socket), the wire (to the client's last datagram of the frame),
// the client's payload decode, reconstruction (samples) and the rest to the shown picture. The
// segments add up to the frame's latency; per frame (with its round), and their median and p95
// over the frames of every round.
nlohmann::json timeline_json(const std::vector<RunResult>& rounds) {
  static const char* kSegments[] = {"gaze_to_server_ms", "server_wait_ms", "render_ms", "encode_ms", "send_ms",
                                    "wire_ms",           "client_decode_ms", "reconstruct_ms", "show_ms"};
  constexpr std::size_t kN = std::size(kSegments);
  nlohmann::json frames = nlohmann::json::array();
  std::vector<std::vector<double>> per(kN);
  for (std::size_t round = 0; round < rounds.size(); ++round) {
    const RunResult& r = rounds[round];
    std::map<int, const ServerStamps*> by_frame;
    for (const auto& st : r.stamps) by_frame[st.frame] = &st;
    for (int k = 0; k < static_cast<int>(r.frames.size()); ++k) {
      const auto& f = r.frames[static_cast<std::size_t>(k)];
      auto it = by_frame.find(k);
      if (!f.shown || it == by_frame.end()) continue;
      const ServerStamps& st = *it->second;
      const std::int64_t at[kN + 1] = {f.capture_us,       st.arrival_us, st.start_us, st.render_us,
                                       st.encode_us,       st.sent_us,    f.last_us,   f.decoded_us,
                                       f.reconstructed_us, f.shown_us};
      nlohmann::json row{
          {"frame", k}, {"round", round}, {"latency_ms", std::round(f.latency_ms * 100) / 100}};
      for (std::size_t i = 0; i < kN; ++i) {
        const double ms = static_cast<double>(at[i + 1] - at[i]) / 1000.0;
        per[i].push_back(ms);
        row[kSegments[i]] = ms;
      }
      frames.push_back(row);
    }
  }
  nlohmann::json median = nlohmann::json::object(), p95 = nlohmann::json::object();
  for (std::size_t i = 0; i < kN; ++i) {
    median[kSegments[i]] = per[i].empty() ? nlohmann::json(nullptr) : nlohmann::json(percentile(per[i], 50));
    p95[kSegments[i]] = per[i].empty() ? nlohmann::json(nullptr) : nlohmann::json(percentile(per[i], 95));
  }
  return {{"median", median}, {"p95", p95}, {"frames", frames}};
}

// Samples packed into a picture: rays in cast order, 256 per 16x16 macroblock (Morton order
// inside it, so neighbouring rays stay neighbours), macroblocks in raster order.
struct Packing {
  int width = 1024, height = 0;
};
std::array<int, 2> demorton8(std::uint32_t j) {
  int x = 0, y = 0;
  for (int b = 0; b < 4; ++b) {
    x |= static_cast<int>((j >> (2 * b)) & 1u) << b;
    y |= static_cast<int>((j >> (2 * b + 1)) & 1u) << b;
  }
  return {x, y};
}
std::array<int, 2> packed_at(const Packing& p, std::size_t k) {
  const std::size_t mb = k / 256, per_row = static_cast<std::size_t>(p.width / 16);
  auto in = demorton8(static_cast<std::uint32_t>(k % 256));
  return {static_cast<int>(mb % per_row) * 16 + in[0], static_cast<int>(mb / per_row) * 16 + in[1]};
}

// x264 over the samples in mask-slot layout ("x264-slots"): every mask ray has a fixed place in
// the packed picture whatever the gaze, so a ray cast frame after frame from the same mask
// offset lands on the same packed pixel and x264's P-frames predict it from the previous frame.
// Slots: 256 consecutive mask rays (Morton order on the mask, so a compact patch of the screen)
// per 16x16 macroblock, Morton order inside it, macroblocks on a Z-curve over the plane, so
// neighbouring macroblocks of the packed picture hold neighbouring patches of the screen (for
// the fovea's dense rays; in the periphery a patch is larger than its screen distance to the
// next). Colour as three planes (Y, Cb, Cr, BT.601 full range) stacked in the luma of one
// picture, chroma flat: no 4:2:0 subsampling across unrelated rays, and Cb/Cr get their own QP.
struct SlotLayout {
  int mb_w = 1, mb_h = 1;  // per plane, powers of two
  int chunk_x_bits = 0, chunk_bits = 0;
  int width() const { return mb_w * 16; }
  int plane_height() const { return mb_h * 16; }
  int height() const { return 3 * plane_height(); }
  // Chunk bits alternate x, y (x first); the axis with more bits takes the rest.
  bool raster = false;
  std::array<int, 2> mb_of(std::size_t chunk) const {
    if (raster) return {static_cast<int>(chunk % static_cast<std::size_t>(mb_w)), static_cast<int>(chunk / static_cast<std::size_t>(mb_w))};
    int x = 0, y = 0, xb = 0, yb = 0;
    const int y_bits = chunk_bits - chunk_x_bits;
    for (int b = 0; b < chunk_bits; ++b) {
      const int bit = static_cast<int>((chunk >> b) & 1u);
      const bool to_x = yb >= y_bits || (xb < chunk_x_bits && (b % 2 == 0 || yb >= y_bits));
      if (to_x) x |= bit << xb++;
      else y |= bit << yb++;
    }
    return {x, y};
  }
  std::array<int, 2> at(std::size_t ray) const {
    auto mb = mb_of(ray / 256);
    auto in = demorton8(static_cast<std::uint32_t>(ray % 256));
    return {mb[0] * 16 + in[0], mb[1] * 16 + in[1]};
  }
};
SlotLayout slot_layout(std::size_t rays) {
  SlotLayout l;
  const std::size_t chunks = std::max<std::size_t>(1, (rays + 255) / 256);
  while ((std::size_t{1} << l.chunk_bits) < chunks) ++l.chunk_bits;
  l.chunk_x_bits = (l.chunk_bits + 1) / 2;
  l.mb_w = 1 << l.chunk_x_bits;
  l.mb_h = 1 << (l.chunk_bits - l.chunk_x_bits);
  return l;
}

// The mask offset the server casts with: the gaze itself (hold_px 0), or held until the gaze
// leaves a circle of hold_px around it or a saccade starts, so during a fixation's drift and
// tremor every frame casts the same rays at the same screen pixels.
struct GazeHold {
  double hold_px = 0;
  bool have = false;
  double x = 0, y = 0;
  std::array<double, 2> apply(double gx, double gy, bool saccade) {
    if (!have || saccade || std::hypot(gx - x, gy - y) > hold_px) {
      x = gx;
      y = gy;
      have = true;
    }
    return {x, y};
  }
};

struct SlotCoderOptions {
  double hold_deg = 0;
  int best_qp = 29;         // the foveal ramp's core QP (the wall's ramp otherwise)
  int worst_qp = 51;        // the ramp's QP at and beyond region_deg
  double region_deg = 10;   // the ramp's radius
  int chroma_qp_offset = 6; // Cb, Cr planes
  std::string preset = "ultrafast";
  // slots: mask ray i at slot i; cast: the k-th cast ray at slot k (the layout moves with the
  // cast set); raster instead of the Z-curve puts slot chunks' macroblocks in raster order.
  bool cast_order = false;
  bool raster = false;
  bool fill = true;  // slots of rays not cast continue the last cast ray's value (false: black)
  // levels: screen-aligned cells per density level (client/remote_levels.hpp), 4:2:0 RGB.
  bool levels = false;
  double level_bias = 0;     // added to the level before its floor (> 0: coarser cells, more sharing)
  double level_qp_step = 0;  // QP lowered per level
  int max_level = 4;
  std::string name() const {
    char b[200];
    if (levels) {
      std::snprintf(b, sizeof(b), "x264-levels hold %.2g deg, QP %d-%d over %.3g deg, bias %.2g, -%.2g QP/level, max level %d, %s",
                    hold_deg, best_qp, worst_qp, region_deg, level_bias, level_qp_step, max_level, preset.c_str());
      return b;
    }
    std::snprintf(b, sizeof(b), "x264-%s%s%s hold %.2g deg, QP %d-%d over %.3g deg, chroma +%d, %s", cast_order ? "cast" : "slots",
                  raster ? "-raster" : "", fill ? "" : " black", hold_deg, best_qp, worst_qp, region_deg, chroma_qp_offset, preset.c_str());
    return b;
  }
};
// "hold=1,qp=29,worst=51,region=10,chroma=6,preset=ultrafast" (any subset; the rest default).
Result<SlotCoderOptions> parse_slot_variant(const std::string& spec) {
  SlotCoderOptions o;
  std::size_t at = 0;
  while (at < spec.size()) {
    const std::size_t end = std::min(spec.find(',', at), spec.size());
    const std::string kv = spec.substr(at, end - at);
    at = end + 1;
    const std::size_t eq = kv.find('=');
    if (eq == std::string::npos) return Error{"--slots: '" + kv + "' in '" + spec + "' is not key=value"};
    const std::string k = kv.substr(0, eq), v = kv.substr(eq + 1);
    try {
      if (k == "hold") o.hold_deg = std::stod(v);
      else if (k == "qp") o.best_qp = std::stoi(v);
      else if (k == "worst") o.worst_qp = std::stoi(v);
      else if (k == "region") o.region_deg = std::stod(v);
      else if (k == "chroma") o.chroma_qp_offset = std::stoi(v);
      else if (k == "preset") o.preset = v;
      else if (k == "fill") o.fill = v != "0";
      else if (k == "bias") o.level_bias = std::stod(v);
      else if (k == "lq") o.level_qp_step = std::stod(v);
      else if (k == "maxlevel") o.max_level = std::stoi(v);
      else if (k == "order") {
        if (v != "slots" && v != "cast" && v != "levels") return Error{"--slots: order=" + v + " (slots, cast, levels)"};
        o.cast_order = v == "cast";
        o.levels = v == "levels";
      } else if (k == "mbs") {
        if (v != "z" && v != "raster") return Error{"--slots: mbs=" + v + " (z, raster)"};
        o.raster = v == "raster";
      }
      else return Error{"--slots: unknown key '" + k + "' in '" + spec + "' (hold, qp, worst, region, chroma, preset, order, mbs, fill, bias, lq, maxlevel)"};
    } catch (const std::exception&) {
      return Error{"--slots: '" + v + "' is not a number in '" + spec + "'"};
    }
  }
  if (o.best_qp < 0 || o.best_qp > 51 || o.worst_qp < o.best_qp || o.worst_qp > 51)
    return Error{"--slots: QPs 0 <= qp <= worst <= 51 in '" + spec + "'"};
  if (!(o.region_deg > 0) || o.hold_deg < 0) return Error{"--slots: region > 0 and hold >= 0 in '" + spec + "'"};
  return o;
}

// One x264-slots stream: server side (pack, QP map, encode) and client side (decode, unpack)
// with its own encoder and decoder state.
class SlotCoder {
 public:
  SlotCoder(const stippling::SamplingMask& mask, const SlotCoderOptions& o)
      : mask_(&mask), o_(o), layout_(slot_layout(mask.ray_count())),
        region_px_(o.region_deg * mask.view.display.pixels_per_degree()) {
    layout_.raster = o.raster;
    encoder::EncoderConfig ec;
    ec.preset = o.preset;
    ec.width = layout_.width();
    ec.height = layout_.height();
    ec.base_qp = 51;
    ec.threads = 1;
    enc_.emplace(encoder::H264Encoder::create(ec).value());
    dec_.emplace(encoder::H264Decoder::create().value());
    pic_ = encoder::Yuv420Image(ec.width, ec.height);
    std::fill(pic_.u.begin(), pic_.u.end(), std::uint8_t{128});
    std::fill(pic_.v.begin(), pic_.v.end(), std::uint8_t{128});
    slot_of_.resize(mask.ray_count());
    for (std::size_t i = 0; i < slot_of_.size(); ++i) {
      auto a = layout_.at(i);
      slot_of_[i] = static_cast<std::uint32_t>(a[1] * layout_.width() + a[0]);
    }
  }
  // Server: the cast colours (cast order for mask offset gaze_x/y) coded; the QP ramp is centred
  // on the true gaze (tx, ty). Returns the coded bytes.
  encoder::EncodedFrame encode(const std::vector<std::uint32_t>& cast, int gaze_x, int gaze_y, double tx, double ty) {
    const auto on = stippling::rays_on_screen(*mask_, gaze_x, gaze_y);
    std::fill(pic_.y.begin(), pic_.y.end(), std::uint8_t{0});
    const std::size_t plane = static_cast<std::size_t>(layout_.width()) * layout_.plane_height();
    const int planes_mbs = layout_.mb_w * layout_.mb_h;
    std::vector<double> near(static_cast<std::size_t>(planes_mbs), 1e9);
    const int W = mask_->screen_width, H = mask_->screen_height;
    for (std::size_t k = 0; k < on.size() && k < cast.size(); ++k) {
      const std::uint32_t i = on[k], c = cast[k];
      const double r = c & 0xff, g = (c >> 8) & 0xff, b = (c >> 16) & 0xff;
      const double Y = 0.299 * r + 0.587 * g + 0.114 * b;
      const double Cb = 128 - 0.168736 * r - 0.331264 * g + 0.5 * b;
      const double Cr = 128 + 0.5 * r - 0.418688 * g - 0.081312 * b;
      const std::size_t s = o_.cast_order ? slot_of_[k] : slot_of_[i];
      pic_.y[s] = to8(Y);
      pic_.y[s + plane] = to8(Cb);
      pic_.y[s + 2 * plane] = to8(Cr);
      const double sx = mask_->ray_x[i] + gaze_x - W, sy = mask_->ray_y[i] + gaze_y - H;
      const std::size_t mb = (s / layout_.width() / 16) * layout_.mb_w + (s % layout_.width()) / 16;
      near[mb] = std::min(near[mb], std::hypot(sx - tx, sy - ty) / region_px_);
    }
    // Slots of rays not cast take the value of the cast ray before them in slot order (the
    // next one for a leading run): a flat continuation instead of black between cast rays, so
    // a macroblock straddling the screen's edge codes no false edges.
    if (o_.fill) {
      placed_.assign(slot_of_.size(), 0);
      for (std::size_t k = 0; k < on.size() && k < cast.size(); ++k) placed_[o_.cast_order ? k : on[k]] = 1;
      std::size_t first = 0;
      while (first < placed_.size() && !placed_[first]) ++first;
      if (first < placed_.size()) {
        std::size_t src = slot_of_[first];
        for (std::size_t i = 0; i < placed_.size(); ++i) {
          if (placed_[i]) {
            src = slot_of_[i];
            continue;
          }
          const std::size_t d = slot_of_[i];
          for (int p = 0; p < 3; ++p) pic_.y[d + p * plane] = pic_.y[src + p * plane];
        }
      }
    }
    foveation::QpMapParams ramp = wall_fovea();
    ramp.best_qp = o_.best_qp;
    ramp.worst_qp = o_.worst_qp;
    foveation::QpMap qp;
    qp.mb_width = layout_.mb_w;
    qp.mb_height = 3 * layout_.mb_h;
    qp.qp.assign(static_cast<std::size_t>(qp.mb_width) * qp.mb_height, 51);
    for (int m = 0; m < planes_mbs; ++m) {
      if (near[static_cast<std::size_t>(m)] > 1e8) continue;  // no cast ray: flat, skipped
      const int q = foveation::qp_at_normalised_distance(ramp, near[static_cast<std::size_t>(m)]);
      qp.qp[static_cast<std::size_t>(m)] = static_cast<std::int8_t>(q);
      for (int p = 1; p < 3; ++p)
        qp.qp[static_cast<std::size_t>(m + p * planes_mbs)] = static_cast<std::int8_t>(std::min(51, q + o_.chroma_qp_offset));
    }
    return enc_->encode(pic_.view(), &qp).value();
  }
  // Client: decode, and the mask-order colours for reconstruct_samples (not cast rays
  // kSampleNotCast; opacity 255: the picture carries colour over the background only).
  std::vector<std::uint32_t> decode(const encoder::EncodedFrame& coded, int gaze_x, int gaze_y) {
    auto pics = dec_->decode(coded.data.data(), coded.data.size()).value();
    const auto& y = pics.back().picture.y;
    const std::size_t plane = static_cast<std::size_t>(layout_.width()) * layout_.plane_height();
    std::vector<std::uint32_t> out(mask_->ray_count(), kSampleNotCastValue);
    const auto on = stippling::rays_on_screen(*mask_, gaze_x, gaze_y);
    for (std::size_t k = 0; k < on.size(); ++k) {
      const std::uint32_t i = on[k];
      const std::size_t s = o_.cast_order ? slot_of_[k] : slot_of_[i];
      const double Y = y[s], Cb = y[s + plane] - 128.0, Cr = y[s + 2 * plane] - 128.0;
      const std::uint32_t r = to8(Y + 1.402 * Cr), g = to8(Y - 0.344136 * Cb - 0.714136 * Cr), b = to8(Y + 1.772 * Cb);
      std::uint32_t c = r | (g << 8) | (b << 16) | (0xffu << 24);
      if (c == kSampleNotCastValue) c ^= 1u;
      out[i] = c;
    }
    return out;
  }
  const SlotLayout& layout() const { return layout_; }

 private:
  static constexpr std::uint32_t kSampleNotCastValue = gr::kSampleNotCast;
  static std::uint8_t to8(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }
  const stippling::SamplingMask* mask_;
  SlotCoderOptions o_;
  SlotLayout layout_;
  double region_px_;
  std::optional<encoder::H264Encoder> enc_;
  std::optional<encoder::H264Decoder> dec_;
  encoder::Yuv420Image pic_;
  std::vector<std::uint32_t> slot_of_;
  std::vector<std::uint8_t> placed_;
};

nlohmann::json coder_table(const Shared& sh, const std::map<int, ImageRGBA8>& dense_refs) {
  // Offline, on the same sequence: cast every frame once, code it three ways; the x264 one is
  // decoded and reconstructed on its own client so its foveal PSNR is measured as shown.
  const RemoteConfig& cfg = sh.cfg;
  auto fov = gr::FoveatedRenderer::create(*sh.server_ctx, *sh.renderer, *sh.mask).value();
  auto exact = gr::FoveatedRenderer::create_reconstructor(*sh.client_ctx, *sh.mask).value();
  auto lossy = gr::FoveatedRenderer::create_reconstructor(*sh.client_ctx, *sh.mask).value();
  Packing pk;
  pk.height = static_cast<int>((sh.mask->ray_count() + 16383) / 16384) * 16;
  encoder::EncoderConfig ec;
  ec.width = pk.width;
  ec.height = pk.height;
  ec.base_qp = 51;
  ec.threads = 1;
  auto enc = encoder::H264Encoder::create(ec).value();
  auto dec = encoder::H264Decoder::create().value();
  gr::FoveatedOptions show = sh.fo;
  show.readback = true;
  std::vector<double> raw_b, zstd_b, x264_b;
  gr::QualitySum q_exact, q_x264, p_exact, p_x264;
  for (int k = 0; k < cfg.frames; ++k) {
    const Gaze& g = sh.gazes[static_cast<std::size_t>(k)];
    const gr::Camera cam = camera_at(sh.base_camera, cfg, k);
    auto cast = fov.cast_samples(cam, {g.x, g.y, g.saccade}, sh.fo).value();
    gc::SamplesFrameInfo info;
    info.gaze_x = static_cast<std::int16_t>(cast.gaze_x);
    info.gaze_y = static_cast<std::int16_t>(cast.gaze_y);
    double bytes[2] = {0, 0};
    for (int c = 0; c < 2; ++c) {
      gc::SamplesCodecOptions o;
      o.coder = c == 0 ? gc::SamplesCoder::raw : gc::SamplesCoder::zstd_delta;
      const auto payloads = gc::encode_samples(info, cast.colours, o).value();
      // 40 bytes of RTP header and extensions per datagram, as packetize_samples writes them.
      for (const auto& p : payloads) bytes[c] += static_cast<double>(p.size()) + 40;
    }
    raw_b.push_back(bytes[0]);
    zstd_b.push_back(bytes[1]);
    // x264: pack, a QP per macroblock from the mean eccentricity of its rays, encode, decode, unpack.
    ImageRGBA8 pic(pk.width, pk.height);
    std::fill(pic.pixels.begin(), pic.pixels.end(), std::uint8_t{0});
    const auto on = stippling::rays_on_screen(*sh.mask, cast.gaze_x, cast.gaze_y);
    foveation::QpMap qp;
    qp.mb_width = pk.width / 16;
    qp.mb_height = pk.height / 16;
    qp.qp.assign(static_cast<std::size_t>(qp.mb_width) * qp.mb_height, 51);
    const double r_px = cfg.region_deg * sh.mask->view.display.pixels_per_degree();
    std::vector<double> mb_ecc(qp.qp.size(), 0.0);
    for (std::size_t j = 0; j < cast.colours.size(); ++j) {
      auto at = packed_at(pk, j);
      std::uint8_t* px = pic.at(at[0], at[1]);
      const std::uint32_t c = cast.colours[j];
      px[0] = static_cast<std::uint8_t>(c), px[1] = static_cast<std::uint8_t>(c >> 8), px[2] = static_cast<std::uint8_t>(c >> 16);
      px[3] = 255;
      const std::uint32_t i = on[j];
      const double sx = sh.mask->ray_x[i] + cast.gaze_x - cfg.width, sy = sh.mask->ray_y[i] + cast.gaze_y - cfg.height;
      // The wall's QP ramp over the distance from the gaze (r = 1 at the foveal region's edge).
      const double d = std::max(std::abs(sx - cast.gaze_x), std::abs(sy - cast.gaze_y)) / r_px;
      const std::size_t mb = j / 256;
      if (j % 256 == 0) mb_ecc[mb] = d;
      else mb_ecc[mb] = std::min(mb_ecc[mb], d);  // the macroblock's ray nearest the gaze decides
    }
    const std::size_t used_mbs = (cast.colours.size() + 255) / 256;
    for (std::size_t mb = 0; mb < used_mbs; ++mb) {
      auto at = packed_at(pk, mb * 256);
      qp.qp[static_cast<std::size_t>(at[1] / 16) * qp.mb_width + static_cast<std::size_t>(at[0] / 16)] =
          static_cast<std::int8_t>(foveation::qp_at_normalised_distance(wall_fovea(), mb_ecc[mb]));
    }
    auto coded = enc.encode(encoder::RgbaView::of(pic), &qp).value();
    std::size_t packets = (coded.data.size() + 1199) / 1200;
    x264_b.push_back(static_cast<double>(coded.data.size() + packets * 40));
    auto pics = dec.decode(coded.data.data(), coded.data.size()).value();
    auto back = encoder::yuv420_to_rgba(pics.back().picture.view()).value();
    std::vector<std::uint32_t> x264_colours(cast.colours.size());
    for (std::size_t j = 0; j < cast.colours.size(); ++j) {
      auto at = packed_at(pk, j);
      const std::uint8_t* px = back.at(at[0], at[1]);
      // Opacity is not in the picture: x264 codes colour only; opaque stands in for it.
      x264_colours[j] = px[0] | (px[1] << 8) | (px[2] << 16) | (0xffu << 24);
    }
    auto ce = gr::mask_order_samples(*sh.mask, cast.gaze_x, cast.gaze_y, cast.colours, {}, nullptr);
    auto cx = gr::mask_order_samples(*sh.mask, cast.gaze_x, cast.gaze_y, x264_colours, {}, nullptr);
    auto ie = exact.reconstruct_samples({cast.gaze_x, cast.gaze_y, cast.restart_history, ce}, show).value().image;
    auto ix = lossy.reconstruct_samples({cast.gaze_x, cast.gaze_y, cast.restart_history, cx}, show).value().image;
    if (auto it = dense_refs.find(k); it != dense_refs.end()) {
      // Content from the reference only: the x264 samples carry no opacity.
      q_exact.add(foveal_content(ie, it->second, sh.mask->view, cast.gaze_x, cast.gaze_y, false));
      q_x264.add(foveal_content(ix, it->second, sh.mask->view, cast.gaze_x, cast.gaze_y, false));
      p_exact.add(gr::compare_foveated(ie, it->second, sh.mask->view, sh.mask->acuity, cast.gaze_x, cast.gaze_y).periphery);
      p_x264.add(gr::compare_foveated(ix, it->second, sh.mask->view, sh.mask->acuity, cast.gaze_x, cast.gaze_y).periphery);
    }
  }
  auto row = [&](const std::string& name, const std::vector<double>& b, const gr::QualitySum& fovea,
                 const gr::QualitySum& periphery, const std::string& note) {
    double mean = 0;
    for (double v : b) mean += v;
    mean /= static_cast<double>(std::max<std::size_t>(1, b.size()));
    return nlohmann::json{{"coder", name},
                          {"bytes_per_frame", to_json(summarize(b))},
                          {"avg_mbps", mean * 8 * cfg.fps / 1e6},
                          {"foveal_psnr_content_db", num(fovea.psnr_db())},
                          {"peripheral_ssim", num(periphery.ssim())},
                          {"note", note}};
  };
  auto rows = nlohmann::json::array(
      {row("raw", raw_b, q_exact, p_exact, "4 bytes per ray, lossless"),
       row("zstd-delta", zstd_b, q_exact, p_exact, "planar byte deltas in Morton order, zstd level 3, lossless (default)"),
       row("x264-packed", x264_b, q_x264, p_x264,
           "256 rays per macroblock in Morton order, QP per macroblock from the wall's foveal ramp over its ray nearest the "
           "gaze; colour only (opacity not coded); one slice stream, no per-packet independence")});
  // x264-slots: for each mask hold and foveal QP, its own cast (the hold moves the mask), encoder,
  // decoder and client reconstruction; quality within 2.5 deg of the true gaze.
  const double ppd = sh.mask->view.display.pixels_per_degree();
  for (const std::string& spec : cfg.slots) {
    {
      const SlotCoderOptions so = parse_slot_variant(spec).value();
      const double hold_deg = so.hold_deg;
      auto cast_fov = gr::FoveatedRenderer::create(*sh.server_ctx, *sh.renderer, *sh.mask).value();
      auto client = gr::FoveatedRenderer::create_reconstructor(*sh.client_ctx, *sh.mask).value();
      // The same casts reconstructed losslessly: what the coder's client should show, within
      // the Y/Cb/Cr rounding (foveal_psnr_vs_lossless_db), whatever the casts lose against the
      // dense reference.
      auto lossless = gr::FoveatedRenderer::create_reconstructor(*sh.client_ctx, *sh.mask).value();
      std::optional<SlotCoder> slot_coder;
      std::optional<gc::LevelSamplesCoder> level_coder;
      if (so.levels) {
        gc::LevelCoderOptions lo;
        lo.layout.bias = so.level_bias;
        lo.layout.max_level = so.max_level;
        lo.best_qp = so.best_qp;
        lo.worst_qp = so.worst_qp;
        lo.region_deg = so.region_deg;
        lo.level_qp_step = so.level_qp_step;
        lo.preset = so.preset;
        level_coder.emplace(gc::LevelSamplesCoder::create(*sh.mask, wall_fovea(), lo).value());
      } else {
        slot_coder.emplace(*sh.mask, so);
      }
      GazeHold hold{hold_deg * ppd};
      std::vector<double> b, enc_ms, dec_ms, shared;
      gr::QualitySum qf, qp, q_lossless;
      int moves = 0, idr = 0;
      std::array<int, 2> last{-1, -1};
      for (int k = 0; k < cfg.frames; ++k) {
        const Gaze& g = sh.gazes[static_cast<std::size_t>(k)];
        const auto h = hold.apply(g.x, g.y, g.saccade);
        auto cast = cast_fov.cast_samples(camera_at(sh.base_camera, cfg, k), {h[0], h[1], g.saccade}, sh.fo).value();
        if (cast.gaze_x != last[0] || cast.gaze_y != last[1]) ++moves;
        last = {cast.gaze_x, cast.gaze_y};
        auto coded = level_coder ? level_coder->encode(cast.colours, cast.gaze_x, cast.gaze_y, g.x, g.y).value()
                                 : slot_coder->encode(cast.colours, cast.gaze_x, cast.gaze_y, g.x, g.y);
        if (level_coder) shared.push_back(static_cast<double>(level_coder->last_shared()) / std::max<std::size_t>(1, cast.colours.size()));
        idr += coded.idr ? 1 : 0;
        enc_ms.push_back(coded.encode_ms);
        b.push_back(static_cast<double>(coded.data.size() + coded.nals.size() * 40));
        const auto t0 = std::chrono::steady_clock::now();
        auto colours = level_coder ? level_coder->decode(coded.data, cast.gaze_x, cast.gaze_y, gr::kSampleNotCast).value()
                                   : slot_coder->decode(coded, cast.gaze_x, cast.gaze_y);
        dec_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        auto img = client.reconstruct_samples({cast.gaze_x, cast.gaze_y, cast.restart_history, colours}, show).value().image;
        auto cast_in_mask_order = gr::mask_order_samples(*sh.mask, cast.gaze_x, cast.gaze_y, cast.colours, {}, nullptr);
        auto exact_img = lossless.reconstruct_samples({cast.gaze_x, cast.gaze_y, cast.restart_history, cast_in_mask_order}, show).value().image;
        if (auto it = dense_refs.find(k); it != dense_refs.end()) {
          const int tx = static_cast<int>(std::lround(g.x)), ty = static_cast<int>(std::lround(g.y));
          qf.add(foveal_content(img, it->second, sh.mask->view, tx, ty, false));
          q_lossless.add(foveal_content(img, exact_img, sh.mask->view, tx, ty, false));
          qp.add(gr::compare_foveated(img, it->second, sh.mask->view, sh.mask->acuity, tx, ty).periphery);
        }
      }
      const std::string name = so.name();
      auto r = row(name, b, qf, qp,
                   so.levels ? "screen-aligned level packing (each cast ray in the 2^L px cell of its density level, one "
                               "sub-picture per level, pull-push fill), RGB in 4:2:0, QP per macroblock from the foveal ramp "
                               "at its screen point nearest the true gaze; colour only"
                             : "mask-slot layout (every mask ray a fixed packed pixel, Z-curve macroblocks), Y/Cb/Cr planes in luma, "
                               "QP per macroblock from the foveal ramp at its cast ray nearest the true gaze, chroma planes +" +
                                   std::to_string(so.chroma_qp_offset) + "; colour only");
      r["variant"] = spec;
      r["foveal_psnr_vs_lossless_db"] = num(q_lossless.psnr_db());
      r["hold_deg"] = hold_deg;
      r["best_qp"] = so.best_qp;
      r["worst_qp"] = so.worst_qp;
      r["region_deg"] = so.region_deg;
      r["chroma_qp_offset"] = so.chroma_qp_offset;
      r["preset"] = so.preset;
      r["mask_offset_changes"] = moves;
      r["idr_frames"] = idr;
      if (level_coder) {
        const auto& lay = level_coder->layout();
        r["picture"] = std::to_string(lay.picture_width()) + "x" + std::to_string(lay.picture_height());
        nlohmann::json wins = nlohmann::json::array();
        std::vector<std::size_t> per_level(8, 0);
        for (std::size_t i = 0; i < sh.mask->ray_count(); ++i) ++per_level[static_cast<std::size_t>(lay.level_of(static_cast<std::uint32_t>(i)))];
        for (const auto& w : lay.windows())
          wins.push_back({{"level", w.level}, {"cells", std::to_string(w.cells_w) + "x" + std::to_string(w.cells_h)},
                          {"at", std::to_string(w.pic_x) + "," + std::to_string(w.pic_y)},
                          {"mask_rays", per_level[static_cast<std::size_t>(w.level)]}});
        r["level_windows"] = wins;
        r["level_bias"] = so.level_bias;
        r["level_qp_step"] = so.level_qp_step;
        r["shared_cell_fraction"] = to_json(summarize(shared));
      } else {
        r["picture"] = std::to_string(slot_coder->layout().width()) + "x" + std::to_string(slot_coder->layout().height());
      }
      r["encode_ms"] = to_json(summarize(enc_ms));
      r["decode_unpack_ms"] = to_json(summarize(dec_ms));
      rows.push_back(r);
      log::info("remote bench: ", name, ": ", r["avg_mbps"].get<double>(), " Mb/s, fovea ", qf.psnr_db(), " dB, periphery SSIM ",
                qp.ssim(), ", ", moves, " mask moves");
    }
  }
  return rows;
}

int run(const RemoteConfig& cfg_in) {
  RemoteConfig cfg = cfg_in;
  const std::string volume_spec = cfg.volume.empty() ? "synthetic:mandelbulb:256" : cfg.volume;
  if (volume_spec.rfind("synthetic:", 0) != 0 && !fs::is_regular_file(volume_spec))
    throw ErrorException(Error{"--volume: " + volume_spec + ": no such file"});
  if (!cfg.gaze_file.empty() && !fs::is_regular_file(cfg.gaze_file))
    throw ErrorException(Error{"--gaze: " + cfg.gaze_file + ": no such file"});
  for (const auto& m : cfg.modes)
    if (m != "samples" && m != "foveated-h264" && m != "medium-h264")
      throw ErrorException(Error{"--modes: unknown mode '" + m + "' (samples, foveated-h264, medium-h264)"});
  for (const auto& spec : cfg.slots)  // before the slow part: a bad row fails at once
    if (auto o = parse_slot_variant(spec); !o) throw ErrorException(o.error());
  const std::string load_before = load_average();
  const auto t_start = std::chrono::steady_clock::now();

  gr::ContextOptions co;
  co.device = cfg.device;
  auto server_ctx = gr::VulkanContext::create(co).value();
  auto client_ctx = gr::VulkanContext::create(co).value();
  auto vol = gr::load_volume(volume_spec).value();
  auto tf = gr::transfer_function_from_spec(cfg.tf).value();
  auto renderer = gr::Renderer::create(server_ctx, vol, tf).value();

  stippling::StippleConfig sc;
  sc.screen_width = cfg.width;
  sc.screen_height = cfg.height;
  sc.seed = cfg.seed;
  sc.progress = false;
  sc.acuity.mar_samples = gr::kDefaultMarSamples;
  sc.acuity.density_floor = gr::kDefaultDensityFloor;
  if (cfg.diagonal_in > 0) sc.display = foveation::Display::from_diagonal(cfg.width, cfg.height, cfg.diagonal_in, 0.60);
  const fs::path cache = cfg.mask_cache.empty() ? gr::default_mask_cache_dir() : fs::path(cfg.mask_cache);
  bool built = false;
  auto mask = gr::cached_sampling_mask(sc, cache, &built).value();
  mask.acuity.mar_samples = sc.acuity.mar_samples;
  const fs::path mask_file = cache / gr::mask_cache_name(sc);
  const std::uint64_t mask_hash = gc::mask_file_hash(mask_file).value();
  log::info("remote bench: ", cfg.width, "x", cfg.height, " mask with ", mask.ray_count(), " rays (", mask_file.string(),
            ", hash ", gc::hash_hex(mask_hash), ")");

  Shared sh;
  sh.cfg = cfg;
  sh.server_ctx = &server_ctx;
  sh.client_ctx = &client_ctx;
  sh.renderer = &renderer;
  sh.mask = &mask;
  sh.mask_hash = mask_hash;
  sh.base_camera = gr::frame_box(vol.half_extent(), static_cast<float>(cfg.width) / static_cast<float>(cfg.height));
  sh.gazes = gaze_sequence(cfg, mask);
  sh.fo.render.early_termination = true;
  sh.fo.render.empty_space_skipping = true;

  // Dense references for the quality frames (the costly part: ~1-3 s each at 1024^2 on lavapipe).
  std::map<int, ImageRGBA8> dense;
  for (int k = 0; k < cfg.frames; ++k) {
    if (!quality_frame(cfg, k)) continue;
    gr::RenderOptions ro = sh.fo.render;
    ro.readback = true;
    dense[k] = renderer.render(camera_at(sh.base_camera, cfg, k), cfg.width, cfg.height, ro).value().image;
  }
  log::info("remote bench: ", dense.size(), " dense reference frames");

  // The clean rounds, every mode once per round, round r in the mode order rotated by r, each
  // timed session after its mode's untimed lead-in session (RemoteConfig::rounds).
  const int n_rounds = cfg.rounds > 0 ? cfg.rounds : static_cast<int>(cfg.modes.size());
  std::map<std::string, std::vector<RunResult>> rounds_of;
  std::map<std::string, std::vector<int>> position_of;  // each round's place of the mode in its order
  nlohmann::json orders = nlohmann::json::array();
  for (int r = 0; r < n_rounds; ++r) {
    nlohmann::json order = nlohmann::json::array();
    for (std::size_t i = 0; i < cfg.modes.size(); ++i) {
      const std::string& mode = cfg.modes[(i + static_cast<std::size_t>(r)) % cfg.modes.size()];
      order.push_back(mode);
      if (cfg.lead_in > 0) {
        log::info("remote bench: round ", r + 1, "/", n_rounds, ": ", mode, ", untimed lead-in of ",
                  cfg.lead_in, " frames");
        (void)run_mode(sh, mode, 0.0, std::min(cfg.lead_in, cfg.frames), false);
      }
      log::info("remote bench: round ", r + 1, "/", n_rounds, ": ", mode, ", no loss");
      rounds_of[mode].push_back(run_mode(sh, mode, 0.0, cfg.frames));
      position_of[mode].push_back(static_cast<int>(i));
    }
    orders.push_back(order);
  }

  nlohmann::json modes = nlohmann::json::array();
  std::map<std::string, nlohmann::json> by_mode;
  for (const auto& mode : cfg.modes) {
    std::vector<RunResult>& runs = rounds_of[mode];
    // The rounds' frames and the server's per-frame figures pooled; per round its latency and
    // bits (rounds are the same frames, so their bits should agree).
    RunResult clean;
    nlohmann::json per_round = nlohmann::json::array();
    auto append = [](std::vector<double>& to, const std::vector<double>& from) {
      to.insert(to.end(), from.begin(), from.end());
    };
    for (std::size_t r = 0; r < runs.size(); ++r) {
      RunResult& run = runs[r];
      append(clean.bytes, run.bytes);
      append(clean.server_ms, run.server_ms);
      append(clean.server_render_ms, run.server_render_ms);
      append(clean.server_encode_ms, run.server_encode_ms);
      append(clean.server_send_ms, run.server_send_ms);
      append(clean.level_assign_ms, run.level_assign_ms);
      append(clean.level_pack_ms, run.level_pack_ms);
      append(clean.level_fill_ms, run.level_fill_ms);
      append(clean.level_convert_ms, run.level_convert_ms);
      append(clean.level_x264_ms, run.level_x264_ms);
      append(clean.gpu_raycast_ms, run.gpu_raycast_ms);
      append(clean.gpu_reconstruct_ms, run.gpu_reconstruct_ms);
      append(clean.gpu_temporal_ms, run.gpu_temporal_ms);
      append(clean.gpu_upsample_ms, run.gpu_upsample_ms);
      append(clean.gpu_frame_ms, run.gpu_frame_ms);
      append(clean.fence_ms, run.fence_ms);
      append(clean.server_faults, run.server_faults);
      clean.damaged += run.damaged;
      clean.server.datagrams_sent += run.server.datagrams_sent;
      clean.server.retransmitted += run.server.retransmitted;
      clean.server.not_in_history += run.server.not_in_history;
      clean.server.keyframe_requests += run.server.keyframe_requests;
      if (r == 0) clean.client_counters = run.client_counters;
      std::vector<double> lat_r;
      for (const auto& f : run.frames)
        if (std::isfinite(f.latency_ms)) lat_r.push_back(f.latency_ms);
      double bytes_r = 0;
      for (double b : run.bytes) bytes_r += b;
      const Distribution d = summarize(lat_r);
      per_round.push_back({{"round", r},
                           {"position", position_of[mode][r]},
                           {"p50", d.median},
                           {"p95", d.p95},
                           {"max", d.max},
                           {"count", d.count},
                           {"avg_mbps", bytes_r * 8 * cfg.fps / 1e6 /
                                            static_cast<double>(std::max<std::size_t>(1, run.bytes.size()))},
                           {"shown_fraction", run.shown_fraction()}});
      for (auto& f : run.frames) clean.frames.push_back(std::move(f));
      run.frames.clear();
    }
    std::vector<double> latency, client_ms;
    gr::QualitySum fovea;
    gr::QualitySum periphery;
    for (std::size_t j = 0; j < clean.frames.size(); ++j) {
      auto& f = clean.frames[j];
      if (std::isfinite(f.latency_ms)) latency.push_back(f.latency_ms);
      if (std::isfinite(f.client_ms)) client_ms.push_back(f.client_ms);
      auto it = dense.find(static_cast<int>(j % static_cast<std::size_t>(cfg.frames)));
      if (it == dense.end() || f.image.width == 0) continue;
      // Content pixels from the reference: decoded H.264 pictures carry no opacity.
      fovea.add(foveal_content(f.image, it->second, mask.view, f.gaze_x, f.gaze_y, false));
      periphery.add(gr::compare_foveated(f.image, it->second, mask.view, mask.acuity, f.gaze_x, f.gaze_y).periphery);
      f.image = ImageRGBA8();
    }
    // Each round's frames back with their stamps for the timeline (the pictures dropped above).
    for (std::size_t r = 0, j = 0; r < runs.size(); ++r)
      for (int k = 0; k < cfg.frames && j < clean.frames.size(); ++k, ++j)
        runs[r].frames.push_back(clean.frames[j]);
    double mean_bytes = 0, max_bytes = 0;
    for (double b : clean.bytes) {
      mean_bytes += b;
      max_bytes = std::max(max_bytes, b);
    }
    mean_bytes /= static_cast<double>(std::max<std::size_t>(1, clean.bytes.size()));
    const Distribution lat = summarize(latency);
    nlohmann::json breakdown = nlohmann::json::object();
    auto dist = [&](double FrameRecord::*field) {
      std::vector<double> v;
      for (const auto& f : clean.frames)
        if (std::isfinite(f.*field)) v.push_back(f.*field);
      return to_json(summarize(v));
    };
    if (mode != "samples") breakdown = {{"decode_ms", dist(&FrameRecord::decode_ms)}, {"convert_ms", dist(&FrameRecord::convert_ms)}};
    if (mode == "samples") {
      breakdown = {{"wire_ms", dist(&FrameRecord::wire_ms)},
                   {"mask_order_ms", dist(&FrameRecord::order_ms)},
                   {"reconstruct_samples_ms", dist(&FrameRecord::recon_ms)},
                   {"submit_to_fence_ms", dist(&FrameRecord::fence_ms)},
                   {"gpu_frame_ms", dist(&FrameRecord::gpu_ms)},
                   {"gpu_reconstruct_ms", dist(&FrameRecord::gpu_reconstruct_ms)},
                   {"gpu_temporal_ms", dist(&FrameRecord::gpu_temporal_ms)},
                   {"gpu_upsample_ms", dist(&FrameRecord::gpu_upsample_ms)}};
      if (cfg.samples_coder == "x264-levels") {
        breakdown["levels_decode_x264_ms"] = dist(&FrameRecord::level_x264_ms);
        breakdown["levels_decode_convert_ms"] = dist(&FrameRecord::level_convert_ms);
        breakdown["levels_decode_assign_ms"] = dist(&FrameRecord::level_assign_ms);
        breakdown["levels_decode_unpack_ms"] = dist(&FrameRecord::level_pack_ms);
      }
    }
    breakdown["minor_faults"] = dist(&FrameRecord::faults);
    nlohmann::json server_breakdown{{"render_ms", to_json(summarize(clean.server_render_ms))},
                                    {"encode_ms", to_json(summarize(clean.server_encode_ms))},
                                    {"send_ms", to_json(summarize(clean.server_send_ms))}};
    server_breakdown["gpu_raycast_ms"] = to_json(summarize(clean.gpu_raycast_ms));
    server_breakdown["gpu_frame_ms"] = to_json(summarize(clean.gpu_frame_ms));
    server_breakdown["submit_to_fence_ms"] = to_json(summarize(clean.fence_ms));
    server_breakdown["minor_faults"] = to_json(summarize(clean.server_faults));
    if (!clean.gpu_temporal_ms.empty()) {
      server_breakdown["gpu_reconstruct_ms"] = to_json(summarize(clean.gpu_reconstruct_ms));
      server_breakdown["gpu_temporal_ms"] = to_json(summarize(clean.gpu_temporal_ms));
      server_breakdown["gpu_upsample_ms"] = to_json(summarize(clean.gpu_upsample_ms));
    }
    if (!clean.level_x264_ms.empty()) {
      server_breakdown["levels_assign_ms"] = to_json(summarize(clean.level_assign_ms));
      server_breakdown["levels_pack_ms"] = to_json(summarize(clean.level_pack_ms));
      server_breakdown["levels_fill_ms"] = to_json(summarize(clean.level_fill_ms));
      server_breakdown["levels_convert_ms"] = to_json(summarize(clean.level_convert_ms));
      server_breakdown["levels_x264_ms"] = to_json(summarize(clean.level_x264_ms));
    }
    nlohmann::json row{
        {"mode", mode},
        {"avg_mbps", mean_bytes * 8 * cfg.fps / 1e6},
        {"max_mbps", max_bytes * 8 * cfg.fps / 1e6},
        {"latency_ms",
         {{"p50", lat.median}, {"p95", lat.p95}, {"min", lat.min}, {"max", lat.max}, {"count", lat.count}}},
        {"rounds", per_round},
        {"server_ms_median", percentile(clean.server_ms, 50)},
        {"client_ms_median", percentile(client_ms, 50)},
        {"foveal_psnr_content_db", num(fovea.psnr_db())},
        {"peripheral_ssim", num(periphery.ssim())},
        {"bytes_per_frame", to_json(summarize(clean.bytes))},
        {"server_ms", to_json(summarize(clean.server_ms))},
        {"client_ms", to_json(summarize(client_ms))},
        {"client_breakdown", breakdown},
        {"server_breakdown", server_breakdown},
        {"shown_fraction_loss_0", clean.shown_fraction()},
        {"client_counters_loss_0", clean.client_counters},
        {"server_counters_loss_0",
         {{"datagrams_sent", clean.server.datagrams_sent},
          {"retransmitted", clean.server.retransmitted},
          {"not_in_history", clean.server.not_in_history}}},
        {"frames", cfg.frames},
        {"frames_timed", clean.frames.size()},
        {"timeline", timeline_json(runs)}};
    for (double loss : cfg.losses) {
      log::info("remote bench: ", mode, ", ", loss * 100, "% loss");
      RunResult lossy = run_mode(sh, mode, loss, cfg.frames, false);
      const std::string tag = std::to_string(static_cast<int>(std::lround(loss * 100)));
      double rays = 0;
      for (const auto& f : lossy.frames) rays += f.shown ? f.rays_fraction : 0.0;
      std::vector<double> lat_l;
      for (const auto& f : lossy.frames)
        if (std::isfinite(f.latency_ms)) lat_l.push_back(f.latency_ms);
      row["shown_fraction_loss_" + tag] = lossy.shown_fraction();
      row["loss_" + tag] = {{"shown_fraction", lossy.shown_fraction()},
                            {"complete_fraction", lossy.complete_fraction()},
                            {"rays_received_fraction", lossy.frames.empty() ? NAN : rays / static_cast<double>(lossy.frames.size())},
                            {"datagrams_dropped", lossy.relay_dropped},
                            {"nacked", lossy.nacked},
                            {"repaired", lossy.repaired},
                            {"retransmitted", lossy.server.retransmitted},
                            {"client_counters", lossy.client_counters},
                            {"latency_ms", to_json(summarize(lat_l))}};
    }
    by_mode[mode] = row;
    modes.push_back(row);
  }
  nlohmann::json ratios = nlohmann::json::object();
  if (by_mode.count("samples")) {
    const double s = by_mode["samples"]["avg_mbps"].get<double>();
    for (const char* other : {"foveated-h264", "medium-h264"})
      if (by_mode.count(other)) ratios[std::string("samples_bits_over_") + other] = s / by_mode[other]["avg_mbps"].get<double>();
    // Latency, both sides pooled over the same rounds of this run: the p95s' and p50s' ratios,
    // and the p95s' difference round by round.
    const auto& sl = by_mode["samples"]["latency_ms"];
    const auto& sr = by_mode["samples"]["rounds"];
    for (const char* other : {"foveated-h264", "medium-h264"}) {
      if (!by_mode.count(other)) continue;
      const auto& ol = by_mode[other]["latency_ms"];
      const auto& orr = by_mode[other]["rounds"];
      ratios[std::string("samples_latency_p95_over_") + other] =
          sl["p95"].get<double>() / ol["p95"].get<double>();
      ratios[std::string("samples_latency_p50_over_") + other] =
          sl["p50"].get<double>() / ol["p50"].get<double>();
      nlohmann::json diffs = nlohmann::json::array();
      for (std::size_t r = 0; r < std::min(sr.size(), orr.size()); ++r)
        diffs.push_back(sr[r]["p95"].get<double>() - orr[r]["p95"].get<double>());
      ratios[std::string("samples_minus_") + other + "_latency_p95_ms_by_round"] = diffs;
    }
  }
  nlohmann::json coders = nlohmann::json::array();
  if (!cfg.no_coders) {
    log::info("remote bench: coder table");
    coders = coder_table(sh, dense);
  }
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  nlohmann::json doc{{"benchmark", "remote"},
                     {"machine", to_json(describe_machine())},
                     {"load_average_before", load_before},
                     {"load_average_after", load_average()},
                     {"device", server_ctx.info().name},
                     {"wall_seconds", wall_s},
                     {"config",
                      {{"volume", volume_spec},
                       {"tf", cfg.tf},
                       {"gaze", cfg.gaze_file.empty() ? "simulator" : cfg.gaze_file},
                       {"width", cfg.width},
                       {"height", cfg.height},
                       {"frames", cfg.frames},
                       {"quality_every", cfg.quality_every},
                       {"fps_for_bitrate", cfg.fps},
                       {"orbit_deg_per_frame", cfg.orbit_deg_per_frame},
                       {"medium_qp", cfg.medium_qp},
                       {"foveal_qp",
                        {{"best_qp", wall_fovea().best_qp},
                         {"worst_qp", wall_fovea().worst_qp},
                         {"region_half_size_deg", cfg.region_deg}}},
                       {"diagonal_in", cfg.diagonal_in},
                       {"display_px_per_deg", mask.view.display.pixels_per_degree()},
                       {"deadline_ms", cfg.deadline_ms},
                       {"rate_mbps", cfg.rate_mbps},
                       {"losses", cfg.losses},
                       {"mask", mask_file.filename().string()},
                       {"mask_rays", mask.ray_count()},
                       {"mask_hash", gc::hash_hex(mask_hash)},
                       {"samples_coder", cfg.samples_coder},
                       {"warm_up", cfg.warm_up},
                       {"rounds", n_rounds},
                       {"lead_in", cfg.lead_in},
                       {"mode_order_by_round", orders},
                       {"seed", cfg.seed}}},
                     {"modes", modes},
                     {"ratios", ratios},
                     {"coders", coders}};
  if (auto s = write_json_atomic(cfg.json_path, doc); !s) throw ErrorException(s.error());
  for (const auto& row : modes) {
    std::printf("%-14s %7.2f Mb/s (max %7.2f)  latency p50 %6.1f p95 %6.1f ms  server %6.1f client %6.1f ms  fovea %5.2f dB  "
                "periphery SSIM %.3f  shown 1%% %.3f 5%% %.3f\n",
                row["mode"].get<std::string>().c_str(), row["avg_mbps"].get<double>(), row["max_mbps"].get<double>(),
                row["latency_ms"]["p50"].get<double>(), row["latency_ms"]["p95"].get<double>(),
                row["server_ms_median"].get<double>(), row["client_ms_median"].get<double>(),
                row["foveal_psnr_content_db"].is_number() ? row["foveal_psnr_content_db"].get<double>() : NAN,
                row["peripheral_ssim"].is_number() ? row["peripheral_ssim"].get<double>() : NAN,
                row.value("shown_fraction_loss_1", NAN), row.value("shown_fraction_loss_5", NAN));
  }
  std::printf("wrote %s (%.0f s)\n", cfg.json_path.c_str(), wall_s);
  return 0;
}

}  // namespace

Body add_remote(CLI::App& app) {
  auto cfg = std::make_shared<RemoteConfig>();
  auto* cmd = app.add_subcommand("remote",
                                 "remote eye-tracked session: foveated samples over the wire vs. foveated and medium H.264 "
                                 "(real UDP on loopback, lockstep, 0/1/5% loss)");
  cmd->add_option("--volume", cfg->volume, "volume file or synthetic:<kind>[:<size>] (default synthetic:mandelbulb:256)");
  cmd->add_option("--tf", cfg->tf, "transfer function preset or file")->capture_default_str();
  cmd->add_option("--gaze", cfg->gaze_file, "gaze recording (default: the viewing simulator)");
  cmd->add_option("--frames", cfg->frames,
                  "frames per run (each mode: --rounds clean runs, each after its --lead-in, then one per "
                  "--losses rate)")
      ->capture_default_str()
      ->check(CLI::Range(2, 100000));
  cmd->add_option("--width", cfg->width, "viewport width")->capture_default_str()->check(CLI::Range(32, 4096));
  cmd->add_option("--height", cfg->height, "viewport height")->capture_default_str()->check(CLI::Range(32, 4096));
  cmd->add_option("--quality-every", cfg->quality_every, "dense reference and quality on every k-th frame (0: none)")
      ->capture_default_str()->check(CLI::Range(0, 100000));
  cmd->add_option("--modes", cfg->modes, "samples, foveated-h264, medium-h264")->delimiter(',');
  cmd->add_option("--losses", cfg->losses, "loss rates of the loss runs")->delimiter(',')->capture_default_str();
  cmd->add_option("--medium-qp", cfg->medium_qp, "medium-h264's QP")->capture_default_str()->check(CLI::Range(0, 51));
  cmd->add_option("--region-deg", cfg->region_deg, "foveated-h264: half-size of the foveal QP region around the gaze")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--deadline-ms", cfg->deadline_ms, "client: after a frame's first datagram, show what arrived")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--rate-mbps", cfg->rate_mbps, "server pacing")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--fps", cfg->fps, "nominal frame rate for bits per second")->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--orbit-deg-per-frame", cfg->orbit_deg_per_frame, "camera orbit per frame")->capture_default_str();
  cmd->add_option("--samples-coder", cfg->samples_coder,
                  "samples mode's wire coder: x264-levels (level-packed picture as H.264, the session's defaults) | zstd-delta (lossless)")
      ->capture_default_str()->check(CLI::IsMember({"x264-levels", "zstd-delta"}));
  cmd->add_flag("--no-coders", cfg->no_coders, "skip the coder table (raw / zstd-delta / x264-packed)");
  cmd->add_option("--warm-up", cfg->warm_up,
                  "frames each end's GPU work runs before the first gaze, in every mode (pipelines compile on first dispatch; 0: none)")
      ->capture_default_str()->check(CLI::Range(0, 100));
  cmd->add_option(
         "--rounds", cfg->rounds,
         "clean runs per mode, round r in the mode order rotated by r; latency, bits and quality pool them "
         "(0: one round per mode, so each leads one)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  cmd->add_option("--lead-in", cfg->lead_in,
                  "frames of an untimed session of the same mode right before each timed clean run (0: none)")
      ->capture_default_str()
      ->check(CLI::Range(0, 100000));
  cmd->add_option("--slots", cfg->slots,
                  "coder table: x264 rows, ';'-separated, each 'hold=DEG,qp=Q,worst=Q,region=DEG,chroma=DQ,preset=P,"
                  "order=slots|cast|levels,mbs=z|raster,fill=0|1,bias=B,lq=DQ,maxlevel=L' (any subset; defaults 0, 29, 51, 10, 6, "
                  "ultrafast, slots, z, 1, 0, 0, 4; bias, lq, maxlevel: levels only)")
      ->delimiter(';')->capture_default_str();
  cmd->add_option("--seed", cfg->seed, "simulator and mask seed")->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device: auto | gpu | cpu | <index> | <name>")->capture_default_str();
  cmd->add_option("--mask-cache", cfg->mask_cache, "sampling mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  cmd->add_option("--diagonal-in", cfg->diagonal_in,
                  "a display of --width x --height pixels with this diagonal at 60 cm (0: the stippler's default display; "
                  "small test sizes need a small display for a foveated mask)")->check(CLI::NonNegativeNumber);
  cmd->add_option("--json", cfg->json_path, "report")->capture_default_str();
  return [cfg]() { return run(*cfg); };
}

}  // namespace gazecast::bench
