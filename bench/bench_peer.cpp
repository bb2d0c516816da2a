// gazecast-bench peer: gazecast against what a user would pick instead (issue 19). One volume, one
// camera, one transfer function, the same shading and sample distance, rendered by gazecast dense,
// gazecast foveated (gazes on content) and VTK's two ray casters: vtkFixedPointVolumeRayCastMapper
// (CPU, all cores) and vtkOpenGLGPUVolumeRayCastMapper (whatever OpenGL the display gives; Mesa
// llvmpipe under Xvfb here). VTK runs in scripts/vtk_peer.py (Debian's python3-vtk9), a child
// process that answers one command per line, so the four renderers take turns frame by frame in
// one run and share the machine's load alike. Each renderer's image is compared with gazecast
// dense (SSIM and PSNR on luma, common/image_quality), so a faster renderer that draws something
// else shows.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
#include "gazecast/stippling/stipple.hpp"

extern char** environ;

namespace gazecast::bench {
namespace {

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;
using nlohmann::json;

constexpr const char* kDense = "gazecast-dense";
constexpr const char* kFoveated = "gazecast-foveated";
constexpr const char* kVtkCpu = "vtk-cpu";
constexpr const char* kVtkGpu = "vtk-gpu";

struct PeerConfig {
  std::string volume;  // default: mricron's ch2better, else the Mandelbulb
  std::string tf = "default";
  std::string resolution = "1024x1024";
  std::string json_path = "peer.json";
  std::string out_dir;  // default: <json stem>-images beside the JSON
  std::string renderers = "gazecast-dense,gazecast-foveated,vtk-cpu,vtk-gpu";
  int frames = 5;
  int warmup = 1;
  int gazes = 4;
  std::uint32_t seed = 1;
  float azimuth = 30.0f;
  float elevation = 20.0f;
  bool shading = true;
  std::string device = "auto";
  std::string mask_cache;
  std::string python;      // default: /usr/bin/python3 where it exists (Debian's VTK lives there)
  std::string vtk_script;  // default: scripts/vtk_peer.py of this source tree
};

std::string default_volume() {
  std::error_code ec;
  const char* mri = "/usr/share/mricron/templates/ch2better.nii.gz";
  return fs::exists(mri, ec) ? mri : "synthetic:mandelbulb:256";
}

// ---- The VTK child: scripts/vtk_peer.py with its stdin and stdout on pipes. ----
class VtkPeer {
 public:
  static Result<std::unique_ptr<VtkPeer>> start(const std::string& python, const fs::path& script,
                                                const fs::path& scene, const std::string& which) {
    int in[2], out[2];
    if (pipe(in) != 0 || pipe(out) != 0) return Error{std::string("pipe: ") + std::strerror(errno)};
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    for (int fd : {in[0], in[1], out[0], out[1]}) posix_spawn_file_actions_addclose(&fa, fd);
    std::vector<std::string> args = {python, script.string(), "--scene", scene.string(), "--renderers", which};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    int rc = posix_spawnp(&pid, python.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    close(in[0]);
    close(out[1]);
    if (rc != 0) {
      close(in[1]);
      close(out[0]);
      return Error{"cannot start " + python + ": " + std::strerror(rc)};
    }
    auto p = std::unique_ptr<VtkPeer>(new VtkPeer(pid, in[1], fdopen(out[0], "r")));
    return p;
  }
  ~VtkPeer() {
    (void)send("quit");
    if (to_child_ >= 0) close(to_child_);
    if (from_child_) std::fclose(from_child_);
    int status = 0;
    for (int i = 0; i < 50; ++i) {  // 5 s for the script to stop its Xvfb and exit
      if (waitpid(pid_, &status, WNOHANG) == pid_) return;
      usleep(100000);
    }
    kill(pid_, SIGTERM);
    waitpid(pid_, &status, 0);
  }
  // One command, one JSON line back.
  Result<json> ask(const std::string& command) {
    if (auto s = send(command); !s) return s.error();
    return read_reply();
  }
  Result<json> read_reply() {
    std::string line;
    int ch;
    while ((ch = std::fgetc(from_child_)) != EOF && ch != '\n') line.push_back(static_cast<char>(ch));
    if (line.empty()) return Error{"the VTK script exited without answering (see its messages above)"};
    try {
      return json::parse(line);
    } catch (const std::exception&) {
      return Error{"the VTK script answered something that is not JSON: " + line.substr(0, 200)};
    }
  }

 private:
  VtkPeer(pid_t pid, int to, FILE* from) : pid_(pid), to_child_(to), from_child_(from) {}
  Status send(const std::string& command) {
    std::string line = command + "\n";
    if (to_child_ < 0 || write(to_child_, line.data(), line.size()) != static_cast<ssize_t>(line.size())) {
      return Error{"the VTK script is gone (writing '" + command + "')"};
    }
    return ok_status();
  }
  pid_t pid_;
  int to_child_;
  FILE* from_child_;
};

json matrix_json(const std::array<std::array<double, 4>, 4>& m) {
  json rows = json::array();
  for (const auto& r : m) rows.push_back(r);
  return rows;
}

// The product camera's view matrix (world -> eye, the camera looking down its -z) and its
// OpenGL projection: what VTK's camera must reproduce.
std::array<std::array<double, 4>, 4> view_matrix(const gr::Camera& c) {
  gr::Vec3f r, u, f;
  c.basis(r, u, f);
  gr::Vec3f e = c.eye();
  auto dot = [&](const gr::Vec3f& a) { return double(a[0]) * e[0] + double(a[1]) * e[1] + double(a[2]) * e[2]; };
  return {{{r[0], r[1], r[2], -dot(r)}, {u[0], u[1], u[2], -dot(u)}, {-f[0], -f[1], -f[2], dot(f)}, {0, 0, 0, 1}}};
}
std::array<std::array<double, 4>, 4> projection_matrix(const gr::Camera& c, double aspect, double n, double fa) {
  double cot = 1.0 / std::tan(c.fov_y_deg * 3.14159265358979323846 / 360.0);
  return {{{cot / aspect, 0, 0, 0}, {0, cot, 0, 0}, {0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)}, {0, 0, -1, 0}}};
}

// The voxels as VTK reads them (raw, little-endian, x fastest), in the volume's own type.
Status write_raw(const gr::Volume& v, const fs::path& path) {
  return write_file_atomic(path, std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(v.data.data()),
                                                               v.data.size()));
}

json scene_json(const gr::Volume& v, const gr::TransferFunction& tf, const gr::Camera& cam, int w, int h,
                const gr::RenderOptions& o, const fs::path& raw) {
  auto he = v.half_extent();
  json spacing = json::array(), origin = json::array();
  for (int a = 0; a < 3; ++a) {
    double vox = 2.0 * he[a] / v.dims[a];
    spacing.push_back(vox);
    origin.push_back(-he[a] + 0.5 * vox);  // VTK's samples sit on voxel centres
  }
  json table = json::array();
  for (const auto& e : tf.table()) table.push_back({e[0], e[1], e[2], e[3]});
  const double base = 0.5 * v.min_voxel_world();
  gr::Vec3f r, u, f;
  cam.basis(r, u, f);
  return {
      {"resolution", {w, h}},
      {"volume",
       {{"raw", raw.string()},
        {"dims", v.dims},
        {"format", v.format == gr::VoxelFormat::u8 ? "u8" : v.format == gr::VoxelFormat::u16 ? "u16" : "f32"},
        {"spacing_world", spacing},
        {"origin_world", origin},
        {"value_min", v.value_min},
        {"value_max", v.value_max}}},
      {"transfer_function", {{"name", tf.name}, {"table", table}, {"opacity_unit_distance_world", base}}},
      {"shading",
       {{"enabled", o.shading},
        {"ambient", o.phong.ambient},
        {"diffuse", o.phong.diffuse},
        {"specular", o.phong.specular},
        {"shininess", o.phong.shininess}}},
      {"sample_distance_world", base * o.step_scale},
      {"background", o.background},
      {"camera",
       {{"eye", cam.eye()},
        {"target", cam.target},
        {"up", u},
        {"fov_y_deg", cam.fov_y_deg},
        {"view_matrix", matrix_json(view_matrix(cam))},
        {"projection_matrix", matrix_json(projection_matrix(cam, double(w) / h, 0.01, 100.0))}}},
  };
}

// Up to n pixels where the dense image is mostly opaque (the gaze rests on the volume), seeded.
std::vector<gr::GazeInput> gazes_on_content(const ImageRGBA8& dense, int n, std::uint32_t seed) {
  std::vector<std::pair<int, int>> content;
  for (int y = 0; y < dense.height; ++y)
    for (int x = 0; x < dense.width; ++x)
      if (dense.at(x, y)[3] >= 128) content.emplace_back(x, y);
  std::vector<gr::GazeInput> out;
  std::mt19937 rng(seed);
  for (int i = 0; i < n; ++i) {
    if (content.empty()) {
      out.push_back({dense.width / 2.0, dense.height / 2.0, true});
      continue;
    }
    auto [x, y] = content[std::uniform_int_distribution<std::size_t>(0, content.size() - 1)(rng)];
    out.push_back({x + 0.5, y + 0.5, true});
  }
  return out;
}

ImageRGBA8 side_by_side(const std::vector<const ImageRGBA8*>& images) {
  int w = 0, h = 0;
  for (auto* im : images) {
    w += im->width;
    h = std::max(h, im->height);
  }
  ImageRGBA8 out(w, h);
  int x0 = 0;
  for (auto* im : images) {
    for (int y = 0; y < im->height; ++y)
      for (int x = 0; x < im->width; ++x) {
        const std::uint8_t* p = im->at(x, y);
        out.set(x0 + x, y, p[0], p[1], p[2], 255);
      }
    x0 += im->width;
  }
  return out;
}

struct Series {
  std::string name;
  bool enabled = false;
  std::vector<double> ms;
  quality::QualitySum q;
  json extra = json::object();
};

int run(const PeerConfig& cfg_in) {
  PeerConfig cfg = cfg_in;
  if (cfg.volume.empty()) cfg.volume = default_volume();
  int w = 0, h = 0;
  {
    char x = 0;
    std::istringstream in(cfg.resolution);
    if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || w < 16 || h < 16 || w > 8192 || h > 8192) {
      throw ErrorException(Error{"--resolution: '" + cfg.resolution + "' is not WIDTHxHEIGHT (16..8192)"});
    }
  }
  std::vector<Series> series = {{kDense}, {kFoveated}, {kVtkCpu}, {kVtkGpu}};
  {
    std::stringstream list(cfg.renderers);
    std::string name;
    while (std::getline(list, name, ',')) {
      auto it = std::find_if(series.begin(), series.end(), [&](const Series& s) { return s.name == name; });
      if (it == series.end()) {
        throw ErrorException(Error{"--renderers: unknown renderer '" + name +
                                   "' (gazecast-dense, gazecast-foveated, vtk-cpu, vtk-gpu)"});
      }
      it->enabled = true;
    }
  }
  series[0].enabled = true;  // the reference every image is compared with
  if (cfg.volume.rfind("synthetic:", 0) != 0 && !fs::is_regular_file(cfg.volume)) {
    throw ErrorException(Error{"--volume: " + cfg.volume + ": no such file"});
  }
  fs::path json_path = cfg.json_path;
  fs::path base_dir = json_path.has_parent_path() ? json_path.parent_path() : fs::path(".");
  fs::path out_dir = cfg.out_dir.empty() ? base_dir / (json_path.stem().string() + "-images") : fs::path(cfg.out_dir);
  fs::path script = cfg.vtk_script.empty() ? fs::path(GAZECAST_SOURCE_DIR) / "scripts" / "vtk_peer.py" : fs::path(cfg.vtk_script);
  std::string python = cfg.python;
  if (python.empty()) python = fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
  const std::string load_at_start = load_average();

