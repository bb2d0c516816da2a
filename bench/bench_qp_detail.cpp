// gazecast-bench qp-detail: measures the relation between the H.264 QP and the finest detail a
// decoded picture keeps (foveation::QpDetailRelation, used by the acuity QP maps). Per content
// class and QP, a short sequence is encoded as the wall encoder does (fixed QP, ultrafast,
// zerolatency, intra refresh) and decoded; for block sizes s the s x s block means of decoded and
// source luma are compared. detail(QP) = the smallest s whose block-mean RMS error is at most
// 255 / 64 (the Geisler-Perry minimal contrast threshold CT0 = 1/64), i.e. PSNR >= 36.12 dB.
// The relation is the worse (larger) detail of the content classes per QP, made non-decreasing.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::bench {
namespace {

using namespace gazecast::encoder;

struct QpDetailConfig {
  int width = 640, height = 480, frames = 8, fps = 60;
  int qp_min = 11, qp_max = 51;
  std::vector<std::string> contents = {"synthetic", "volume"};
  std::string volume = renderer::kDefaultVolume;
  std::string tf = "default";
  double zoom = 2.0;
  std::string vk_device = "auto";
  std::string json_path = "qp_detail.json";
  std::string cabac = uses_cabac(EncoderConfig{}) ? "on" : "off";  // as gazecast-bench stream --cabac
};

constexpr double kThresholdRms = 255.0 / 64.0;
const std::vector<int> kScales = {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64};
constexpr double kBeyond = 128;  // detail when no listed scale meets the threshold

std::vector<ImageRGBA8> content_frames(const QpDetailConfig& c, const std::string& kind) {
  std::vector<ImageRGBA8> out(static_cast<std::size_t>(c.frames));
  if (kind == "synthetic") {
    SyntheticScene scene(2048, 1);
    for (int i = 0; i < c.frames; ++i) scene.render(i, c.fps, c.width, c.height, out[static_cast<std::size_t>(i)]);
    return out;
  }
  // The stream benchmark's volume content: the renderer's dense raycast under an orbiting
  // camera (30 deg/s), one camera step per frame.
  renderer::ContextOptions co;
  co.device = c.vk_device;
  auto ctx = renderer::VulkanContext::create(co).value();
  auto vol = renderer::load_volume(c.volume).value();
  auto tf = renderer::transfer_function_from_spec(c.tf).value();
  const auto half = vol.half_extent();
  auto rnd = renderer::Renderer::create(ctx, vol, tf).value();
  renderer::RenderOptions ro;
  ro.readback = true;
  for (int i = 0; i < c.frames; ++i) {
    renderer::Camera cam = renderer::frame_box(half, static_cast<float>(c.width) / static_cast<float>(c.height),
                                               30.0f + 0.5f * static_cast<float>(i), 20.0f);
    cam.distance /= static_cast<float>(c.zoom);
    out[static_cast<std::size_t>(i)] = std::move(rnd.render(cam, c.width, c.height, ro).value().image);
  }
  return out;
}

// Squared error of s x s block means of luma (gazecast::quality's luma, the decoded picture
// converted back to RGB) over blocks with content; background (black over the whole source
// block) is left out, where any QP is exact.
struct BlockError {
  double sse = 0;
  double blocks = 0;
};
void add_block_error(const quality::LumaPlane& src, const quality::LumaPlane& dec, int s, BlockError& e) {
  for (int by = 0; by + s <= src.height; by += s) {
    for (int bx = 0; bx + s <= src.width; bx += s) {
      double a = 0, b = 0, brightest = 0;
      for (int y = by; y < by + s; ++y) {
        for (int x = bx; x < bx + s; ++x) {
          a += src.at(x, y);
          b += dec.at(x, y);
          brightest = std::max(brightest, src.at(x, y));
        }
      }
      if (brightest <= 0) continue;
      const double d = (a - b) / (static_cast<double>(s) * s);
      e.sse += d * d;
      e.blocks += 1;
    }
  }
}

int run_qp_detail(const QpDetailConfig& c) {
  const std::string load_start = load_average();
  nlohmann::json classes = nlohmann::json::object();
  std::vector<double> worst(static_cast<std::size_t>(c.qp_max - c.qp_min + 1), 0.0);
  for (const std::string& kind : c.contents) {
    if (kind != "synthetic" && kind != "volume") throw ErrorException(Error{"qp-detail: unknown content '" + kind + "'"});
    const auto frames = content_frames(c, kind);
    std::vector<quality::LumaPlane> sources;
    for (const auto& f : frames) sources.push_back(quality::luma_plane(f).value());
    nlohmann::json rows = nlohmann::json::array();
    for (int qp = c.qp_min; qp <= c.qp_max; ++qp) {
      EncoderConfig ec;
      ec.width = c.width;
      ec.height = c.height;
      ec.fps = c.fps;
      ec.base_qp = qp;
      ec.threads = 1;
      ec.entropy = c.cabac == "on" ? Entropy::cabac : Entropy::cavlc;
      auto enc = H264Encoder::create(ec).value();
      auto dec = H264Decoder::create().value();
      std::vector<BlockError> errors(kScales.size());
      double bits = 0;
      for (std::size_t i = 0; i < frames.size(); ++i) {
        auto f = enc.encode(RgbaView::of(frames[i])).value();
        bits += static_cast<double>(f.bits());
        auto pics = dec.decode(f.data.data(), f.data.size()).value();
        if (pics.size() != 1) throw ErrorException(Error{"qp-detail: decoder returned no picture"});
        const quality::LumaPlane shown = quality::luma_plane(yuv420_to_rgba(pics[0].picture.view()).value()).value();
        for (std::size_t k = 0; k < kScales.size(); ++k) add_block_error(sources[i], shown, kScales[k], errors[k]);
      }
      double detail = kBeyond;
      nlohmann::json psnr = nlohmann::json::object();
      for (std::size_t k = 0; k < kScales.size(); ++k) {
        const double rms = errors[k].blocks > 0 ? std::sqrt(errors[k].sse / errors[k].blocks) : 0.0;
        psnr[std::to_string(kScales[k])] = rms > 0 ? 20 * std::log10(255.0 / rms) : 99.0;
        if (rms <= kThresholdRms && detail == kBeyond) detail = kScales[k];
      }
      auto& w = worst[static_cast<std::size_t>(qp - c.qp_min)];
      w = std::max(w, detail);
      rows.push_back({{"qp", qp}, {"detail_px", detail}, {"block_mean_psnr_db", psnr},
                      {"bits_per_pixel", bits / (static_cast<double>(c.width) * c.height * c.frames)}});
      log::info("qp-detail ", kind, " QP ", qp, ": detail ", detail, " px");
    }
    classes[kind] = rows;
  }
  // Non-decreasing: a coarser QP never keeps finer detail than a finer one (noise in the
  // measurement aside).
  nlohmann::json rel_qp = nlohmann::json::array(), rel_detail = nlohmann::json::array();
  double running = 0;
  for (int qp = c.qp_min; qp <= c.qp_max; ++qp) {
    running = std::max(running, worst[static_cast<std::size_t>(qp - c.qp_min)]);
    rel_qp.push_back(qp);
    rel_detail.push_back(running);
  }
  nlohmann::json out = {
      {"benchmark", "qp-detail"},
      {"machine", to_json(describe_machine())},
      {"load_average", {{"start", load_start}, {"end", load_average()}}},
      {"config", {{"width", c.width}, {"height", c.height}, {"frames", c.frames}, {"fps", c.fps},
                  {"contents", c.contents}, {"volume", c.volume}, {"transfer_function", c.tf}, {"zoom", c.zoom},
                  {"encoder", std::string("fixed QP, preset ultrafast, zerolatency, intra refresh, slice-max-size 1200, 1 thread, ") +
                                  (c.cabac == "on" ? "CABAC" : "CAVLC")},
                  {"cabac", c.cabac == "on"},
                  {"scales_px", kScales}, {"threshold_rms", kThresholdRms},
                  {"threshold_psnr_db", 20 * std::log10(64.0)},
                  {"definition", "detail_px = smallest block size s whose s x s block means of decoded luma match the "
                                 "source's with RMS <= 255/64 over all frames (gazecast::quality luma, decoded picture converted back to RGB; blocks of pure black source left out); " +
                                     std::to_string(static_cast<int>(kBeyond)) + " when no listed s does"}}},
      {"classes", classes},
      {"relation", {{"qp", rel_qp}, {"detail_px", rel_detail},
                    {"note", "per QP the larger detail of the content classes, then a running maximum over QP"}}}};
  write_json_atomic(c.json_path, out).value();
  log::info("qp-detail: wrote ", c.json_path);
  return 0;
}

}  // namespace

