// gazecast-render: the full-resolution raycaster as a tool. Renders a volume to PNG with a
// camera that frames it, opens the viewer window (--window), or times frames (--bench).
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/viewer.hpp"

namespace gr = gazecast::renderer;
using gazecast::ErrorException;

namespace {

struct Config {
  std::string volume = gr::kDefaultVolume;
  std::string raw_dims, raw_format = "uchar", raw_spacing = "1,1,1", raw_endian = "little";
  std::string tf = "default";
  int width = 512, height = 512;
  std::string out;
  std::string device = "auto";
  std::string validation = "auto";
  float azimuth = 30, elevation = 20, fov = 35, distance = 0;  // distance 0: frame the volume
  bool no_early_termination = false, no_skipping = false, no_shading = false;
  float termination_alpha = 0.99f;
  float step_scale = 1.0f;
  std::vector<float> background{0, 0, 0};
  bool keep_alpha = false;
  bool window = false;
  int frames = 0;
  std::string screenshot;
  bool spin = false;
  int bench = 0;
  std::string bench_sizes;
  bool bench_all = false;
  std::string bench_json;
  bool list_devices = false;
};

template <class T>
T must(gazecast::Result<T> r) {
  if (!r) throw ErrorException(r.error());
  return std::move(r).value();
}

gr::Volume load(const Config& c) {
  if (!c.raw_dims.empty()) {
    gr::RawDesc d;
    d.dims = must(gr::parse_dims(c.raw_dims));
    d.format = must(gr::parse_voxel_format(c.raw_format));
    std::string sp = c.raw_spacing;
    for (char& ch : sp)
      if (ch == ',' || ch == 'x') ch = ' ';
    std::istringstream in(sp);
    if (!(in >> d.spacing[0] >> d.spacing[1] >> d.spacing[2])) {
      throw ErrorException({"--raw-spacing '" + c.raw_spacing + "': expected three numbers"});
    }
    if (c.raw_endian != "little" && c.raw_endian != "big") throw ErrorException({"--raw-endian must be little or big"});
    d.endianness = c.raw_endian == "big" ? gr::Endianness::big : gr::Endianness::little;
    return must(gr::load_raw(c.volume, d));
  }
  return must(gr::load_volume(c.volume));
}

gr::RenderOptions render_options(const Config& c) {
  gr::RenderOptions o;
  o.early_termination = !c.no_early_termination;
  o.empty_space_skipping = !c.no_skipping;
  o.shading = !c.no_shading;
  o.termination_alpha = c.termination_alpha;
  o.step_scale = c.step_scale;
  for (int i = 0; i < 3; ++i) o.background[i] = c.background[i];
  return o;
}

gr::Camera camera_for(const Config& c, const gr::Volume& v, int w, int h) {
  gr::Camera cam = gr::frame_box(v.half_extent(), static_cast<float>(w) / static_cast<float>(h), c.azimuth,
                                 c.elevation, c.fov);
  if (c.distance > 0) cam.distance = c.distance;
  return cam;
}

std::vector<int> parse_sizes(const std::string& text, int fallback) {
  std::vector<int> out;
  std::string t = text;
  for (char& ch : t)
    if (ch == ',') ch = ' ';
  std::istringstream in(t);
  for (int s; in >> s;) {
    if (s < 8 || s > 8192) throw ErrorException({"--bench-sizes: sizes must lie in 8..8192"});
    out.push_back(s);
  }
  if (out.empty()) out.push_back(fallback);
  return out;
}

int run_bench(const Config& c, const gr::VulkanContext& ctx, gr::Renderer& renderer, const gr::Volume& v) {
  std::vector<int> sizes = parse_sizes(c.bench_sizes, c.width);
  struct Variant {
    const char* name;
    bool et, ess;
  };
  std::vector<Variant> variants;
  if (c.bench_all) {
    variants = {{"ET+ESS", true, true}, {"ET only", true, false}, {"ESS only", false, true}, {"none", false, false}};
  } else {
    variants = {{"as given", !c.no_early_termination, !c.no_skipping}};
  }
  nlohmann::json report;
  report["tool"] = "gazecast-render --bench";
  report["device"] = ctx.info().name;
  report["machine"] = gazecast::to_json(gazecast::describe_machine());
  report["volume"] = {{"name", v.name}, {"dims", v.dims}, {"format", gr::to_string(v.format)}};
  report["transfer_function"] = renderer.transfer_function().name;
  report["empty_block_fraction"] = renderer.empty_block_fraction();
  report["frames_per_config"] = c.bench;
  report["camera"] = "framing camera, elevation " + std::to_string(c.elevation) + " deg, azimuth stepped by 360/frames";
  std::printf("gazecast-render bench: %s on %s, tf %s, %d frames per configuration (after 1 warm-up)\n", v.name.c_str(),
              ctx.info().name.c_str(), renderer.transfer_function().name.c_str(), c.bench);
  std::printf("| size | ET | ESS | GPU raycast p50 ms | p95 ms | max ms | wall p50 ms | wall p95 ms | wall max ms |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  for (int size : sizes) {
    for (const auto& var : variants) {
      gr::RenderOptions o = render_options(c);
      o.early_termination = var.et;
      o.empty_space_skipping = var.ess;
      gr::Camera cam = camera_for(c, v, size, size);
      must(renderer.render(cam, size, size, o));  // warm-up: pipeline compile, caches
      std::vector<double> gpu, wall;
      for (int f = 0; f < c.bench; ++f) {
        cam.azimuth_deg = c.azimuth + 360.0f * static_cast<float>(f) / static_cast<float>(c.bench);
        auto frame = must(renderer.render(cam, size, size, o));
        if (frame.stats.raycast_gpu_ms >= 0) gpu.push_back(frame.stats.raycast_gpu_ms);
        wall.push_back(frame.stats.cpu_ms);
      }
      auto g = gazecast::summarize(gpu);
      auto w = gazecast::summarize(wall);
      std::printf("| %dx%d | %s | %s | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n", size, size, var.et ? "on" : "off",
                  var.ess ? "on" : "off", g.median, g.p95, g.max, w.median, w.p95, w.max);
      std::fflush(stdout);
      report["results"].push_back({{"width", size}, {"height", size}, {"early_termination", var.et},
                                   {"empty_space_skipping", var.ess}, {"gpu_raycast_ms", gazecast::to_json(g)},
                                   {"wall_ms", gazecast::to_json(w)}});
    }
  }
  if (!c.bench_json.empty()) {
    if (auto s = gazecast::write_json_atomic(c.bench_json, report); !s) throw ErrorException(s.error());
  }
  return gazecast::kExitOk;
}

int run(const Config& c) {
  if (c.list_devices) {
    for (const auto& d : must(gr::list_devices())) {
      std::printf("%s (%s)\n", d.name.c_str(), d.is_cpu() ? "CPU" : "GPU");
    }
    return gazecast::kExitOk;
  }
  gr::ContextOptions co;
  co.device = c.device;
  co.validation = c.validation == "on" ? gr::Validation::on : c.validation == "off" ? gr::Validation::off : gr::Validation::automatic;
  gr::Volume volume = load(c);
  gr::TransferFunction tf = must(gr::transfer_function_from_spec(c.tf));
  gazecast::log::info("volume ", volume.name, ": ", volume.dims[0], "x", volume.dims[1], "x", volume.dims[2], " ",
                      gr::to_string(volume.format), ", spacing ", volume.spacing[0], " ", volume.spacing[1], " ",
                      volume.spacing[2], ", values ", volume.value_min, "..", volume.value_max);

  if (c.window) {
    gr::ViewerOptions vo;
    vo.width = c.width;
    vo.height = c.height;
    vo.max_frames = c.frames;
    vo.screenshot = c.screenshot;
    vo.spin = c.spin;
    vo.render = render_options(c);
    vo.context = co;
    auto report = must(gr::run_viewer(vo, volume, tf, camera_for(c, volume, c.width, c.height)));
    std::printf("viewer: %d frames presented, %.1f ms per frame on average\n", report.frames_presented, report.mean_frame_ms);
    return gazecast::kExitOk;
  }

  if (c.bench <= 0 && c.out.empty()) throw ErrorException({"nothing to do: give --out IMAGE.png, --window or --bench N"});
  auto ctx = must(gr::VulkanContext::create(co));
  auto renderer = must(gr::Renderer::create(ctx, volume, tf));
  if (c.bench > 0) return run_bench(c, ctx, renderer, volume);

  gr::RenderOptions o = render_options(c);
  o.readback = true;
  auto frame = must(renderer.render(camera_for(c, volume, c.width, c.height), c.width, c.height, o));
  if (!c.keep_alpha) {
    for (std::size_t i = 3; i < frame.image.pixels.size(); i += 4) frame.image.pixels[i] = 255;
  }
  if (auto s = gazecast::write_png(c.out, frame.image); !s) throw ErrorException(s.error());
  std::printf("wrote %s (%dx%d): raycast %.1f ms GPU, %.1f ms wall\n", c.out.c_str(), c.width, c.height,
              frame.stats.raycast_gpu_ms, frame.stats.cpu_ms);
  return gazecast::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Config c;
  CLI::App app{"gazecast-render: Vulkan compute volume raycaster (headless PNG, viewer window, benchmark)",
               "gazecast-render"};
  app.add_option("--volume", c.volume,
                 "Volume: .dat, .mhd/.mha, .nii/.nii.gz, a raw file with --raw-dims, or synthetic:<uniform|gradient|"
                 "highfreq|mandelbulb|sphere>[:size]")
      ->capture_default_str();
  app.add_option("--raw-dims", c.raw_dims, "Headerless raw volume: dimensions WxHxD");
  app.add_option("--raw-format", c.raw_format, "Headerless raw: uchar | ushort | float")->capture_default_str();
  app.add_option("--raw-spacing", c.raw_spacing, "Headerless raw: voxel spacing sx,sy,sz")->capture_default_str();
  app.add_option("--raw-endian", c.raw_endian, "Headerless raw: little | big")->capture_default_str();
  app.add_option("--tf", c.tf, "Transfer function: a preset (default, bone, tissue, grayscale, rainbow, constant) or a file (.txt / .json)")
      ->capture_default_str();
  app.add_option("--width", c.width, "Image width")->capture_default_str()->check(CLI::Range(1, 16384));
  app.add_option("--height", c.height, "Image height")->capture_default_str()->check(CLI::Range(1, 16384));
  app.add_option("--out", c.out, "Write the image to this PNG");
  app.add_option("--device", c.device, "Vulkan device: auto | gpu | cpu | <index> | <name substring>")->capture_default_str();
  app.add_option("--validation", c.validation, "Validation layers: auto (debug builds) | on | off")
      ->capture_default_str()->check(CLI::IsMember({"auto", "on", "off"}));
  app.add_option("--azimuth", c.azimuth, "Camera azimuth, degrees")->capture_default_str();
  app.add_option("--elevation", c.elevation, "Camera elevation, degrees")->capture_default_str();
  app.add_option("--fov", c.fov, "Vertical field of view, degrees")->capture_default_str()->check(CLI::Range(1.0, 170.0));
  app.add_option("--distance", c.distance, "Camera distance from the target (default: frame the volume)");
  app.add_flag("--no-early-termination", c.no_early_termination, "Disable early ray termination");
  app.add_flag("--no-skipping", c.no_skipping, "Disable empty-space skipping");
  app.add_flag("--no-shading", c.no_shading, "Disable Phong shading");
  app.add_option("--termination-alpha", c.termination_alpha, "Early termination threshold")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  app.add_option("--step-scale", c.step_scale, "Multiply the base step (half a voxel)")
      ->capture_default_str()->check(CLI::Range(0.05, 64.0));
  app.add_option("--background", c.background, "Background colour r g b in [0, 1]")->expected(3);
  app.add_flag("--keep-alpha", c.keep_alpha, "Keep the accumulated opacity in the PNG's alpha channel");
  app.add_flag("--window", c.window, "Open the viewer window (GLFW)");
  app.add_option("--frames", c.frames, "Viewer: stop after N presented frames (0: until closed)");
  app.add_option("--screenshot", c.screenshot, "Viewer: write the last presented frame to this PNG");
  app.add_flag("--spin", c.spin, "Viewer: turn the camera every frame");
  app.add_option("--bench", c.bench, "Benchmark: time N frames per configuration");
  app.add_option("--bench-sizes", c.bench_sizes, "Benchmark: square sizes, e.g. 256,512,1024 (default: --width)");
  app.add_flag("--bench-all", c.bench_all, "Benchmark: all four combinations of early termination and skipping");
  app.add_option("--bench-json", c.bench_json, "Benchmark: also write the results as JSON");
  app.add_flag("--list-devices", c.list_devices, "List Vulkan devices and exit");
  gazecast::add_log_level_option(app);
  return gazecast::run_app(app, argc, argv, [&] { return run(c); });
}