  auto vol = gr::load_volume(cfg.volume).value();
  auto tf = gr::transfer_function_from_spec(cfg.tf).value();
  gr::ContextOptions co;
  co.device = cfg.device;
  auto ctx = gr::VulkanContext::create(co).value();
  log::info("peer bench: ", vol.name, " ", vol.dims[0], "x", vol.dims[1], "x", vol.dims[2], " ", gr::to_string(vol.format),
            " at ", w, "x", h, " on ", ctx.info().name);
  auto renderer = gr::Renderer::create(ctx, vol, tf).value();
  const float aspect = static_cast<float>(w) / static_cast<float>(h);
  const gr::Camera cam = gr::frame_box(vol.half_extent(), aspect, cfg.azimuth, cfg.elevation);
  gr::RenderOptions ro;  // early termination, empty-space skipping, shading: the defaults
  ro.shading = cfg.shading;
  fs::create_directories(out_dir);

  // VTK first: a missing VTK is said before minutes of rendering.
  std::unique_ptr<VtkPeer> vtk;
  json vtk_info = json::object();
  std::string vtk_missing;
  bool vtk_not_installed = false;
  const fs::path raw = out_dir / "volume.raw";
  const bool want_vtk = series[2].enabled || series[3].enabled;
  if (want_vtk) {
    std::string which = std::string(series[2].enabled ? "cpu" : "") + (series[2].enabled && series[3].enabled ? "," : "") +
                        (series[3].enabled ? "gpu" : "");
    fs::path scene = out_dir / "scene.json";
    if (auto s = write_raw(vol, raw); !s) throw ErrorException(s.error());
    if (auto s = write_json_atomic(scene, scene_json(vol, tf, cam, w, h, ro, raw)); !s) throw ErrorException(s.error());
    if (!fs::is_regular_file(script)) {
      vtk_missing = "the VTK driver " + script.string() + " does not exist (--vtk-script)";
    } else {
      log::info("peer bench: starting VTK (", python, " ", script.string(), "): loads the volume, builds its tables");
      auto p = VtkPeer::start(python, script, scene, which);
      auto ready = p ? (*p)->read_reply() : Result<json>(p.error());
      if (p && !ready) {
        // Seen once in many runs on the shared machine: the script died before its first line
        // (VTK exits when its X connection fails). One more try before giving up.
        log::warn("peer bench: ", ready.error().message, "; starting VTK once more");
        p = VtkPeer::start(python, script, scene, which);
        ready = p ? (*p)->read_reply() : Result<json>(p.error());
      }
      if (!p) {
        vtk_missing = p.error().message;
      } else {
        if (!ready) {
          vtk_missing = ready.error().message;
        } else if (!ready->value("ready", false)) {
          vtk_missing = ready->value("error", std::string("the VTK script did not start"));
          vtk_not_installed = ready->value("missing", false);
        } else {
          vtk = std::move(*p);
          vtk_info = *ready;
        }
      }
    }
    if (!vtk) {
      if (vtk_not_installed) {
        log::warn("peer bench: VTK IS MISSING, vtk-cpu and vtk-gpu are skipped: ", vtk_missing,
                  ". Install Debian's python3-vtk9 (scripts/setup.sh installs it) or pass --python.");
      } else {
        log::warn("peer bench: VTK did not start, vtk-cpu and vtk-gpu are skipped: ", vtk_missing);
      }
      series[2].enabled = series[3].enabled = false;
    }
  }