Body add_qp_detail(CLI::App& app) {
  auto cfg = std::make_shared<QpDetailConfig>();
  auto* cmd = app.add_subcommand("qp-detail", "measured QP -> finest kept detail relation (acuity QP maps)");
  cmd->add_option("--width", cfg->width, "picture width")->check(CLI::Range(64, 4096))->capture_default_str();
  cmd->add_option("--height", cfg->height, "picture height")->check(CLI::Range(64, 4096))->capture_default_str();
  cmd->add_option("--frames", cfg->frames, "frames per content class and QP")->check(CLI::Range(1, 600))->capture_default_str();
  cmd->add_option("--qp-min", cfg->qp_min, "finest QP measured")->check(CLI::Range(0, 51))->capture_default_str();
  cmd->add_option("--qp-max", cfg->qp_max, "coarsest QP measured")->check(CLI::Range(0, 51))->capture_default_str();
  cmd->add_option("--content", cfg->contents, "content classes (synthetic, volume)")->delimiter(',')->capture_default_str();
  cmd->add_option("--content-volume", cfg->volume, "volume content: file or synthetic:<kind>[:<size>]")->capture_default_str();
  cmd->add_option("--content-tf", cfg->tf, "volume content: transfer function")->capture_default_str();
  cmd->add_option("--device", cfg->vk_device, "Vulkan device")->capture_default_str();
  cmd->add_option("--cabac", cfg->cabac, "entropy coding: on (CABAC, EncoderConfig's default) | off (CAVLC)")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  cmd->add_option("--json", cfg->json_path, "report file")->capture_default_str();
  return [cfg] {
    if (cfg->qp_min > cfg->qp_max) throw ErrorException(Error{"qp-detail: --qp-min must be <= --qp-max"});
    return run_qp_detail(*cfg);
  };
}

}  // namespace gazecast::bench
