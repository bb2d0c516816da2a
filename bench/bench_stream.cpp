// gazecast-bench stream: replays a wall session (a detailed synthetic scene with camera motion, or
// a rendered volume sequence: the renderer's raycast of a volume under an orbiting camera; and
// gaze_sim's head-tracked users walking in front of the wall) through every encoding mode and reports
// throughput, bits per frame, encode time per node and quality in the foveal regions and the
// periphery. Also times one 1920x1080 region on its own (the 60 fps target).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/layout.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/encoder/wall_encoder.hpp"
#include "gazecast/foveation/wall.hpp"
#include "gazecast/gaze_sim/simulate.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::bench {
namespace {

namespace fs = std::filesystem;
using namespace gazecast::encoder;

struct StreamConfig {
  std::string wall = "default";  // default | thesis | path to a layout JSON
  int frames = 120;
  int fps = 60;
  int users = 2;
  std::uint32_t seed = 1;
  std::vector<std::string> modes = {"low", "medium", "high", "foveated", "foveated-acuity", "budgeted"};
  std::string scenario = "walk";       // walk | walk-away | still | two-users
  // The thesis rows' regions: clipped (foveation::foveal_region, the bounding box of the view
  // pyramid clipped to the wall; the default so far) or gaze (foveation::gaze_centred_region:
  // centred on the gaze point, as thesis 6.2.1 describes it).
  std::string thesis_region = "clipped";
  // foveated-acuity (docs/benchmarks/stream.md): Geisler-Perry's eccentric threshold, and a
  // floor of the thesis map's best QP within the 2.5 deg where the viewer foveal PSNR is measured
  // (without it a far viewer's fovea gets coarse QPs: perceptually fine, 5 dB below the thesis
  // core in per-pixel PSNR).
  std::string acuity_threshold = "eccentric";  // foveal | eccentric (AcuityQpParams::Threshold)
  double acuity_floor_deg = 2.5;               // AcuityQpParams::floor_deg / floor_qp
  int acuity_floor_qp = 29;
  std::string regions;                 // thesis | acuity: only that foveated row (default: both)
  bool refine = false;                 // progressive refinement of still pictures (foveated rows)
  int refine_qp = 31;
  int refine_step = 4;
  bool no_prefilter = false;           // foveated-acuity without the foveation prefilter
  double prefilter_offset = PrefilterParams{}.level_offset;  // PrefilterParams::level_offset
  int prefilter_max_level = PrefilterParams{}.max_level;     // PrefilterParams::max_level
  double still_at_s = 0.5;             // still: the camera stops here ...
  double still_for_s = 5.0;            // ... for this long
  int content_scale = 1;               // volume: rendered at 1/k of the wall's size, upsampled
  double cap_mbps = 0;           // 0: 30 Mb/s per wall megapixel
  std::string preset = "ultrafast";
  // on | off: CABAC or CAVLC slices (EncoderConfig::entropy); the default is what the encoder's
  // default config does, so the bench streams what the server streams.
  std::string cabac = uses_cabac(EncoderConfig{}) ? "on" : "off";
  std::string x264_params;         // EncoderConfig::x264_params of every encoder
  std::string acuity_x264_params;  // and after them, of the foveated-acuity rows' encoders only
  int threads = 1;               // per node encoder
  int slice_max_size = 1200;
  int quality_every = 1;         // decode + compare every k-th frame
  int speed_frames = 120;        // 1920x1080 timing; 0 skips it
  int speed_threads = 0;
  double pan_px_per_s = 240;
  std::string content = "synthetic";  // synthetic | volume
  std::string content_volume = renderer::kDefaultVolume;  // volume file or synthetic:<kind>[:<size>]
  std::string content_tf = "default";  // transfer function preset or file
  int volume_frames = 12;              // distinct rendered frames (played forwards and backwards)
  double orbit_deg_per_s = 30;         // camera orbit speed of the volume sequence
  double zoom = 2.0;                   // camera distance = frame_box's / zoom (1: the whole box in view)
  std::string vk_device = "auto";      // Vulkan device: auto | gpu | cpu | <index> | <name substring>
  foveation::QpMapParams fovea = SessionConfig{}.fovea;
  std::string json_path = "stream.json";
  std::string csv_path;          // default: beside the JSON
  std::string plot_path;         // default: beside the JSON
  std::string dump_dir;          // optional: DIR/<mode>/node<k>.264
};

// The users: gaze_sim's head-tracked wall users (one place for simulated users), sampled once per
// frame. Each sample carries the head (wall frame, metres) and the wall pixel looked at; a look
// off the wall is kept (its region is clipped to the wall, or empty).
std::vector<gaze::GazeStream> simulate_users(const WallLayout& layout, int users, std::uint32_t seed, int fps,
                                             int frames) {
  gaze::WallUsersParams p;
  p.wall = {layout.width_m, layout.height_m, layout.width_px, layout.height_px};
  p.users = users;
  p.seed = seed;
  p.rate_hz = fps;
  return gaze::simulate_wall_users(p, (frames + 1.0) / fps);
}


// What the encoder and the measurement see of the viewers in one frame.
struct FrameViewers {
  Gaze gaze;  // regions (thesis) and viewers (acuity)
};

foveation::Vec3 wall_point(const foveation::Wall& wall, double x_px, double y_px) {
  return {x_px / wall.pixels_per_metre_x(), wall.height_m - y_px / wall.pixels_per_metre_y(), 0};
}

// walk / two-users / still: gaze_sim's users. walk-away: one viewer in front of the wall's
// centre, eye 1.7 m high, looking at the centre, walking from 1 m to 6 m and back over the run.
FrameViewers viewers_at(const StreamConfig& cfg, const std::vector<gaze::GazeStream>& users, const foveation::Wall& wall,
                        int frame) {
  FrameViewers out;
  auto add = [&](foveation::Vec3 head, foveation::Vec3 look) {
    out.gaze.viewers.push_back({head, look});
    foveation::PixelRect r = cfg.thesis_region == "gaze" ? foveation::gaze_centred_region(wall, head, look)
                                                         : foveation::foveal_region(wall, head, look);
    if (!r.empty()) out.gaze.regions.push_back(r);
  };
  if (cfg.scenario == "walk-away") {
    const double phase = cfg.frames > 1 ? static_cast<double>(frame) / (cfg.frames - 1) : 0.0;
    const double along = phase < 0.5 ? 2 * phase : 2 - 2 * phase;
    add({0.5 * wall.width_m, 1.7, 1.0 + 5.0 * along}, {0.5 * wall.width_m, 0.5 * wall.height_m, 0});
    return out;
  }
  for (const auto& user : users) {
    if (user.samples.empty()) continue;
    const auto& s = user.samples[std::min(user.samples.size() - 1, static_cast<std::size_t>(frame))];
    if (!s.head) continue;
    add({s.head->x_m, s.head->y_m, s.head->z_m}, wall_point(wall, s.x_px, s.y_px));
  }
  return out;
}

// The pixels of node `n` within `radius_deg` of the viewer's gaze direction, as seen from the
// viewer's eye (an ellipse-like patch on the wall for an oblique view), and with content in the
// source (luma > 0: the volume's black background is exact at any QP).
quality::PixelMask gaze_disc(const foveation::Wall& wall, const NodeRegion& n, const foveation::Viewer& v,
                             const quality::LumaPlane& source, double radius_deg) {
  quality::PixelMask m(n.width, n.height);
  const foveation::Vec3 g = v.gaze - v.eye;
  const double gl = foveation::length(g);
  if (!(v.eye.z > 0) || !(gl > 0)) return m;
  const double cos_r = std::cos(foveation::deg_to_rad(radius_deg));
  // Bounding box: the disc's radius on the wall, stretched by the obliquity, with a margin.
  const double cos_t = std::max(0.1, v.eye.z / gl);
  const double reach_m = 2.0 * gl * std::tan(foveation::deg_to_rad(radius_deg)) / (cos_t * cos_t);
  const double gx = v.gaze.x * wall.pixels_per_metre_x() - n.x, gy = (wall.height_m - v.gaze.y) * wall.pixels_per_metre_y() - n.y;
  const int x0 = std::max(0, static_cast<int>(gx - reach_m * wall.pixels_per_metre_x()) - 1);
  const int x1 = std::min(n.width, static_cast<int>(gx + reach_m * wall.pixels_per_metre_x()) + 2);
  const int y0 = std::max(0, static_cast<int>(gy - reach_m * wall.pixels_per_metre_y()) - 1);
  const int y1 = std::min(n.height, static_cast<int>(gy + reach_m * wall.pixels_per_metre_y()) + 2);
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      const foveation::Vec3 d = wall_point(wall, n.x + x + 0.5, n.y + y + 0.5) - v.eye;
      if (foveation::dot(d, g) >= cos_r * gl * foveation::length(d) && source.at(x, y) > 0) m.set(x, y);
    }
  }
  return m;
}