  // gazecast: the dense reference image, gazes on its content, the foveated renderer.
  gr::RenderOptions rb = ro;
  rb.readback = true;
  rb.count_samples = true;  // untimed frame: counting writes host-visible memory
  auto ref_frame = renderer.render(cam, w, h, rb).value();
  const ImageRGBA8 dense = ref_frame.image;
  series[0].extra["samples_per_ray"] = ref_frame.stats.samples_per_ray;
  auto gazes = gazes_on_content(dense, cfg.gazes, cfg.seed);
  std::unique_ptr<gr::FoveatedRenderer> fov;
  std::optional<stippling::SamplingMask> mask;
  gr::FoveatedOptions fo;
  fo.render = ro;
  if (series[1].enabled) {
    stippling::StippleConfig sc;
    sc.screen_width = w;
    sc.screen_height = h;
    sc.seed = cfg.seed;
    sc.progress = false;
    // The shipped mask, as the render benchmark builds it: density capped at kDefaultMarSamples
    // samples per minimum angle of resolution, floor kDefaultDensityFloor (FoveatedOptions'
    // defaults supply the rest: steps from kDefaultStepStartDeg, the coarse periphery).
    sc.acuity.mar_samples = gr::kDefaultMarSamples;
    sc.acuity.density_floor = gr::kDefaultDensityFloor;
    fs::path cache = cfg.mask_cache.empty() ? gr::default_mask_cache_dir() : fs::path(cfg.mask_cache);
    bool built = false;
    mask = gr::cached_sampling_mask(sc, cache, &built).value();
    // The density cap is baked into the rays, not stored in the mask file; the step profile is
    // the renderer's (as bench_render.cpp does).
    mask->acuity.mar_samples = sc.acuity.mar_samples;
    mask->acuity.step_start_deg = fo.step_start_deg;
    log::info("peer bench: sampling mask with ", mask->ray_count(), " rays ", built ? "built" : "loaded");
    fov = std::make_unique<gr::FoveatedRenderer>(gr::FoveatedRenderer::create(ctx, renderer, *mask).value());
  }