// Foveation-weighted SSIM of one viewer, sums over windows: each SSIM window weighted by the
// share of its pixels the viewer resolves there, min(1, (pixel angle / MAR(e))^2) with the linear
// MAR model (foveation::sampling_density, linear_mar), seen from the viewer's eye.
struct Fwqi {
  double weighted = 0, weights = 0;
  double value() const { return weights > 0 ? weighted / weights : std::nan(""); }
};
void add_fwqi(const foveation::Wall& wall, const NodeRegion& n, const foveation::Viewer& v,
              const std::vector<quality::SsimWindow>& windows, Fwqi& f) {
  foveation::AcuityParams a;
  a.model = foveation::AcuityModel::linear_mar;
  a.density_floor = 0;
  const double pitch = std::max(1.0 / wall.pixels_per_metre_x(), 1.0 / wall.pixels_per_metre_y());
  const foveation::Vec3 g = v.gaze - v.eye;
  if (!(v.eye.z > 0)) return;
  for (const auto& w : windows) {
    const foveation::Vec3 d = wall_point(wall, n.x + w.x0 + 4, n.y + w.y0 + 4) - v.eye;
    const double e = foveation::angle_between_deg(d, g);
    const double pixel_deg = foveation::rad_to_deg(pitch / foveation::length(d));
    const double weight = foveation::sampling_density(a, e, pixel_deg);
    f.weighted += weight * w.ssim;
    f.weights += weight;
  }
}

// A rendered volume sequence: the renderer's dense raycast of the whole wall frame (RGBA8
// readback) under a camera orbiting the volume. Rendering costs far more than encoding on a CPU
// Vulkan device, so `count` distinct frames are rendered once, at consecutive orbit steps of
// orbit_deg_per_s / fps, and played forwards and backwards (0, 1, .., n-1, n-2, .., 1, 0, ..):
// every encoded frame differs from the previous one by one camera step, as at 60 rendered fps.
struct VolumeSequence {
  std::vector<ImageRGBA8> frames;
  nlohmann::json info;

  static VolumeSequence render(const StreamConfig& cfg, int wall_width, int wall_height) {
    VolumeSequence seq;
    // --content-scale k: rendered at 1/k of the wall and upsampled (nearest), to keep a thesis
    // wall's frames affordable on a CPU Vulkan device.
    const int k_scale = std::max(1, cfg.content_scale);
    const int width = std::max(16, wall_width / k_scale), height = std::max(16, wall_height / k_scale);
    const int count = std::max(1, std::min(cfg.volume_frames, cfg.frames));
    renderer::ContextOptions co;
    co.device = cfg.vk_device;
    auto ctx = renderer::VulkanContext::create(co).value();
    auto vol = renderer::load_volume(cfg.content_volume).value();
    auto tf = renderer::transfer_function_from_spec(cfg.content_tf).value();
    const auto dims = vol.dims;
    const auto half = vol.half_extent();
    const std::string vol_name = vol.name;
    auto rnd = renderer::Renderer::create(ctx, vol, tf).value();
    const float aspect = static_cast<float>(width) / static_cast<float>(height);
    const float step_deg = static_cast<float>(cfg.orbit_deg_per_s / cfg.fps);
    renderer::RenderOptions ro;
    ro.readback = true;
    std::vector<double> ms;
    for (int k = 0; k < count; ++k) {
      renderer::Camera cam = renderer::frame_box(half, aspect, 30.0f + step_deg * static_cast<float>(k), 20.0f);
      cam.distance /= static_cast<float>(cfg.zoom);
      auto t0 = std::chrono::steady_clock::now();
      renderer::Frame f = rnd.render(cam, width, height, ro).value();
      ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      seq.frames.push_back(upsample(f.image, wall_width, wall_height));
      log::info("stream: rendered volume frame ", k + 1, "/", count, " in ", ms.back(), " ms");
    }
    seq.info = {{"kind", "volume"},
                {"description", "rendered volume sequence: gazecast::renderer dense raycast (early termination, "
                                "empty-space skipping, Phong shading, black background) of the whole wall frame "
                                "under a camera orbiting the volume (frame_box's distance / zoom, elevation 20 deg, "
                                "azimuth from 30 deg at " + std::to_string(cfg.orbit_deg_per_s) + " deg/s); " + std::to_string(count) +
                                " distinct frames rendered once and played forwards and backwards, so consecutive "
                                "frames always differ by one camera step"},
                {"volume", cfg.content_volume},
                {"volume_name", vol_name},
                {"dims", {dims[0], dims[1], dims[2]}},
                {"transfer_function", cfg.content_tf},
                {"vulkan_device", ctx.info().name},
                {"distinct_frames", count},
                {"orbit_deg_per_s", cfg.orbit_deg_per_s},
                {"zoom", cfg.zoom},
                {"render_size", {width, height}},
                {"content_scale", k_scale},
                {"render_ms", to_json(summarize(ms))}};
    return seq;
  }
  static ImageRGBA8 upsample(ImageRGBA8& img, int w, int h) {
    if (img.width == w && img.height == h) return std::move(img);
    ImageRGBA8 out(w, h);
    for (int y = 0; y < h; ++y) {
      const int sy = std::min(img.height - 1, static_cast<int>(static_cast<long>(y) * img.height / h));
      for (int x = 0; x < w; ++x) {
        const int sx = std::min(img.width - 1, static_cast<int>(static_cast<long>(x) * img.width / w));
        std::memcpy(&out.pixels[(static_cast<std::size_t>(y) * w + x) * 4],
                    &img.pixels[(static_cast<std::size_t>(sy) * img.width + sx) * 4], 4);
      }
    }
    return out;
  }
  // Session frame i: ping-pong over the rendered frames.
  const ImageRGBA8& at(int i) const {
    const int n = static_cast<int>(frames.size());
    if (n == 1) return frames[0];
    const int period = 2 * (n - 1);
    const int k = i % period;
    return frames[static_cast<std::size_t>(k < n ? k : period - k)];
  }
};

// The central part of a foveal region where the fovea proper looks: a tenth of the 50 x 50 deg
// region's half-size, i.e. the central 5 x 5 deg, whatever the QP map's parameters are.
constexpr double kFoveaFraction = 0.1;
// Where a viewer looks: the pixels within this angle of the gaze point, seen from the eye.
constexpr double kViewerFoveaDeg = 2.5;
foveation::PixelRect core_of(const foveation::PixelRect& r, double core) {
  double hw = 0.5 * (r.x1 - r.x0) * core, hh = 0.5 * (r.y1 - r.y0) * core;
  return {r.centre_x() - hw, r.centre_y() - hh, r.centre_x() + hw, r.centre_y() + hh};
}

quality::PixelMask rect_mask(int w, int h, const std::vector<foveation::PixelRect>& rects) {
  quality::PixelMask m(w, h);
  for (const auto& r : rects)
    if (!r.empty()) m.add_rect(r.x0, r.y0, r.x1, r.y1);
  return m;
}

struct ModeRun {
  std::string name;  // to_string(mode), "foveated-acuity" or "foveated-acuity-unfiltered"
  Mode mode;
  std::optional<WallEncoder> encoder;
  std::vector<H264Decoder> decoders;
  std::vector<AtomicFileWriter> dumps;
  std::vector<double> frame_bits;
  std::vector<double> node_encode_ms;
  std::vector<double> node_prefilter_ms;
  std::vector<double> node_decode_ms;
  std::vector<double> plan_ms;
  quality::QualitySum fovea, core, region, periphery;
  std::vector<double> viewer_psnr;  // one per viewer and measured frame (content in the disc)
  std::vector<double> viewer_fwqi;  // one per viewer and measured frame
  std::vector<double> wall_psnr;    // still scenario: whole-wall PSNR of every frame
  std::map<int, long> tile_qp_count;
  std::vector<int> fovea_best;
};

double window_max_mbps(const std::vector<double>& bits, int fps, int* windows) {
  const int n = static_cast<int>(bits.size());
  if (n == 0) return 0;
  if (n < fps) {  // shorter than a second: the one partial window, scaled to a second
    *windows = 0;
    double sum = 0;
    for (double b : bits) sum += b;
    return sum / n * fps / 1e6;
  }
  double sum = 0, best = 0;
  *windows = 0;
  for (int i = 0; i < n; ++i) {
    sum += bits[i];
    if (i >= fps) sum -= bits[i - fps];
    if (i >= fps - 1) {
      best = std::max(best, sum);
      ++*windows;
    }
  }
  return best / 1e6;
}

nlohmann::json quality_json(const quality::QualitySum& e) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  return {{"psnr_db", num(e.psnr_db())}, {"ssim", num(e.ssim())}, {"pixels", e.pixels}};
}

Entropy entropy_of(const StreamConfig& cfg) { return cfg.cabac == "on" ? Entropy::cabac : Entropy::cavlc; }

nlohmann::json speed_test(const StreamConfig& cfg) {
  const int w = 1920, h = 1080, frames = cfg.speed_frames;
  SyntheticScene scene(2048, cfg.seed + 11);
  std::vector<ImageRGBA8> pics(std::min(frames, 30));
  for (std::size_t i = 0; i < pics.size(); ++i) scene.render(static_cast<int>(i), cfg.fps, w, h, pics[i], cfg.pan_px_per_s);
  nlohmann::json out = nlohmann::json::array();
  // foveated-acuity: the thesis wall's pixel pitch (a 1.07 m x 0.60 m part of it), one viewer
  // 2 m in front looking at its centre: acuity QP map and foveation prefilter, as in the stream.
  const foveation::Wall part{.width_px = w, .height_px = h, .width_m = w * 6.0 / 10800, .height_m = h * 2.25 / 4096};
  const std::vector<foveation::Viewer> viewer{{{part.width_m / 2, part.height_m / 2, 2.0}, {part.width_m / 2, part.height_m / 2, 0}}};
  foveation::AcuityQpParams aq;
  aq.threshold = foveation::AcuityQpParams::Threshold::eccentric;
  aq.floor_deg = cfg.acuity_floor_deg;
  aq.floor_qp = cfg.acuity_floor_qp;
  PrefilterParams pp;
  pp.level_offset = cfg.prefilter_offset;
  pp.max_level = cfg.prefilter_max_level;
  const BlurMap blur = blur_map(foveation::acuity_detail_map(part, 0, 0, w, h, viewer, aq.acuity, pp.fovea_deg), pp);
  const foveation::QpMap acuity_map = foveation::acuity_qp_map(part, 0, 0, w, h, viewer, aq);
  for (const char* what : {"foveated", "medium", "foveated-acuity"}) {
    EncoderConfig ec;
    ec.width = w;
    ec.height = h;
    ec.fps = cfg.fps;
    ec.preset = cfg.preset;
    ec.entropy = entropy_of(cfg);
    ec.x264_params = cfg.x264_params;
    if (std::string(what) == "foveated-acuity" && !cfg.acuity_x264_params.empty())
      ec.x264_params += (ec.x264_params.empty() ? "" : ":") + cfg.acuity_x264_params;
    ec.threads = cfg.speed_threads;
    ec.slice_max_size = cfg.slice_max_size;
    const bool acuity = std::string(what) == "foveated-acuity";
    const bool foveated = acuity || std::string(what) == "foveated";
    ec.base_qp = foveated ? 51 : 31;
    auto enc = H264Encoder::create(ec).value();
    foveation::QpMap map = foveation::qp_map(w, h, {{480, 140, 1440, 940}}, {});
    std::vector<double> ms, pre_ms;
    std::vector<std::vector<std::uint8_t>> stream;
    double bits = 0;
    auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i) {
      auto f = enc.encode(RgbaView::of(pics[static_cast<std::size_t>(i) % pics.size()]),
                          acuity ? &acuity_map : foveated ? &map : nullptr, acuity ? &blur : nullptr).value();
      ms.push_back(f.encode_ms);
      pre_ms.push_back(f.prefilter_ms);
      bits += static_cast<double>(f.bits());
      stream.push_back(std::move(f.data));
    }
    double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Distribution d = summarize(ms);
    // The same stream decoded afterwards, as a wall node does (one thread, no QP export): the
    // entropy coding moves the decoder's cost as well as the encoder's.
    auto dec = H264Decoder::create(DecoderOptions{.export_qp = false}).value();
    std::vector<double> dec_ms;
    for (const auto& au : stream) {
      auto d0 = std::chrono::steady_clock::now();
      auto got = dec.decode(au.data(), au.size()).value();
      dec_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - d0).count());
      if (got.size() != 1) throw ErrorException(Error{"speed: decoder returned " + std::to_string(got.size()) + " pictures for one frame"});
    }
    out.push_back({{"mode", what}, {"width", w}, {"height", h}, {"frames", frames}, {"preset", cfg.preset},
                   {"threads", cfg.speed_threads}, {"fps", frames / total_s}, {"encode_ms", to_json(d)},
                   {"avg_mbps_at_fps", bits / frames * cfg.fps / 1e6}, {"prefilter_ms", to_json(summarize(pre_ms))},
                   {"cabac", cfg.cabac == "on"}, {"decode_ms", to_json(summarize(dec_ms))},
                   {"note", "RGBA->YUV conversion included; frames pre-rendered (rendering not timed)"}});
    log::info("speed 1920x1080 ", what, ": ", frames / total_s, " fps, median ", d.median, " ms/frame, decode median ",
              summarize(dec_ms).median, " ms");
  }
  return out;
}