  auto frame = [&](Series& s, int index) -> double {
    if (s.name == kDense) return renderer.render(cam, w, h, ro).value().stats.cpu_ms;
    if (s.name == kFoveated) {
      gr::GazeInput g = gazes[static_cast<std::size_t>(index) % gazes.size()];
      return fov->render(cam, g, fo).value().stats.cpu_ms;
    }
    auto r = vtk->ask(std::string("render ") + (s.name == kVtkCpu ? "cpu" : "gpu")).value();
    if (!r.contains("ms")) throw ErrorException(Error{s.name + ": " + r.value("error", r.dump())});
    return r["ms"].get<double>();
  };
  for (int i = 0; i < cfg.warmup; ++i)
    for (auto& s : series)
      if (s.enabled) (void)frame(s, i);
  // Interleaved: frame f of every renderer before frame f + 1 of any.
  for (int f = 0; f < cfg.frames; ++f) {
    for (auto& s : series) {
      if (!s.enabled) continue;
      s.ms.push_back(frame(s, f));
      log::info("peer bench: frame ", f + 1, "/", cfg.frames, " ", s.name, " ", s.ms.back(), " ms");
    }
  }

  // Images (untimed) and their quality against gazecast dense.
  std::vector<const ImageRGBA8*> row;
  std::vector<ImageRGBA8> keep;
  keep.reserve(4);
  if (auto s = write_png(out_dir / "gazecast-dense.png", dense); !s) throw ErrorException(s.error());
  row.push_back(&dense);
  series[0].q = quality::measure(dense, dense).value();
  if (series[1].enabled) {
    gr::FoveatedOptions fr = fo;
    fr.readback = true;
    for (std::size_t g = 0; g < gazes.size(); ++g) {
      auto shown = fov->render(cam, gazes[g], fr).value();
      series[1].q.add(quality::measure(shown.image, dense).value());
      if (g == 0) {
        keep.push_back(std::move(shown.image));
        if (auto s = write_png(out_dir / "gazecast-foveated.png", keep.back()); !s) throw ErrorException(s.error());
        row.push_back(&keep.back());
      }
    }
    json gz = json::array();
    for (auto& g : gazes) gz.push_back({g.x_px, g.y_px});
    series[1].extra["gazes_px"] = gz;
    series[1].extra["image_gaze_px"] = gz[0];
  }
  for (int k = 2; k < 4; ++k) {
    if (!series[k].enabled) continue;
    fs::path png = out_dir / (series[k].name + ".png");
    auto r = vtk->ask("save " + std::string(k == 2 ? "cpu" : "gpu") + " " + png.string()).value();
    if (!r.contains("saved")) throw ErrorException(Error{series[k].name + ": " + r.value("error", r.dump())});
    keep.push_back(read_png(png).value());
    series[k].q = quality::measure(keep.back(), dense).value();
    row.push_back(&keep.back());
    series[k].extra = vtk_info["renderers"][k == 2 ? "cpu" : "gpu"];
  }
  vtk.reset();  // stops the script and its Xvfb
  std::error_code ec;
  fs::remove(raw, ec);
  if (auto s = write_png(out_dir / "side-by-side.png", side_by_side(row)); !s) throw ErrorException(s.error());