void write_plot(const StreamConfig& cfg, const std::string& csv, const std::string& png,
                const std::vector<std::string>& modes, double cap) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size 1200,700 noenhanced\n"
     << "set output '" << png << "'\n"
     << "set datafile separator ','\n"
     << "set title 'gazecast-bench stream: throughput of all nodes, " << cfg.fps << " fps, " << cfg.wall << " wall'\n"
     << "set xlabel 'time (s)'\nset ylabel 'Mb sent in the last second (= Mb/s from t = 1 s)'\nset logscale y\nset grid\nset key outside right\n"
     << "plot ";
  for (std::size_t i = 0; i < modes.size(); ++i) {
    gp << "'" << csv << "' using 2:(strcol(3) eq '" << modes[i] << "' ? $6 : NaN) with lines lw 2 title '" << modes[i] << "', ";
  }
  if (cap > 0) gp << cap << " with lines dt 2 lc rgb 'black' title 'budget cap'";
  gp << "\n";
  std::string script = png + ".gp";
  auto st = write_text_atomic(script, gp.str());
  if (!st) {
    log::warn("plot: ", st.error().message);
    return;
  }
  std::string cmd = "gnuplot '" + script + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    log::warn("plot: gnuplot failed or is not installed (Debian package gnuplot-nox); script left at ", script);
  }
}

int run(const StreamConfig& cfg) {
  const std::string load_at_start = load_average();
  WallLayout layout;
  std::string wall_note;
  if (cfg.wall == "default") {
    layout = WallLayout::grid(1920, 720, 6.0, 2.25, 3, 1);
    wall_note = "default wall, small enough for this machine: the thesis wall's physical size (6 m x 2.25 m) at "
                "1920x720 pixels over 3 nodes of 640x720 (the thesis wall: --wall thesis, 10800x4096 over 9 nodes)";
  } else if (cfg.wall == "thesis") {
    layout = WallLayout::thesis();
    wall_note = "thesis wall: 10800x4096 pixels over 9 nodes of 1200x4096, 6 m x 2.25 m";
  } else {
    layout = load_layout(cfg.wall).value();
    wall_note = "layout from " + cfg.wall;
  }
  const foveation::Wall wall = layout.wall();
  const double mpix = static_cast<double>(layout.width_px) * layout.height_px / 1e6;
  const double cap = cfg.cap_mbps > 0 ? cfg.cap_mbps : 30.0 * mpix;
  if (cfg.content != "synthetic" && cfg.content != "volume")
    throw ErrorException(Error{"unknown content '" + cfg.content + "' (synthetic|volume)"});
  log::info("stream: ", cfg.content, " content, ", wall_note, "; ", cfg.frames, " frames at ", cfg.fps, " fps, ", cfg.users, " users");

  for (const char* sc : {"walk", "walk-away", "still", "two-users"})
    if (cfg.scenario == sc) goto scenario_ok;
  throw ErrorException(Error{"unknown scenario '" + cfg.scenario + "' (walk|walk-away|still|two-users)"});
scenario_ok:
  const int users_n = cfg.scenario == "two-users" ? 2 : cfg.users;
  std::vector<ModeRun> runs;
  for (const std::string& name : cfg.modes) {
    ModeRun r;
    r.name = name;
    const bool unfiltered = name == "foveated-acuity-unfiltered";
    const bool acuity = name == "foveated-acuity" || unfiltered;
    if (!acuity && !parse_mode(name, r.mode))
      throw ErrorException(Error{"unknown mode '" + name +
                                 "' (low|medium|high|foveated|foveated-acuity|foveated-acuity-unfiltered|budgeted)"});
    if (acuity) r.mode = Mode::foveated;
    if (!cfg.regions.empty() && r.mode == Mode::foveated && (acuity ? cfg.regions != "acuity" : cfg.regions != "thesis")) continue;
    SessionConfig s;
    s.mode = r.mode;
    s.regions = acuity ? Regions::acuity : Regions::thesis;
    s.acuity.threshold = cfg.acuity_threshold == "eccentric" ? foveation::AcuityQpParams::Threshold::eccentric
                                                             : foveation::AcuityQpParams::Threshold::foveal;
    s.acuity.floor_deg = cfg.acuity_floor_deg;
    s.acuity.floor_qp = cfg.acuity_floor_qp;
    s.prefilter.enabled = !unfiltered && !cfg.no_prefilter;
    s.prefilter.level_offset = cfg.prefilter_offset;
    s.prefilter.max_level = cfg.prefilter_max_level;
    s.refine = {.enabled = cfg.refine && r.mode == Mode::foveated, .target_qp = cfg.refine_qp, .step = cfg.refine_step};
    s.fps = cfg.fps;
    s.budget.cap_mbps = cap;
    s.fovea = cfg.fovea;
    s.encoder.preset = cfg.preset;
    s.encoder.entropy = entropy_of(cfg);
    s.encoder.x264_params = cfg.x264_params;
    if (s.regions == Regions::acuity && !cfg.acuity_x264_params.empty())
      s.encoder.x264_params += (s.encoder.x264_params.empty() ? "" : ":") + cfg.acuity_x264_params;
    s.encoder.threads = cfg.threads;
    s.encoder.slice_max_size = cfg.slice_max_size;
    r.encoder.emplace(WallEncoder::create(layout, s).value());
    for (std::size_t k = 0; k < layout.nodes.size(); ++k) {
      r.decoders.push_back(H264Decoder::create().value());
      if (!cfg.dump_dir.empty()) {
        fs::path p = fs::path(cfg.dump_dir) / name / ("node" + std::to_string(k) + ".264");
        r.dumps.push_back(AtomicFileWriter::open(p).value());
      }
    }
    runs.push_back(std::move(r));
  }
  const foveation::QpMapParams fovea = runs.empty() ? foveation::QpMapParams{} : runs[0].encoder->config().fovea;
  if (runs.empty()) throw ErrorException(Error{"no mode left to run (--modes and --regions exclude each other)"});
  // still: the camera stops at still_at_s for still_for_s; content frame of session frame i.
  const int still_from = cfg.scenario == "still" ? static_cast<int>(std::lround(cfg.still_at_s * cfg.fps)) : cfg.frames;
  const int still_frames = static_cast<int>(std::lround(cfg.still_for_s * cfg.fps));
  auto content_index = [&](int i) {
    if (i < still_from) return i;
    if (i < still_from + still_frames) return still_from;
    return i - still_frames;
  };

  const bool volume_content = cfg.content == "volume";
  std::optional<VolumeSequence> volume;
  if (volume_content) volume.emplace(VolumeSequence::render(cfg, layout.width_px, layout.height_px));
  SyntheticScene scene(2048, cfg.seed);
  const std::vector<gaze::GazeStream> users = simulate_users(layout, users_n, cfg.seed, cfg.fps, cfg.frames);
  ImageRGBA8 synthetic_frame;
  // Rows grouped by mode (gnuplot draws each mode's rows as one unbroken line).
  std::vector<std::ostringstream> csv_rows(runs.size());
  std::vector<std::vector<double>> window_sum(runs.size());
  std::vector<double> region_area_fraction;
  for (int i = 0; i < cfg.frames; ++i) {
    const double t = static_cast<double>(i) / cfg.fps;
    const int ci = content_index(i);
    if (!volume_content && (i == 0 || ci != content_index(i - 1)))
      scene.render(ci, cfg.fps, layout.width_px, layout.height_px, synthetic_frame, cfg.pan_px_per_s);
    const ImageRGBA8& frame = volume_content ? volume->at(ci) : synthetic_frame;
    const FrameViewers fv = viewers_at(cfg, users, wall, i);
    const std::vector<foveation::PixelRect>& regions = fv.gaze.regions;
    double area = 0;
    for (const auto& r : regions)  // the part on the wall (gaze-centred regions are not clipped)
      area += std::max(0.0, std::min<double>(r.x1, layout.width_px) - std::max(0.0, r.x0)) *
              std::max(0.0, std::min<double>(r.y1, layout.height_px) - std::max(0.0, r.y0));
    region_area_fraction.push_back(area / (static_cast<double>(layout.width_px) * layout.height_px));
    const bool measure = i % std::max(1, cfg.quality_every) == 0;
    const bool measure_wall = cfg.scenario == "still";  // whole-wall PSNR of every frame
    std::vector<std::vector<quality::PixelMask>> discs(layout.nodes.size());  // [node][viewer]
    std::vector<quality::LumaPlane> sources;
    std::vector<std::vector<foveation::PixelRect>> node_regions(layout.nodes.size()), node_cores(layout.nodes.size());
    if (measure || measure_wall) {
      auto views = split_frame(RgbaView::of(frame), layout).value();
      for (std::size_t k = 0; k < views.size(); ++k) {
        sources.push_back(quality::luma_plane(quality::RgbView{views[k].data, views[k].width, views[k].height, views[k].stride, 4}).value());
        for (const auto& r : regions) {
          if (!intersects(layout.nodes[k], r)) continue;
          node_regions[k].push_back(to_node(layout.nodes[k], r));
          node_cores[k].push_back(to_node(layout.nodes[k], core_of(r, kFoveaFraction)));
        }
        if (measure)
          for (const auto& v : fv.gaze.viewers)
            discs[k].push_back(gaze_disc(wall, layout.nodes[k], v, sources.back(), kViewerFoveaDeg));
      }
    }
    for (std::size_t m = 0; m < runs.size(); ++m) {
      ModeRun& r = runs[m];
      WallFrame wf = r.encoder->encode(RgbaView::of(frame), fv.gaze).value();
      r.frame_bits.push_back(static_cast<double>(wf.total_bits));
      if (r.mode == Mode::budgeted) {
        r.plan_ms.push_back(wf.plan_ms);
        for (const auto& node : wf.tile_qps)
          for (int q : node) ++r.tile_qp_count[q];
        r.fovea_best.push_back(wf.fovea_best_qp);
      }
      quality::QualitySum wall_error;
      std::vector<quality::QualitySum> viewer_disc(measure ? fv.gaze.viewers.size() : 0);
      std::vector<Fwqi> viewer_weighted(viewer_disc.size());
      for (std::size_t k = 0; k < wf.nodes.size(); ++k) {
        const EncodedFrame& f = wf.nodes[k];
        r.node_encode_ms.push_back(f.encode_ms);
        r.node_prefilter_ms.push_back(f.prefilter_ms);
        if (!r.dumps.empty()) r.dumps[k].write(f.data).value();
        const auto d0 = std::chrono::steady_clock::now();
        auto pics = r.decoders[k].decode(f.data.data(), f.data.size()).value();
        r.node_decode_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - d0).count());
        if (pics.size() != 1) throw ErrorException(Error{"decoder returned " + std::to_string(pics.size()) + " pictures for one frame"});
        if (!measure && !measure_wall) continue;
        const quality::LumaPlane shown = quality::luma_plane(yuv420_to_rgba(pics[0].picture.view()).value()).value();
        if (measure_wall) wall_error.add(quality::measure_error(shown, sources[k]).value());
        if (measure) {
          quality::PixelMask core = rect_mask(shown.width, shown.height, node_cores[k]);
          quality::PixelMask reg = rect_mask(shown.width, shown.height, node_regions[k]);
          r.core.add(quality::measure(shown, sources[k], &core).value());
          r.region.add(quality::measure(shown, sources[k], &reg).value());
          reg.invert();
          r.periphery.add(quality::measure(shown, sources[k], &reg).value());
          const auto windows = quality::ssim_windows(shown, sources[k]).value();
          for (std::size_t v = 0; v < fv.gaze.viewers.size(); ++v) {
            viewer_disc[v].add(quality::measure(shown, sources[k], &discs[k][v]).value());
            add_fwqi(wall, layout.nodes[k], fv.gaze.viewers[v], windows, viewer_weighted[v]);
          }
        }
      }
      if (measure_wall) r.wall_psnr.push_back(wall_error.psnr_db());
      for (std::size_t v = 0; v < viewer_disc.size(); ++v) {
        r.fovea.add(viewer_disc[v]);
        if (viewer_disc[v].pixels > 0) r.viewer_psnr.push_back(viewer_disc[v].psnr_db());
        if (viewer_weighted[v].weights > 0) r.viewer_fwqi.push_back(viewer_weighted[v].value());
      }
      // Megabits in the last second (the window is partial, and the value a lower bound, before t = 1 s).
      double sum = 0;
      int from = std::max(0, i - cfg.fps + 1);
      for (int j = from; j <= i; ++j) sum += r.frame_bits[static_cast<std::size_t>(j)];
      csv_rows[m] << i << "," << t << "," << r.name << "," << wf.total_bits << ","
          << wf.total_bits * cfg.fps / 1e6 << "," << sum / 1e6 << "\n";
    }
    if ((i + 1) % std::max(1, cfg.frames / 10) == 0) log::info("stream: frame ", i + 1, "/", cfg.frames);
  }
  for (ModeRun& r : runs)
    for (auto& d : r.dumps) d.commit().value();

  nlohmann::json modes = nlohmann::json::array();
  std::map<std::string, nlohmann::json> by_name;
  for (ModeRun& r : runs) {
    int windows = 0;
    double total = 0;
    for (double b : r.frame_bits) total += b;
    double avg = r.frame_bits.empty() ? 0 : total / r.frame_bits.size() * cfg.fps / 1e6;
    double max_w = window_max_mbps(r.frame_bits, cfg.fps, &windows);
    // Frame 0 is every node's IDR (the session's start), in every mode alike: a 1-s window that
    // holds it says more about the key frame than about the map. The peak without it:
    nlohmann::json max_after = nullptr, avg_after = nullptr;
    if (r.frame_bits.size() > 1) avg_after = (total - r.frame_bits[0]) / (r.frame_bits.size() - 1) * cfg.fps / 1e6;
    if (static_cast<int>(r.frame_bits.size()) > cfg.fps) {
      int later = 0;
      max_after = window_max_mbps(std::vector<double>(r.frame_bits.begin() + 1, r.frame_bits.end()), cfg.fps, &later);
    }
    Distribution ems = summarize(r.node_encode_ms);
    auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    auto mean = [](const std::vector<double>& v) {
      double sum = 0;
      for (double x : v) sum += x;
      return v.empty() ? std::nan("") : sum / static_cast<double>(v.size());
    };
    nlohmann::json j = {{"mode", r.name},
                        {"avg_mbps", avg},
                        {"max_mbps", max_w},
                        {"one_second_windows", windows},
                        {"avg_mbps_after_first_frame", avg_after},
                        {"max_mbps_after_first_frame", max_after},
                        {"bits_per_frame", to_json(summarize(r.frame_bits))},
                        {"encode_ms_per_node", to_json(ems)},
                        {"encode_ms_median", ems.median},
                        {"decode_ms_per_node", to_json(summarize(r.node_decode_ms))},
                        {"foveal_psnr_db", num(r.fovea.psnr_db())},
                        {"foveal_ssim", num(r.fovea.ssim())},
                        {"viewer_foveal_psnr_db", num(mean(r.viewer_psnr))},
                        {"viewer_fwqi", num(mean(r.viewer_fwqi))},
                        {"core_psnr_db", num(r.core.psnr_db())},
                        {"core_ssim", num(r.core.ssim())},
                        {"region_psnr_db", num(r.region.psnr_db())},
                        {"region_ssim", num(r.region.ssim())},
                        {"peripheral_psnr_db", num(r.periphery.psnr_db())},
                        {"peripheral_ssim", num(r.periphery.ssim())},
                        {"quality", {{"fovea", quality_json(r.fovea)}, {"core", quality_json(r.core)}, {"region", quality_json(r.region)},
                                     {"periphery", quality_json(r.periphery)}}}};
    if (r.mode == Mode::budgeted) {
      j["cap_mbps"] = cap;
      // Only a full 1-s window can hold or break the cap; a shorter run has none.
      if (windows > 0) {
        j["cap_held"] = max_w <= cap;
      } else {
        j["cap_held"] = nullptr;
        j["cap_note"] = "run shorter than 1 s: no full window; max_mbps is the partial window's rate";
      }
      j["plan_ms"] = to_json(summarize(r.plan_ms));
      nlohmann::json hist = nlohmann::json::object();
      for (auto [q, n] : r.tile_qp_count) hist[std::to_string(q)] = n;
      j["tile_qp_histogram"] = hist;
      std::vector<double> fb(r.fovea_best.begin(), r.fovea_best.end());
      j["fovea_best_qp"] = to_json(summarize(fb));
    }
    const SessionConfig& sc = r.encoder->config();
    if (sc.regions == Regions::acuity && r.mode == Mode::foveated) {
      j["regions"] = "acuity";
      j["prefilter"] = sc.prefilter.enabled
          ? nlohmann::json{{"level_offset", sc.prefilter.level_offset}, {"max_level", sc.prefilter.max_level},
                           {"fovea_deg", sc.prefilter.fovea_deg}, {"prefilter_ms_per_node", to_json(summarize(r.node_prefilter_ms))}}
          : nlohmann::json(nullptr);
      j["acuity_params"] = {{"model", foveation::to_string(sc.acuity.acuity.model)}, {"mar_w0_deg", sc.acuity.acuity.mar_w0_deg},
                            {"mar_slope", sc.acuity.acuity.mar_slope}, {"best_qp", sc.acuity.best_qp}, {"worst_qp", sc.acuity.worst_qp},
                            {"threshold", cfg.acuity_threshold}, {"floor_deg", cfg.acuity_floor_deg}, {"floor_qp", cfg.acuity_floor_qp},
                            {"relation", {{"qp", sc.acuity.relation.qp}, {"detail_px", sc.acuity.relation.detail_px}}}};
    } else if (r.mode == Mode::foveated || r.mode == Mode::budgeted) {
      j["regions"] = "thesis";
      j["fovea_params"] = {{"best_qp", fovea.best_qp}, {"worst_qp", fovea.worst_qp}, {"core_radius", fovea.core_radius}, {"falloff", fovea.falloff}};
    } else {
      j["qp"] = fixed_qp(r.mode);
    }
    if (sc.refine.enabled) j["refine"] = {{"target_qp", sc.refine.target_qp}, {"step_qp_per_frame", sc.refine.step}};
    by_name[r.name] = j;
    modes.push_back(j);
    log::info("stream ", r.name, ": avg ", avg, " Mb/s, max(1 s) ", max_w, " Mb/s, fovea PSNR ",
              r.fovea.psnr_db(), " dB, periphery PSNR ", r.periphery.psnr_db(), " dB, encode median ", ems.median,
              " ms/node");
  }

  // still: how fast and at what cost each mode reaches fixed medium's whole-wall PSNR after the
  // camera stops (same frames of the same run), and its largest PSNR step from one frame to the next.
  if (cfg.scenario == "still" && still_from < cfg.frames) {
    const ModeRun* medium = nullptr;
    const ModeRun* low = nullptr;
    for (const ModeRun& r : runs) {
      if (r.name == "medium") medium = &r;
      if (r.name == "low") low = &r;
    }
    const int end = std::min(cfg.frames, still_from + still_frames);
    const int two_s = std::min(end, still_from + 2 * cfg.fps);
    for (std::size_t m = 0; m < runs.size(); ++m) {
      const ModeRun& r = runs[m];
      nlohmann::json& j = modes[m];
      nlohmann::json reach = nullptr;
      if (medium) {
        for (int i = still_from; i < end; ++i) {
          if (r.wall_psnr[static_cast<std::size_t>(i)] >= medium->wall_psnr[static_cast<std::size_t>(i)]) {
            reach = static_cast<double>(i - still_from) / cfg.fps;
            break;
          }
        }
        j["refine_final_psnr_vs_medium_db"] = r.wall_psnr[static_cast<std::size_t>(end - 1)] - medium->wall_psnr[static_cast<std::size_t>(end - 1)];
      }
      j["refine_seconds_to_medium"] = reach;  // null: not within the still period
      if (low) {
        double bits = 0, low_bits = 0;
        for (int i = still_from; i < two_s; ++i) {
          bits += r.frame_bits[static_cast<std::size_t>(i)];
          low_bits += low->frame_bits[static_cast<std::size_t>(i)];
        }
        j["refine_bits_ratio_to_low"] = bits / low_bits;
      }
      double jump = 0;
      for (int i = still_from + 1; i < end; ++i)
        jump = std::max(jump, r.wall_psnr[static_cast<std::size_t>(i)] - r.wall_psnr[static_cast<std::size_t>(i - 1)]);
      j["refine_max_psnr_jump_db"] = jump;
      // The bits of the 2 s after the stop, and of the first still frame (medium: the one frame
      // that codes the stopped picture; its later still frames are nearly all skipped blocks).
      double two_s_bits = 0;
      for (int i = still_from; i < two_s; ++i) two_s_bits += r.frame_bits[static_cast<std::size_t>(i)];
      j["still_bits_first_2s"] = two_s_bits;
      j["still_bits_first_frame"] = r.frame_bits[static_cast<std::size_t>(still_from)];
      std::vector<double> still_psnr(r.wall_psnr.begin() + still_from, r.wall_psnr.begin() + end);
      j["still_wall_psnr_db"] = still_psnr;
      by_name[r.name] = j;
    }
  }

  nlohmann::json targets = nlohmann::json::object();
  if (by_name.count("foveated-acuity")) {
    const auto& a = by_name["foveated-acuity"];
    auto over = [&](const char* other, const char* key) -> nlohmann::json {
      if (!by_name.count(other) || !by_name[other][key].is_number() || !a[key].is_number() ||
          !(by_name[other][key].get<double>() > 0))
        return nullptr;
      return a[key].get<double>() / by_name[other][key].get<double>();
    };
    auto check = [&](const std::string& name, nlohmann::json v, double limit) {
      targets[name] = v;
      if (!v.is_null()) targets[name + "_ok"] = v.get<double>() <= limit;
    };
    check("acuity_over_thesis_bits", over("foveated", "avg_mbps"), 0.70);
    check("acuity_peak_over_thesis_peak", over("foveated", "max_mbps"), 0.50);
    if (a["avg_mbps_after_first_frame"].is_number()) {
      check("acuity_over_thesis_bits_after_first_frame", over("foveated", "avg_mbps_after_first_frame"), 0.70);
      check("acuity_over_low_after_first_frame", over("low", "avg_mbps_after_first_frame"), 1.2);
      check("acuity_over_medium_after_first_frame", over("medium", "avg_mbps_after_first_frame"), 0.10);
    }
    if (a["max_mbps_after_first_frame"].is_number())
      check("acuity_peak_over_thesis_peak_after_first_frame", over("foveated", "max_mbps_after_first_frame"), 0.50);
    check("acuity_over_medium", over("medium", "avg_mbps"), 0.10);
    check("acuity_over_low", over("low", "avg_mbps"), 1.2);
    if (by_name.count("foveated") && a["viewer_foveal_psnr_db"].is_number() && by_name["foveated"]["viewer_foveal_psnr_db"].is_number()) {
      targets["acuity_viewer_foveal_psnr_vs_thesis_db"] =
          a["viewer_foveal_psnr_db"].get<double>() - by_name["foveated"]["viewer_foveal_psnr_db"].get<double>();
      targets["acuity_viewer_foveal_psnr_ok"] = targets["acuity_viewer_foveal_psnr_vs_thesis_db"].get<double>() >= 0;
    }
    if (a.contains("refine_seconds_to_medium")) {
      targets["refine_seconds_to_medium"] = a["refine_seconds_to_medium"];
      targets["refine_seconds_to_medium_ok"] = a["refine_seconds_to_medium"].is_number() && a["refine_seconds_to_medium"].get<double>() <= 2.0;
    }
    if (a.contains("refine_bits_ratio_to_low")) check("refine_bits_ratio_to_low", a["refine_bits_ratio_to_low"], 2.0);
    // The prefilter's share, same run: foveated-acuity (filtered) against the same map unfiltered.
    if (by_name.count("foveated-acuity-unfiltered")) {
      const auto& u = by_name["foveated-acuity-unfiltered"];
      targets["prefilter_bits_ratio"] = over("foveated-acuity-unfiltered", "avg_mbps");
      targets["prefilter_peak_ratio"] = over("foveated-acuity-unfiltered", "max_mbps");
      for (const char* key : {"viewer_foveal_psnr_db", "viewer_fwqi"})
        if (a[key].is_number() && u[key].is_number())
          targets[std::string("prefilter_") + key + "_change"] = a[key].get<double>() - u[key].get<double>();
    }
  }
  if (by_name.count("foveated")) {
    const auto& f = by_name["foveated"];
    auto ratio = [&](const char* other) -> nlohmann::json {
      if (!by_name.count(other)) return nullptr;
      return f["avg_mbps"].get<double>() / by_name[other]["avg_mbps"].get<double>();
    };
    targets["foveated_over_medium"] = ratio("medium");
    targets["foveated_over_high"] = ratio("high");
    targets["foveated_over_low"] = ratio("low");
    if (!targets["foveated_over_medium"].is_null()) targets["foveated_over_medium_ok"] = targets["foveated_over_medium"].get<double>() <= 0.14;
    if (!targets["foveated_over_high"].is_null()) targets["foveated_over_high_ok"] = targets["foveated_over_high"].get<double>() <= 0.04;
    if (!targets["foveated_over_low"].is_null()) targets["foveated_over_low_ok"] = targets["foveated_over_low"].get<double>() <= 1.5;
    if (by_name.count("medium") && f["foveal_psnr_db"].is_number() && by_name["medium"]["foveal_psnr_db"].is_number()) {
      targets["foveal_psnr_vs_medium_db"] = f["foveal_psnr_db"].get<double>() - by_name["medium"]["foveal_psnr_db"].get<double>();
      targets["foveal_psnr_ok"] = targets["foveal_psnr_vs_medium_db"].get<double>() >= 0;
    }
  }
  if (by_name.count("budgeted")) targets["budget_cap_held"] = by_name["budgeted"]["cap_held"];

  nlohmann::json speed = nullptr;
  if (cfg.speed_frames > 0) {
    speed = speed_test(cfg);
    double fps = speed[0]["fps"].get<double>();
    targets["encode_1080p_fps"] = fps;
    targets["encode_1080p_60fps_ok"] = fps >= 60;
    const double acuity_fps = speed[2]["fps"].get<double>();
    targets["encode_1080p_acuity_prefilter_fps"] = acuity_fps;
    targets["encode_1080p_acuity_prefilter_60fps_ok"] = acuity_fps >= 60;
  }

  fs::path json_path(cfg.json_path);
  std::string csv_path = cfg.csv_path.empty() ? fs::path(json_path).replace_extension(".csv").string() : cfg.csv_path;
  std::string plot_path = cfg.plot_path.empty() ? fs::path(json_path).replace_extension(".png").string() : cfg.plot_path;
  double area_mean = 0;
  for (double a : region_area_fraction) area_mean += a;
  if (!region_area_fraction.empty()) area_mean /= region_area_fraction.size();
  nlohmann::json content = volume_content
      ? volume->info
      : nlohmann::json{{"kind", "synthetic"},
                       {"description", "SyntheticScene: tileable 2048^2 texture (6-octave value noise, iso-lines, "
                                       "grid lines, rings, glyph blocks) under a panning (" +
                                           std::to_string(static_cast<int>(cfg.pan_px_per_s)) +
                                           " px/s), zooming (0.78-1.22) and turning (+-3 deg) camera"}};
  nlohmann::json out = {
      {"benchmark", "stream"},
      {"machine", to_json(describe_machine())},
      {"load_average", {{"start", load_at_start}, {"end", load_average()}}},
      {"wall", {{"nodes", layout.nodes.size()}, {"width", layout.width_px}, {"height", layout.height_px},
                {"width_m", layout.width_m}, {"height_m", layout.height_m}, {"note", wall_note},
                {"layout", to_json(layout)}}},
      {"content", content},
      {"scenario", {{"name", cfg.scenario},
                    {"description", cfg.scenario == "walk-away" ? "one viewer before the wall centre, eye 1.7 m high, looking at the centre, 1 m -> 6 m -> 1 m over the run"
                                    : cfg.scenario == "still" ? "gaze_sim users; the content stops at still_at_s for still_for_s, then moves on"
                                    : cfg.scenario == "two-users" ? "two gaze_sim users" : "gaze_sim users walking"},
                    {"still_at_s", cfg.still_at_s}, {"still_for_s", cfg.still_for_s}, {"refine", cfg.refine},
                    {"thesis_region", cfg.thesis_region}}},
      {"users", {{"count", cfg.scenario == "walk-away" ? 1 : users_n}, {"model", cfg.scenario == "walk-away" ? "walk-away viewer" : "gaze_sim::simulate_wall_users (seed = --seed, one sample per frame)"},
                 {"distance_m", "1 to 4"}, {"foveal_region_deg", "50 x 50"},
                 {"mean_region_area_fraction_of_wall", area_mean}}},
      {"config", {{"frames", cfg.frames}, {"fps", cfg.fps}, {"seed", cfg.seed}, {"preset", cfg.preset},
                  {"cabac", cfg.cabac == "on"}, {"x264_params", cfg.x264_params}, {"acuity_x264_params", cfg.acuity_x264_params}, {"threads_per_node", cfg.threads}, {"slice_max_size", cfg.slice_max_size}, {"cap_mbps", cap},
                  {"quality_every", cfg.quality_every}, {"intra_refresh", true}, {"keyframe_interval", 60},
                  {"quality_metric", "gazecast::quality: luma 0.299 R + 0.587 G + 0.114 B of the rendered frame and of the decoded "
                                     "picture converted back to RGB; PSNR from the MSE pooled over all measured frames and nodes; SSIM: mean "
                                     "of 8x8 windows on a 4-px grid. fovea (foveal_psnr_db, pooled) and viewer_foveal_psnr_db (mean of one PSNR per viewer "
                                     "and measured frame): the pixels within 2.5 deg of each viewer's gaze point seen from the viewer's eye, "
                                     "content pixels only (source luma > 0); viewer_fwqi: per viewer the SSIM windows of the whole wall "
                                     "weighted by min(1, (pixel angle / MAR(e))^2) from the viewer's eye (linear MAR), mean over viewers and "
                                     "frames; core = central 5x5 deg (a tenth of the half-size) of each 50x50 deg region, the thesis map's "
                                     "best-QP core; region = the whole region; periphery = outside all regions"}}},
      {"modes", modes},
      {"targets", targets},
      {"speed_1080p", speed},
      {"csv", csv_path},
      {"plot", plot_path}};
  write_json_atomic(json_path, out).value();
  std::string csv = "frame,t_s,mode,bits,mbps_frame,mb_last_1s\n";
  for (const auto& rows : csv_rows) csv += rows.str();
  write_text_atomic(csv_path, csv).value();
  std::vector<std::string> names;
  for (const auto& r : runs) names.emplace_back(to_string(r.mode));
  write_plot(cfg, fs::absolute(csv_path).string(), fs::absolute(plot_path).string(), names,
             by_name.count("budgeted") ? cap : 0);
  log::info("stream: wrote ", json_path.string(), ", ", csv_path, ", ", plot_path);
  return 0;
}

}  // namespace