  // Report.
  json renderers = json::array();
  double dense_median = percentile(series[0].ms, 50);
  std::printf("| renderer | median ms | p95 ms | min | max | vs dense (time) | SSIM vs dense | PSNR vs dense dB |\n");
  std::printf("|---|---|---|---|---|---|---|---|\n");
  for (auto& s : series) {
    if (!s.enabled) continue;
    auto d = summarize(s.ms);
    json r = {{"name", s.name},
              {"frame_ms", {{"median", d.median}, {"p95", d.p95}, {"min", d.min}, {"max", d.max}, {"frames", s.ms}}},
              {"ssim_vs_dense", s.q.ssim()},
              {"psnr_vs_dense_db", s.q.psnr_db()},
              {"time_over_dense", d.median / dense_median},
              {"image", (out_dir / (s.name + ".png")).string()}};
    r.update(s.extra);
    renderers.push_back(r);
    std::printf("| %s | %.1f | %.1f | %.1f | %.1f | %.2fx | %.4f | %.2f |\n", s.name.c_str(), d.median, d.p95, d.min,
                d.max, d.median / dense_median, s.q.ssim(), s.q.psnr_db());
  }
  json ratios = json::object();
  auto median_of = [&](const char* name) {
    for (auto& s : series)
      if (s.name == name && s.enabled) return percentile(s.ms, 50);
    return std::nan("");
  };
  auto ratio = [&](const char* num, const char* den) {
    double a = median_of(num), b = median_of(den);
    if (std::isfinite(a) && std::isfinite(b)) ratios[std::string(num) + "_over_" + den] = a / b;
  };
  ratio(kVtkCpu, kDense);
  ratio(kVtkCpu, kFoveated);
  ratio(kVtkGpu, kDense);
  ratio(kDense, kFoveated);
  for (auto& [k, v] : ratios.items()) std::printf("%s: %.2f\n", k.c_str(), v.get<double>());
  json skipped = json::array();
  if (want_vtk && !vtk_missing.empty()) skipped.push_back({{"renderers", {kVtkCpu, kVtkGpu}}, {"reason", vtk_missing}});
  json doc = {
      {"benchmark", "peer"},
      {"volume", cfg.volume},
      {"resolution", std::to_string(w) + "x" + std::to_string(h)},
      {"renderers", renderers},
      {"ratios", ratios},
      {"skipped", skipped},
      {"machine", to_json(describe_machine())},
      {"device", ctx.info().name},
      {"load_average_start", load_at_start},
      {"load_average_end", load_average()},
      {"vtk_version", vtk_info.value("vtk_version", std::string())},
      {"config",
       {{"tf", cfg.tf},
        {"frames", cfg.frames},
        {"warmup", cfg.warmup},
        {"gazes", cfg.gazes},
        {"seed", cfg.seed},
        {"camera", {{"azimuth_deg", cam.azimuth_deg}, {"elevation_deg", cam.elevation_deg}, {"fov_y_deg", cam.fov_y_deg},
                    {"distance", cam.distance}}},
        {"sample_distance_world", 0.5 * vol.min_voxel_world()},
        {"early_termination", ro.early_termination},
        {"empty_space_skipping", ro.empty_space_skipping},
        {"shading", ro.shading},
        {"timing", "gazecast: host wall time from submit to fence per frame; VTK: wall time of vtkRenderWindow::Render() "
                   "(+ WaitForCompletion) per frame; renderers take turns frame by frame after the warm-up"},
        {"foveated", "one frame per gaze in turn, each a saccade (no temporal history); quality pooled over the gazes"},
        {"foveated_mask",
         {{"mar_samples", gr::kDefaultMarSamples},
          {"density_floor", gr::kDefaultDensityFloor},
          {"step_start_deg", fo.step_start_deg},
          {"coarse_periphery", fo.coarse_periphery},
          {"rays", mask ? mask->ray_count() : 0}}},
        {"quality", "SSIM and PSNR on luma against gazecast dense (common/image_quality; PSNR capped at 99 dB)"}}},
      {"images_dir", out_dir.string()},
  };
  if (auto s = write_json_atomic(json_path, doc); !s) throw ErrorException(s.error());
  std::printf("JSON: %s\nimages: %s (side-by-side.png: dense, foveated, vtk-cpu, vtk-gpu, left to right)\n",
              json_path.string().c_str(), out_dir.string().c_str());
  return 0;
}

}  // namespace

Body add_peer(CLI::App& app) {
  auto* cmd = app.add_subcommand("peer", "gazecast dense and foveated side by side with VTK's CPU and GPU ray casters");
  auto cfg = std::make_shared<PeerConfig>();
  cmd->add_option("--volume", cfg->volume, "volume file or synthetic:<kind>[:<size>] (default: mricron ch2better)");
  cmd->add_option("--tf", cfg->tf, "transfer function preset or file")->capture_default_str();
  cmd->add_option("--resolution", cfg->resolution, "WIDTHxHEIGHT")->capture_default_str();
  cmd->add_option("--json", cfg->json_path, "JSON report")->capture_default_str();
  cmd->add_option("--out-dir", cfg->out_dir, "images (default: <json stem>-images beside the JSON)");
  cmd->add_option("--renderers", cfg->renderers, "comma-separated subset (gazecast-dense always runs)")->capture_default_str();
  cmd->add_option("--frames", cfg->frames, "timed frames per renderer")->capture_default_str()->check(CLI::Range(1, 1000));
  cmd->add_option("--warmup", cfg->warmup, "untimed frames per renderer first")->capture_default_str()->check(CLI::Range(0, 100));
  cmd->add_option("--gazes", cfg->gazes, "foveated: gazes on content, taken in turn")->capture_default_str()->check(CLI::Range(1, 1000));
  cmd->add_option("--seed", cfg->seed, "random seed (gazes, mask)")->capture_default_str();
  cmd->add_option("--azimuth", cfg->azimuth, "camera azimuth, degrees")->capture_default_str();
  cmd->add_option("--elevation", cfg->elevation, "camera elevation, degrees")->capture_default_str();
  cmd->add_flag("!--no-shading", cfg->shading, "every renderer unshaded (default: Phong, headlight)");
  cmd->add_option("--device", cfg->device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  cmd->add_option("--mask-cache", cfg->mask_cache, "sampling mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  cmd->add_option("--python", cfg->python, "Python with VTK (default: /usr/bin/python3, Debian's python3-vtk9)");
  cmd->add_option("--vtk-script", cfg->vtk_script, "the VTK driver (default: scripts/vtk_peer.py of the source tree)");
  return [cfg] { return run(*cfg); };
}

}  // namespace gazecast::bench