Body add_stream(CLI::App& app) {
  auto cfg = std::make_shared<StreamConfig>();
  auto* cmd = app.add_subcommand("stream", "foveated H.264 throughput of a wall session, every mode");
  cmd->add_option("--wall", cfg->wall, "default | thesis (10800x4096, 9 nodes) | layout JSON file")->capture_default_str();
  cmd->add_option("--frames", cfg->frames, "frames of the session")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--fps", cfg->fps, "frame rate of the session")->check(CLI::Range(1, 240))->capture_default_str();
  cmd->add_option("--users", cfg->users, "simulated users walking in front of the wall")->check(CLI::Range(0, 8))->capture_default_str();
  cmd->add_option("--seed", cfg->seed, "content and walker seed")->capture_default_str();
  cmd->add_option("--modes", cfg->modes, "modes to run (foveated-acuity: foveated with --regions acuity and the foveation prefilter; "
                  "foveated-acuity-unfiltered: the same without the prefilter)")->delimiter(',')->capture_default_str();
  cmd->add_option("--scenario", cfg->scenario, "walk | walk-away (1 -> 6 -> 1 m) | still (camera stops) | two-users")
      ->check(CLI::IsMember({"walk", "walk-away", "still", "two-users"}))->capture_default_str();
  cmd->add_option("--regions", cfg->regions, "foveal QPs of the foveated row: thesis (50 deg regions) | acuity (default: both rows)")
      ->check(CLI::IsMember({"thesis", "acuity"}));
  cmd->add_option("--thesis-region", cfg->thesis_region,
                  "the thesis rows' 50 x 50 deg regions: clipped (view pyramid's box clipped to the wall) | gaze (centred on the gaze point, thesis 6.2.1)")
      ->check(CLI::IsMember({"clipped", "gaze"}))->capture_default_str();
  cmd->add_option("--acuity-threshold", cfg->acuity_threshold,
                  "foveated-acuity: visibility threshold of the QP-detail relation: foveal (CT0 everywhere) | eccentric "
                  "(Geisler-Perry's rise with eccentricity)")
      ->check(CLI::IsMember({"foveal", "eccentric"}))->capture_default_str();
  cmd->add_option("--acuity-floor-deg", cfg->acuity_floor_deg, "foveated-acuity: within this eccentricity at most --acuity-floor-qp (0: none)")
      ->check(CLI::Range(0.0, 90.0))->capture_default_str();
  cmd->add_option("--acuity-floor-qp", cfg->acuity_floor_qp, "foveated-acuity: the floor's QP")->check(CLI::Range(0, 51))->capture_default_str();
  cmd->add_flag("--refine", cfg->refine, "progressive refinement of still pictures in the foveated rows");
  cmd->add_option("--prefilter-max-level", cfg->prefilter_max_level, "foveation prefilter: coarsest pyramid level (PrefilterParams::max_level)")
      ->check(CLI::Range(0, 12))->capture_default_str();
  cmd->add_option("--prefilter-offset", cfg->prefilter_offset,
                  "foveated-acuity: prefilter level = log2(detail px) - this (larger: less blur; 0.5 halves a grating at the resolvable detail)")
      ->check(CLI::Range(-2.0, 4.0))->capture_default_str();
  cmd->add_flag("--no-prefilter", cfg->no_prefilter,
                "foveated-acuity without the foveation prefilter (the row foveated-acuity-unfiltered shows both in one run)");
  cmd->add_option("--refine-qp", cfg->refine_qp, "refinement target QP (default: medium's)")->check(CLI::Range(0, 51))->capture_default_str();
  cmd->add_option("--refine-step", cfg->refine_step, "refinement: QP per frame")->check(CLI::Range(1, 51))->capture_default_str();
  cmd->add_option("--still-at", cfg->still_at_s, "still: the camera stops at this time (s)")->check(CLI::NonNegativeNumber)->capture_default_str();
  cmd->add_option("--still-for", cfg->still_for_s, "still: and stays still this long (s)")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--content-scale", cfg->content_scale, "volume content: render at 1/k of the wall, upsampled")
      ->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--cap-mbps", cfg->cap_mbps, "budgeted mode's cap, Mb/s (0: 30 per wall megapixel)")->capture_default_str();
  cmd->add_option("--preset", cfg->preset, "x264 preset")->capture_default_str();
  cmd->add_option("--cabac", cfg->cabac, "entropy coding of every encoder: on (CABAC, EncoderConfig's default) | off (CAVLC), whatever the preset says")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  cmd->add_option("--x264-params", cfg->x264_params, "extra x264 options of every encoder (key=value:...; after gazecast's own)");
  cmd->add_option("--acuity-x264-params", cfg->acuity_x264_params,
                  "extra x264 options of the foveated-acuity rows only (after --x264-params)");
  cmd->add_option("--threads", cfg->threads, "x264 threads per node (0: auto)")->capture_default_str();
  cmd->add_option("--slice-max-size", cfg->slice_max_size, "bytes per slice (0: one slice per frame)")->capture_default_str();
  cmd->add_option("--quality-every", cfg->quality_every, "measure quality on every k-th frame")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--speed-frames", cfg->speed_frames, "frames of the 1920x1080 timing (0: skip)")->capture_default_str();
  cmd->add_option("--speed-threads", cfg->speed_threads, "x264 threads of the 1920x1080 timing (0: auto)")->capture_default_str();
  cmd->add_option("--best-qp", cfg->fovea.best_qp, "foveated/budgeted: QP of the foveal core")->check(CLI::Range(0, 51))->capture_default_str();
  cmd->add_option("--core-radius", cfg->fovea.core_radius, "foveal core, fraction of the region's half-size")->capture_default_str();
  cmd->add_option("--falloff", cfg->fovea.falloff, "hyperbolic fall-off constant of the QP map")->capture_default_str();
  cmd->add_option("--pan", cfg->pan_px_per_s, "camera pan speed, px/s")->capture_default_str();
  cmd->add_option("--content", cfg->content, "content: synthetic (detailed synthetic scene) | volume (rendered volume sequence)")
      ->check(CLI::IsMember({"synthetic", "volume"}))->capture_default_str();
  cmd->add_option("--content-volume", cfg->content_volume, "volume content: volume file or synthetic:<kind>[:<size>]")->capture_default_str();
  cmd->add_option("--content-tf", cfg->content_tf, "volume content: transfer function preset or file")->capture_default_str();
  cmd->add_option("--volume-frames", cfg->volume_frames, "volume content: distinct frames rendered (played forwards and backwards)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--orbit", cfg->orbit_deg_per_s, "volume content: camera orbit speed, deg/s")->capture_default_str();
  cmd->add_option("--zoom", cfg->zoom, "volume content: camera distance = the whole-box framing's / zoom")
      ->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option("--device", cfg->vk_device, "volume content: Vulkan device (auto | gpu | cpu | index | name)")->capture_default_str();
  cmd->add_option("--json", cfg->json_path, "report file")->capture_default_str();
  cmd->add_option("--csv", cfg->csv_path, "per-frame throughput (default: beside the JSON)");
  cmd->add_option("--plot", cfg->plot_path, "throughput plot PNG (default: beside the JSON)");
  cmd->add_option("--dump", cfg->dump_dir, "write DIR/<mode>/node<k>.264 (Annex B)");
  return [cfg] { return run(*cfg); };
}

}  // namespace gazecast::bench
