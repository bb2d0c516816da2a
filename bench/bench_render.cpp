// gazecast-bench render: the speedup of foveated over regular raycasting (issue 8), the thesis'
// protocol (METHOD.md section 5) scaled to this machine. Per data set and resolution: random
// cameras around the volume (distance from "fits the screen" inward, target at the centre) x
// gazes x frames per configuration, the median frame time per configuration. Gazes land on the
// data (pixels where the camera's regular image is not background: where people look), uniformly
// on screen (the thesis' protocol) or come from a recording. The regular and the foveated frame
// alternate within each configuration, so every speedup is one pair measured side by side; both
// modes run in the same process on the same device with the same options (early termination and
// empty-space skipping on). Quality: the foveated image against the regular one of the same
// camera, in the fovea (2.5 deg), its centre (1 deg), over content pixels and all pixels, the
// periphery and per ring.
#include <algorithm>
#include <array>
#include <chrono>
#include <memory>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "build_commit.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/renderer/foveated_session.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/foveated_quality.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::bench {
namespace {

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

struct RenderBenchConfig {
  std::vector<std::string> resolutions;  // default: 512x512 and 1024x1024
  std::vector<std::string> volumes;      // default: kDefaultSets
  std::string tf = "default";
  int cameras = 4;
  int gazes = 4;
  int frames = 3;
  int regular_frames = 1;  // per configuration, each followed by a foveated frame
  std::uint32_t seed = 1;
  std::string device = "auto";
  std::string json_path = "render.json";
  std::string csv_path;   // default: beside the JSON
  std::string out_dir;    // images and plots; default: <json stem>-images beside the JSON
  std::string mask_cache; // default: renderer::default_mask_cache_dir()
  std::string gaze_on = "content";  // content | uniform
  std::string gaze_file;            // a recording (any gaze_sim reader); replaces gaze_on
  double mar_samples = gr::kDefaultMarSamples;     // density cap (foveation::AcuityParams::mar_samples)
  double density_floor = gr::kDefaultDensityFloor; // the mask's least density
  double step_start_deg = gr::kDefaultStepStartDeg; // where steps start to coarsen (< 0: fovea edge)
  double step_periphery_start_deg = gr::kDefaultStepPeripheryStartDeg;  // the floor beyond the fovea (< 0: none)
  // Early termination of the foveated rays beyond the fovea's edge (< 0: at 0.99 like the rest)
  float coarse_termination_alpha = gr::kDefaultCoarseTerminationAlpha;
  // ... and of its factor-1 rays from mid_termination_from_deg to the fovea's edge (< 0: off)
  float mid_termination_alpha = gr::kDefaultMidTerminationAlpha;
  double mid_termination_from_deg = gr::kDefaultMidTerminationFromDeg;
  bool coarse_periphery = true;
  int coarse_step = gr::kDefaultCoarseStep;  // pixels per coarse grid point (4 or 8)
  bool temporal = true;
  bool plots = true;
};

// Two synthetic volumes (a fractal with empty space around it; dense high-frequency detail, the
// hard case for sparse sampling) and the real MRI from mricron-data.
std::vector<std::string> default_sets() {
  std::vector<std::string> sets = {"synthetic:mandelbulb:256", "synthetic:highfreq:128"};
  for (const char* f : {"/usr/share/mricron/templates/ch2better.nii.gz", "/usr/share/mricron/templates/ch2.nii.gz"}) {
    std::error_code ec;
    if (fs::exists(f, ec)) {
      sets.emplace_back(f);
      break;
    }
  }
  return sets;
}

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

double median_of(std::vector<double> v) { return v.empty() ? std::nan("") : percentile(std::move(v), 50); }

struct Config {
  int camera = 0;
  gr::Camera cam;
  int gaze_x = 0, gaze_y = 0;
  double regular_ms = 0, foveated_ms = 0, speedup = 0;
  double compact_ms = 0, raycast_ms = 0, recon_ms = 0, temporal_ms = 0, fov_gpu_ms = 0;
  double other_ms = 0;  // host frame time not inside a timed pass (submit, barriers, copies, fence)
  double upsample_ms = 0;  // the coarse periphery's upsampling (upsample.comp)
  double exact_fraction = 1;  // pixels of the exact region / screen pixels
  std::uint32_t rays = 0;
  double mean_step = 1;
  double samples_regular = 0, samples_foveated = 0;  // mean volume samples per ray cast (untimed frames)
  double lanes_regular = 0, lanes_foveated = 0;  // lane efficiency of the raycast (lane_efficiency_*)
  double fovea_psnr = 0, periphery_psnr = 0, fovea_ssim = 0, periphery_ssim = 0, fwqi = 0;
  double fovea_content_psnr = 0, central_content_psnr = 0;  // NaN when no content pixel lies there
  struct Band {
    double rays = 0, samples = 0, lanes = 0;  // foveated: cast rays, their samples, 8 x each row's most
    double pixels = 0, regular_samples = 0;   // the dense frame's pixels and samples in the band
  };
  std::vector<Band> bands;  // kEccentricityBands
};

// Eccentricity bands of the sample census (samples_by_eccentricity): the central degree, the
// rest of the fovea (the PSNR guards' two regions), then the periphery in widening rings.
constexpr std::array<double, 6> kEccentricityBands = {0.0, 1.0, 2.5, 5.0, 10.0, 1e9};
std::size_t eccentricity_band(double e) {
  std::size_t b = 0;
  while (b + 2 < kEccentricityBands.size() && e >= kEccentricityBands[b + 1]) ++b;
  return b;
}

// llvmpipe runs eight consecutive invocations as one SIMD vector (256-bit lanes) in lockstep, so
// an 8-lane group costs its longest ray: the volume samples taken over 8 x the group's most,
// from the per-ray sample counts (deterministic, unlike the pass times on a loaded machine).
constexpr std::size_t kLanes = 8;
double lane_efficiency_list(const std::vector<std::uint32_t>& s) {
  double sum = 0, lanes = 0;
  for (std::size_t i = 0; i < s.size(); i += kLanes) {
    std::uint32_t most = 0;
    for (std::size_t j = i; j < std::min(s.size(), i + kLanes); ++j) {
      sum += s[j];
      most = std::max(most, s[j]);
    }
    lanes += static_cast<double>(kLanes) * most;
  }
  return lanes > 0 ? sum / lanes : 1.0;
}
// The dense frame's lanes: 4x2 pixel blocks (raycast.comp's kDense mapping), counts row-major.
double lane_efficiency_dense(const std::vector<std::uint32_t>& s, int w, int h) {
  double sum = 0, lanes = 0;
  for (int by = 0; by < h; by += 2) {
    for (int bx = 0; bx < w; bx += 4) {
      std::uint32_t most = 0;
      for (int y = by; y < std::min(h, by + 2); ++y)
        for (int x = bx; x < std::min(w, bx + 4); ++x) {
          const std::uint32_t v = s[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)];
          sum += v;
          most = std::max(most, v);
        }
      lanes += static_cast<double>(kLanes) * most;
    }
  }
  return lanes > 0 ? sum / lanes : 1.0;
}

// Where a frame's samples go: the scored foveated frame's per-ray counts (cast order = the mask
// rays on screen in Morton order, stippling::rays_on_screen) and the dense frame's per-pixel
// counts, both by eccentricity from the gaze. A row of 8 lanes is charged to the band of each
// of its rays (its most, per ray), so `lanes` adds up to the lane time of the whole cast list.
std::vector<Config::Band> sample_census(const stippling::SamplingMask& mask, int gx, int gy, int w, int h,
                                        const std::vector<std::uint32_t>& cast, const std::vector<std::uint32_t>& dense) {
  std::vector<Config::Band> bands(kEccentricityBands.size() - 1);
  const auto on = stippling::rays_on_screen(mask, gx, gy);
  const std::size_t n = std::min(on.size(), cast.size());
  for (std::size_t i = 0; i < n; i += kLanes) {
    std::uint32_t most = 0;
    for (std::size_t j = i; j < std::min(n, i + kLanes); ++j) most = std::max(most, cast[j]);
    for (std::size_t j = i; j < std::min(n, i + kLanes); ++j) {
      const double x = std::floor(mask.ray_x[on[j]]) + gx - w + 0.5, y = std::floor(mask.ray_y[on[j]]) + gy - h + 0.5;
      auto& b = bands[eccentricity_band(mask.view.eccentricity_deg(x, y, gx, gy))];
      b.rays += 1;
      b.samples += cast[j];
      b.lanes += most;
    }
  }
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      auto& b = bands[eccentricity_band(mask.view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy))];
      b.pixels += 1;
      b.regular_samples += dense[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)];
    }
  return bands;
}

// A pixel shows content when the regular frame's opacity there is at least this (of 255): the
// volume, not the background. Gazes "on content" are drawn from such pixels.
constexpr int kContentAlpha = 26;  // 10% opacity

// Pixels of `img` that show content.
std::vector<std::size_t> content_pixels(const ImageRGBA8& img) {
  std::vector<std::size_t> out;
  const std::size_t n = static_cast<std::size_t>(img.width) * img.height;
  for (std::size_t i = 0; i < n; ++i)
    if (img.pixels[4 * i + 3] >= kContentAlpha) out.push_back(i);
  return out;
}

// Squared errors over the content pixels near the gaze: pixels that are background in both
// images are left out (they are exact whenever the gaze lands beside the data and would lift
// the figure). fovea: within 2.5 deg of the gaze, central: within 1 deg.
struct ContentQuality {
  gr::QualitySum fovea, central;
};

ContentQuality content_quality(const ImageRGBA8& test, const ImageRGBA8& ref, const foveation::View& view, int gx,
                               int gy, double fovea_deg = 2.5, double central_deg = 1.0) {
  quality::PixelMask fovea(ref.width, ref.height), central(ref.width, ref.height);
  const int reach = static_cast<int>(std::ceil(fovea_deg * view.display.pixels_per_degree() * 2.0)) + 2;
  for (int y = std::max(0, gy - reach); y < std::min(ref.height, gy + reach); ++y) {
    for (int x = std::max(0, gx - reach); x < std::min(ref.width, gx + reach); ++x) {
      if (test.at(x, y)[3] < kContentAlpha && ref.at(x, y)[3] < kContentAlpha) continue;
      double e = view.eccentricity_deg(x + 0.5, y + 0.5, gx, gy);
      if (e <= fovea_deg) fovea.set(x, y);
      if (e <= central_deg) central.set(x, y);
    }
  }
  ContentQuality q;
  if (auto m = quality::measure(test, ref, &fovea)) q.fovea = *m;
  if (auto m = quality::measure(test, ref, &central)) q.central = *m;
  return q;
}

// Gazes from a recording, mapped onto the viewport like gazecast-view does (positions scaled to
// the mask's display when the recording states another screen size, then moved into the centred
// viewport); samples off the viewport or invalid are skipped. `count` gazes evenly spaced over
// the usable samples, in time order.
std::vector<std::array<double, 2>> recording_gazes(const std::string& file, const foveation::View& view, int w, int h,
                                                   std::size_t count) {
  gaze::ReadOptions ro;
  ro.screen_width_px = view.display.width_px;
  ro.screen_height_px = view.display.height_px;
  auto rec = gaze::read_recording(file, ro);
  if (!rec) throw ErrorException(Error{"--gaze: " + rec.error()});
  const auto& st = rec->stream;
  const gr::GazeMapper mapper{view, st.screen_width_px, st.screen_height_px, false};
  std::vector<std::array<double, 2>> on;
  for (const auto& s : st.samples) {
    if (!s.valid || !std::isfinite(s.x_px) || !std::isfinite(s.y_px)) continue;
    const auto [x, y] = mapper.to_viewport(s.x_px, s.y_px);
    if (x >= 0 && y >= 0 && x < w && y < h) on.push_back({x, y});
  }
  if (on.empty()) {
    throw ErrorException(Error{"--gaze: " + file + ": no valid sample falls on the " + std::to_string(w) + "x" +
                               std::to_string(h) + " viewport (of " + std::to_string(st.samples.size()) + " samples)"});
  }
  std::vector<std::array<double, 2>> out;
  for (std::size_t i = 0; i < count; ++i) out.push_back(on[(i * on.size()) / count + on.size() / (2 * count)]);
  return out;
}

std::string short_name(const std::string& spec) {
  if (spec.rfind("synthetic:", 0) == 0) return spec.substr(10);
  std::string s = fs::path(spec).filename().string();
  for (const char* ext : {".nii.gz", ".nii", ".mhd", ".mha", ".dat"}) {
    std::string e(ext);
    if (s.size() > e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0) return s.substr(0, s.size() - e.size());
  }
  return s;
}

// A termination alpha for the JSON: null when off (negative), else rounded to the float's 6 digits
// (0.95, not 0.949999988).
nlohmann::json rounded_alpha_or_null(float alpha) {
  return alpha >= 0 ? nlohmann::json(std::round(double(alpha) * 1e6) / 1e6) : nlohmann::json(nullptr);
}

std::string slug(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

ImageRGBA8 opaque(const ImageRGBA8& in) {
  ImageRGBA8 out = in;
  for (std::size_t i = 3; i < out.pixels.size(); i += 4) out.pixels[i] = 255;
  return out;
}

ImageRGBA8 diff_image(const ImageRGBA8& a, const ImageRGBA8& b) {
  ImageRGBA8 d(a.width, a.height);
  for (std::size_t i = 0; i < d.pixels.size(); i += 4) {
    int m = 0;
    for (int c = 0; c < 3; ++c) m = std::max(m, std::abs(int(a.pixels[i + c]) - int(b.pixels[i + c])));
    std::uint8_t rgb[3];
    colormap_viridis(std::min(1.0, m / 64.0), rgb);
    d.pixels[i] = rgb[0];
    d.pixels[i + 1] = rgb[1];
    d.pixels[i + 2] = rgb[2];
    d.pixels[i + 3] = 255;
  }
  return d;
}

void mark_gaze(ImageRGBA8& img, int gx, int gy) {
  for (int d = -12; d <= 12; ++d) {
    for (int t = -1; t <= 1; ++t) {
      auto put = [&](int x, int y) {
        if (x >= 0 && y >= 0 && x < img.width && y < img.height) img.set(x, y, 255, 40, 40, 255);
      };
      if (std::abs(d) > 3) {
        put(gx + d, gy + t);
        put(gx + t, gy + d);
      }
    }
  }
}

Status write_plots(const fs::path& dir, const std::string& csv_sets, const std::string& csv_rings,
                   const std::string& csv_passes, const std::vector<std::string>& series) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size 900,520 font ',10'\n"
     << "set datafile separator ','\n"
     << "set output '" << (dir / "speedup.png").string() << "'\n"
     << "set title 'Foveated vs regular raycasting: speedup per data set (min, p5, median, p95, max)'\n"
     << "set ylabel 'speedup (regular / foveated frame time)'\n"
     << "set style fill solid 0.5\nset boxwidth 0.5\nset grid ytics\nset xtics rotate by -20\nset yrange [0:*]\n"
     << "set xrange [-0.6:" << (static_cast<double>(series.size()) - 0.4) << "]\n"
     << "plot '" << csv_sets << "' skip 1 using 0:5:3:7:6:xtic(2) with candlesticks whiskerbars lc rgb '#3366aa' "
        "title 'p5-p95 box, min-max whiskers', '' skip 1 using 0:5:5:5:5 with candlesticks lc rgb 'black' lw 2 "
        "title 'median'\n"
     << "set output '" << (dir / "quality.png").string() << "'\n"
     << "set title 'Foveated image vs regular: PSNR by eccentricity from the gaze'\n"
     << "set xlabel 'eccentricity (deg, ring centre)'\nset ylabel 'PSNR (dB)'\nset xtics norotate\nset yrange [*:*]\n"
     << "set xrange [*:*]\n"
     << "set key outside right\nplot ";
  for (std::size_t i = 0; i < series.size(); ++i) {
    gp << (i ? ", " : "") << "'" << csv_rings << "' skip 1 using ($3==" << i << "?$4:1/0):5 with linespoints title '"
       << series[i] << "'";
  }
  gp << "\n";
  // The per-pass timeline of the foveated frame: one stacked bar per data set (medians over the
  // configurations), so the next bottleneck is visible.
  gp << "set output '" << (dir / "passes.png").string() << "'\n"
     << "set title 'Foveated frame: median time per pass'\n"
     << "set xlabel ''\nset ylabel 'ms'\nset xrange [*:*]\nset yrange [0:*]\nset xtics rotate by -20\n"
     << "set style data histograms\nset style histogram rowstacked\nset style fill solid 0.8 border -1\n"
     << "set boxwidth 0.6\nset key outside right\n"
     << "plot '" << csv_passes << "' skip 1 using 3:xtic(2) title 'compaction' lc rgb '#999999', "
     << "'' skip 1 using 4 title 'raycast' lc rgb '#3366aa', '' skip 1 using 5 title 'reconstruction' lc rgb '#dd8833', "
     << "'' skip 1 using 6 title 'temporal' lc rgb '#cc4444', '' skip 1 using 7 title 'coarse periphery upsampling' lc rgb "
        "'#aa66cc', '' skip 1 using 8 title 'other (host)' lc rgb '#66aa66'\n";
  fs::path script = dir / "plots.gp";
  if (auto s = write_text_atomic(script, gp.str()); !s) return s;
  std::string cmd = "gnuplot '" + script.string() + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    return Error{"gnuplot failed or is not installed (Debian package gnuplot-nox); script left at " + script.string()};
  }
  return ok_status();
}

int run(const RenderBenchConfig& cfg) {
  const std::string load_at_start = load_average();
  std::vector<std::array<int, 2>> sizes;
  for (const auto& r : cfg.resolutions.empty() ? std::vector<std::string>{"512x512", "1024x1024"} : cfg.resolutions) {
    int w = 0, h = 0;
    char x = 0;
    std::istringstream in(r);
    if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || w < 16 || h < 16 || w > 8192 || h > 8192) {
      throw ErrorException(Error{"--resolution: '" + r + "' is not WIDTHxHEIGHT (16..8192)"});
    }
    sizes.push_back({w, h});
  }
  const std::vector<std::string> sets = cfg.volumes.empty() ? default_sets() : cfg.volumes;
  fs::path json_path = cfg.json_path;
  fs::path base_dir = json_path.has_parent_path() ? json_path.parent_path() : fs::path(".");
  fs::path csv_path = cfg.csv_path.empty() ? base_dir / (json_path.stem().string() + ".csv") : fs::path(cfg.csv_path);
  fs::path out_dir = cfg.out_dir.empty() ? base_dir / (json_path.stem().string() + "-images") : fs::path(cfg.out_dir);
  fs::path cache = cfg.mask_cache.empty() ? gr::default_mask_cache_dir() : fs::path(cfg.mask_cache);
  // Fail on a missing volume file before the mask build (seconds to minutes) and before any
  // output folder exists, so a typo costs nothing and leaves nothing behind.
  for (const auto& spec : sets) {
    if (spec.rfind("synthetic:", 0) != 0 && !fs::is_regular_file(spec)) {
      throw ErrorException(Error{"--volume: " + spec + ": no such file"});
    }
  }

  gr::ContextOptions co;
  co.device = cfg.device;
  auto ctx = gr::VulkanContext::create(co).value();
  log::info("render bench: device ", ctx.info().name);
  auto tf = gr::transfer_function_from_spec(cfg.tf).value();
  fs::create_directories(out_dir);

  nlohmann::json results = nlohmann::json::array();
  std::ostringstream csv;
  csv << "dataset,resolution,camera,gaze_x,gaze_y,regular_ms,foveated_ms,speedup,rays_cast,ray_fraction,compact_ms,"
         "raycast_ms,recon_ms,temporal_ms,foveated_gpu_ms,mean_step_factor,foveal_psnr_db,peripheral_psnr_db,"
         "foveal_ssim,peripheral_ssim,fwqi,samples_per_ray_regular,samples_per_ray,other_ms,foveal_psnr_content_db,"
         "central_psnr_content_db\n";
  std::ostringstream csv_sets, csv_rings;
  csv_sets << "series,dataset,min,p5,median,p95,max\n";
  csv_rings << "series,dataset,index,ecc_deg,psnr_db,ssim\n";
  std::ostringstream csv_passes;  // the per-pass timeline (medians), one stacked bar per data set
  csv_passes << "series,dataset,compact,raycast,reconstruct,temporal,upsample,other,regular\n";
  const std::string gaze_on = cfg.gaze_file.empty() ? cfg.gaze_on : "file";
  double mar_samples_used = 0, step_start_used = 0;  // as the masks were built and used
  std::vector<std::string> series;
  std::mt19937_64 rng(cfg.seed);

  for (const auto& size : sizes) {
    const int w = size[0], h = size[1];
    const std::string res = std::to_string(w) + "x" + std::to_string(h);
    stippling::StippleConfig sc;
    sc.screen_width = w;
    sc.screen_height = h;
    sc.seed = cfg.seed;
    sc.progress = false;
    auto t0 = std::chrono::steady_clock::now();
    bool built = false;
    sc.acuity.mar_samples = cfg.mar_samples;
    sc.acuity.density_floor = cfg.density_floor;
    auto mask = gr::cached_sampling_mask(sc, cache, &built).value();
    // The density cap is baked into the rays (the mask file does not store it); the step profile
    // is the renderer's (FoveatedOptions::step_start_deg).
    mask.acuity.mar_samples = sc.acuity.mar_samples;
    mask.acuity.step_start_deg = cfg.step_start_deg;
    mar_samples_used = mask.acuity.mar_samples;
    step_start_used = cfg.step_start_deg >= 0 ? cfg.step_start_deg : mask.acuity.fovea_radius_deg;
    double mask_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    log::info("render bench: ", res, " mask with ", mask.ray_count(), " rays ", built ? "built" : "loaded", " in ",
              mask_s, " s");

    for (const auto& spec : sets) {
      auto vol = gr::load_volume(spec).value();
      const std::string name = short_name(spec);
      const std::string label = name + " " + res;
      log::info("render bench: ", label, " (", vol.dims[0], "x", vol.dims[1], "x", vol.dims[2], " ", to_string(vol.format),
                ")");
      auto renderer = gr::Renderer::create(ctx, vol, tf).value();
      auto fov = gr::FoveatedRenderer::create(ctx, renderer, mask).value();
      gr::RenderOptions ro;  // early termination and empty-space skipping on (defaults)
      ro.early_termination = true;
      ro.empty_space_skipping = true;
      gr::FoveatedOptions fo;
      fo.render = ro;
      fo.temporal = cfg.temporal;
      fo.count_rays = true;
      fo.coarse_periphery = cfg.coarse_periphery;
      fo.coarse_step = cfg.coarse_step;
      fo.step_start_deg = cfg.step_start_deg;
      fo.step_periphery_start_deg = cfg.step_periphery_start_deg;
      fo.coarse_termination_alpha = cfg.coarse_termination_alpha;
      fo.mid_termination_alpha = cfg.mid_termination_alpha;
      fo.mid_termination_from_deg = cfg.mid_termination_from_deg;
      const float aspect = static_cast<float>(w) / static_cast<float>(h);

      // Cameras and gazes for this data set and resolution.
      std::uniform_real_distribution<float> az(0.0f, 360.0f), el(-60.0f, 60.0f), zoom(0.6f, 1.0f);
      std::uniform_real_distribution<double> gxd(0.0, w), gyd(0.0, h);
      std::vector<Config> configs;
      gr::FoveatedQuality quality;
      gr::QualitySum fovea_content, central_content;  // pooled over the configurations
      std::vector<double> frame_ratio;
      bool images_written = false;
      {  // Warm-up: pipelines, caches, first-touch allocations.
        (void)renderer.render(gr::frame_box(vol.half_extent(), aspect), w, h, ro).value();
        (void)fov.render(gr::frame_box(vol.half_extent(), aspect), {w / 2.0, h / 2.0, true}, fo).value();
      }
      // Gazes from a recording: one list per data set and resolution, configuration i uses gaze i.
      std::vector<std::array<double, 2>> file_gazes;
      if (!cfg.gaze_file.empty()) {
        file_gazes = recording_gazes(cfg.gaze_file, mask.view, w, h,
                                     static_cast<std::size_t>(cfg.cameras) * static_cast<std::size_t>(cfg.gazes));
      }
      auto fo_shown = fo;  // the untimed frame that is scored and kept
      fo_shown.readback = true;
      fo_shown.render.count_samples = true;
      for (int c = 0; c < cfg.cameras; ++c) {
        gr::Camera cam = gr::frame_box(vol.half_extent(), aspect, az(rng), el(rng));
        cam.distance *= zoom(rng);
        // The regular image of this camera (untimed): the reference for quality and, for gazes on
        // content, where the data is.
        gr::RenderOptions rb = ro;
        rb.readback = true;
        rb.count_samples = true;  // untimed: counting writes host-visible memory
        auto reference_frame = renderer.render(cam, w, h, rb).value();
        ImageRGBA8 reference = std::move(reference_frame.image);
        const double samples_regular = reference_frame.stats.samples_per_ray;
        const std::vector<std::uint32_t> counts_regular =
            renderer.sample_counts(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
        const double lanes_regular = lane_efficiency_dense(counts_regular, w, h);
        const std::vector<std::size_t> content = content_pixels(reference);
        if (content.empty() && cfg.gaze_on == "content" && file_gazes.empty()) {
          log::warn("render bench: ", label, " camera ", c, " shows no content; its gazes fall back to uniform");
        }
        for (int g = 0; g < cfg.gazes; ++g) {
          Config k;
          k.camera = c;
          k.cam = cam;
          gr::GazeInput gaze{0, 0, true};  // a new gaze: a saccade away from the last one
          if (!file_gazes.empty()) {
            const auto& p = file_gazes[static_cast<std::size_t>(c * cfg.gazes + g)];
            gaze.x_px = p[0];
            gaze.y_px = p[1];
          } else if (cfg.gaze_on == "content" && !content.empty()) {
            std::uniform_int_distribution<std::size_t> pick(0, content.size() - 1);
            std::size_t i = content[pick(rng)];
            gaze.x_px = static_cast<double>(i % static_cast<std::size_t>(w)) + 0.5;
            gaze.y_px = static_cast<double>(i / static_cast<std::size_t>(w)) + 0.5;
          } else {
            gaze.x_px = gxd(rng);
            gaze.y_px = gyd(rng);
          }
          // Regular and foveated frames alternate, so the ratio of this configuration compares
          // frames taken side by side under the same machine load.
          std::vector<double> reg, ms, comp, ray, rec, tmp, gpu, other, ups;
          for (int f = 0; f < std::max(cfg.frames, cfg.regular_frames); ++f) {
            if (f < cfg.regular_frames) {
              auto rf = renderer.render(cam, w, h, ro).value();
              reg.push_back(rf.stats.cpu_ms);
            }
            if (f >= cfg.frames) continue;
            auto fr = fov.render(cam, gaze, fo).value();
            gaze.saccade = false;
            ms.push_back(fr.stats.cpu_ms);
            comp.push_back(fr.stats.compact_gpu_ms);
            ray.push_back(fr.stats.raycast_gpu_ms);
            rec.push_back(fr.stats.reconstruct_gpu_ms);
            tmp.push_back(fr.stats.temporal_gpu_ms);
            ups.push_back(fr.stats.upsample_gpu_ms);
            k.exact_fraction = static_cast<double>(fr.stats.exact_pixels) / (double(w) * h);
            gpu.push_back(fr.stats.frame_gpu_ms);
            other.push_back(fr.stats.cpu_ms - (fr.stats.compact_gpu_ms + fr.stats.raycast_gpu_ms +
                                               fr.stats.reconstruct_gpu_ms + fr.stats.temporal_gpu_ms +
                                               fr.stats.upsample_gpu_ms));
            k.rays = fr.stats.rays_cast;
            k.gaze_x = fr.stats.gaze_x;
            k.gaze_y = fr.stats.gaze_y;
          }
          k.regular_ms = median_of(reg);
          k.foveated_ms = median_of(ms);
          k.speedup = k.regular_ms / k.foveated_ms;
          k.compact_ms = median_of(comp);
          k.raycast_ms = median_of(ray);
          k.recon_ms = median_of(rec);
          k.temporal_ms = median_of(tmp);
          k.fov_gpu_ms = median_of(gpu);
          k.other_ms = median_of(other);
          k.upsample_ms = median_of(ups);
          // The image the viewer sees after these frames (untimed readback).
          auto shown = fov.render(cam, gaze, fo_shown).value();
          k.samples_regular = samples_regular;
          k.samples_foveated = shown.stats.samples_per_ray;
          k.lanes_regular = lanes_regular;
          {
            const std::vector<std::uint32_t> counts = renderer.sample_counts(shown.stats.rays_cast);
            k.lanes_foveated = lane_efficiency_list(counts);
            k.bands = sample_census(mask, k.gaze_x, k.gaze_y, w, h, counts, counts_regular);
          }
          auto q = gr::compare_foveated(shown.image, reference, mask.view, mask.acuity, k.gaze_x, k.gaze_y);
          quality.add(q);
          k.fovea_psnr = q.fovea.psnr_db();
          k.periphery_psnr = q.periphery.psnr_db();
          k.fovea_ssim = q.fovea.ssim();
          k.periphery_ssim = q.periphery.ssim();
          k.fwqi = q.fwqi();
          {
            auto cq = content_quality(shown.image, reference, mask.view, k.gaze_x, k.gaze_y);
            fovea_content.add(cq.fovea);
            central_content.add(cq.central);
            k.fovea_content_psnr = cq.fovea.psnr_db();
            k.central_content_psnr = cq.central.psnr_db();
          }
          // Mean step factor of the cast rays (from the mask and the acuity model; compare with
          // the counted samples per ray).
          {
            double sum = 0;
            std::size_t n = 0;
            for (std::size_t i = 0; i < mask.ray_count(); i += 7) {
              double x = mask.ray_x[i] + k.gaze_x - w, y = mask.ray_y[i] + k.gaze_y - h;
              if (x <= 0 || y <= 0 || x >= w || y >= h) continue;
              sum += gr::foveated_step_factor(mask.acuity, mask.view.eccentricity_deg(x, y, k.gaze_x, k.gaze_y),
                                              fo.step_start_deg, fo.step_periphery_start_deg);
              ++n;
            }
            k.mean_step = n ? sum / n : 1.0;
          }
          if (!images_written) {
            images_written = true;
            std::string stem = slug(name) + "-" + res;
            auto fo_sparse = fo;
            fo_sparse.sparse_only = true;
            fo_sparse.readback = true;
            auto sparse = fov.render(cam, gaze, fo_sparse).value();
            ImageRGBA8 marked = opaque(shown.image);
            mark_gaze(marked, k.gaze_x, k.gaze_y);
            (void)write_png(out_dir / (stem + "-regular.png"), opaque(reference));
            (void)write_png(out_dir / (stem + "-foveated.png"), marked);
            (void)write_png(out_dir / (stem + "-sparse.png"), opaque(sparse.image));
            (void)write_png(out_dir / (stem + "-diff.png"), diff_image(shown.image, reference));
          }
          csv << name << ',' << res << ',' << c << ',' << k.gaze_x << ',' << k.gaze_y << ',' << k.regular_ms << ','
              << k.foveated_ms << ',' << k.speedup << ',' << k.rays << ',' << k.rays / (double(w) * h) << ','
              << k.compact_ms << ',' << k.raycast_ms << ',' << k.recon_ms << ',' << k.temporal_ms << ',' << k.fov_gpu_ms
              << ',' << k.mean_step << ',' << k.fovea_psnr << ',' << k.periphery_psnr << ',' << k.fovea_ssim << ','
              << k.periphery_ssim << ',' << k.fwqi << ',' << k.samples_regular << ',' << k.samples_foveated << ','
              << k.other_ms << ',' << k.fovea_content_psnr << ',' << k.central_content_psnr << '\n';
          log::info("render bench: ", label, " camera ", c, " gaze (", k.gaze_x, ",", k.gaze_y, "): regular ",
                    k.regular_ms, " ms, foveated ", k.foveated_ms, " ms (raycast ", k.raycast_ms, ", recon ", k.recon_ms,
                    ", temporal ", k.temporal_ms, "), speedup ", k.speedup, ", ", k.rays, " rays, fovea on content ",
                    k.fovea_content_psnr, " dB, centre ", k.central_content_psnr, " dB");
          configs.push_back(k);
        }
      }
      auto collect = [&](auto field) {
        std::vector<double> v;
        for (const auto& k : configs) v.push_back(field(k));
        return v;
      };
      auto speedups = collect([](const Config& k) { return k.speedup; });
      Distribution sp = summarize(speedups);
      double reg_med = median_of(collect([](const Config& k) { return k.regular_ms; }));
      double fov_med = median_of(collect([](const Config& k) { return k.foveated_ms; }));
      double recon_med = median_of(collect([](const Config& k) { return k.recon_ms; }));
      double gpu_med = median_of(collect([](const Config& k) { return k.fov_gpu_ms; }));
      auto shares = collect([](const Config& k) { return k.fov_gpu_ms > 0 ? k.recon_ms / k.fov_gpu_ms : std::nan(""); });
      auto fractions = collect([&](const Config& k) { return k.rays / (double(w) * h); });
      auto fovea_psnrs = collect([](const Config& k) { return k.fovea_psnr; });
      auto finite_min = [](std::vector<double> v) {
        double m = std::nan("");
        for (double x : v)
          if (std::isfinite(x) && !(x >= m)) m = x;
        return m;
      };
      const double pass_compact = median_of(collect([](const Config& k) { return k.compact_ms; }));
      const double pass_raycast = median_of(collect([](const Config& k) { return k.raycast_ms; }));
      const double pass_temporal = median_of(collect([](const Config& k) { return k.temporal_ms; }));
      const double pass_other = median_of(collect([](const Config& k) { return k.other_ms; }));
      const double pass_upsample = median_of(collect([](const Config& k) { return k.upsample_ms; }));
      // The passes whose cost follows the pixel count: reconstruction, temporal smoothing and the
      // coarse periphery's upsampling, against the whole foveated frame (host time), per configuration.
      const double fixed_share = median_of(collect([](const Config& k) {
        return k.foveated_ms > 0 ? (k.recon_ms + k.temporal_ms + k.upsample_ms) / k.foveated_ms : std::nan("");
      }));
      csv_passes << series.size() << ",\"" << name << "\\n" << res << "\"," << pass_compact << ',' << pass_raycast << ','
                 << recon_med << ',' << pass_temporal << ',' << pass_upsample << ',' << pass_other << ',' << reg_med << '\n';
      nlohmann::json rings = nlohmann::json::array();
      for (std::size_t i = 0; i < quality.rings.size(); ++i) {
        const auto& r = quality.rings[i];
        if (r.pixels <= 0) continue;
        double ecc = (i + 0.5) * 2.5;
        rings.push_back({{"ecc_from_deg", i * 2.5}, {"ecc_to_deg", (i + 1) * 2.5}, {"psnr_db", num(r.psnr_db())},
                         {"ssim", num(r.ssim())}});
        csv_rings << series.size() << ',' << name << ' ' << res << ',' << series.size() << ',' << ecc << ','
                  << r.psnr_db() << ',' << r.ssim() << '\n';
      }
      csv_sets << series.size() << ",\"" << name << "\\n" << res << "\"," << sp.min << ',' << sp.p5 << ',' << sp.median
               << ',' << sp.p95 << ',' << sp.max << '\n';
      series.push_back(label);
      // Mean per frame over the configurations, per eccentricity band.
      nlohmann::json census = nlohmann::json::array();
      {
        double total = 0, total_regular = 0;
        for (const auto& k : configs)
          for (const auto& b : k.bands) {
            total += b.samples;
            total_regular += b.regular_samples;
          }
        for (std::size_t i = 0; i + 1 < kEccentricityBands.size(); ++i) {
          Config::Band sum;
          for (const auto& k : configs) {
            if (i >= k.bands.size()) continue;
            sum.rays += k.bands[i].rays;
            sum.samples += k.bands[i].samples;
            sum.lanes += k.bands[i].lanes;
            sum.pixels += k.bands[i].pixels;
            sum.regular_samples += k.bands[i].regular_samples;
          }
          const double nc = configs.empty() ? 1.0 : static_cast<double>(configs.size());
          const bool last = i + 2 == kEccentricityBands.size();
          census.push_back({{"ecc_from_deg", kEccentricityBands[i]},
                            {"ecc_to_deg", last ? nlohmann::json(nullptr) : nlohmann::json(kEccentricityBands[i + 1])},
                            {"rays", sum.rays / nc},
                            {"samples", sum.samples / nc},
                            {"samples_per_ray", num(sum.rays > 0 ? sum.samples / sum.rays : std::nan(""))},
                            {"sample_share", num(total > 0 ? sum.samples / total : std::nan(""))},
                            {"lane_efficiency", num(sum.lanes > 0 ? sum.samples / sum.lanes : std::nan(""))},
                            {"pixels", sum.pixels / nc},
                            {"regular_samples", sum.regular_samples / nc},
                            {"regular_sample_share", num(total_regular > 0 ? sum.regular_samples / total_regular : std::nan(""))}});
        }
      }
      nlohmann::json entry = {
          {"dataset", name},
          {"source", spec},
          {"gaze_on", gaze_on},
          {"dims", {vol.dims[0], vol.dims[1], vol.dims[2]}},
          {"voxel_format", to_string(vol.format)},
          {"empty_block_fraction", renderer.empty_block_fraction()},
          {"resolution", res},
          {"configurations", configs.size()},
          {"speedup", {{"min", sp.min}, {"p5", sp.p5}, {"median", sp.median}, {"p95", sp.p95}, {"max", sp.max},
                       {"mean", sp.mean}}},
          {"regular_ms_median", reg_med},
          {"foveated_ms_median", fov_med},
          {"fps_regular", 1000.0 / reg_med},
          {"fps_foveated", 1000.0 / fov_med},
          {"ray_fraction", median_of(fractions)},
          {"ray_fraction_range", {*std::min_element(fractions.begin(), fractions.end()),
                                  *std::max_element(fractions.begin(), fractions.end())}},
          {"samples_per_ray", num(median_of(collect([](const Config& k) { return k.samples_foveated; })))},
          {"samples_per_ray_regular", num(median_of(collect([](const Config& k) { return k.samples_regular; })))},
          {"sample_fraction", num(median_of(collect([&](const Config& k) {
             return k.samples_regular > 0 ? k.samples_foveated * k.rays / (k.samples_regular * double(w) * h) : std::nan("");
           })))},
          {"lane_efficiency", num(median_of(collect([](const Config& k) { return k.lanes_foveated; })))},
          {"lane_efficiency_regular", num(median_of(collect([](const Config& k) { return k.lanes_regular; })))},
          {"mean_step_factor", median_of(collect([](const Config& k) { return k.mean_step; }))},
          {"compact_ms_median", median_of(collect([](const Config& k) { return k.compact_ms; }))},
          {"raycast_ms_median", median_of(collect([](const Config& k) { return k.raycast_ms; }))},
          {"recon_ms_median", recon_med},
          {"temporal_ms_median", median_of(collect([](const Config& k) { return k.temporal_ms; }))},
          {"foveated_gpu_ms_median", gpu_med},
          {"recon_share_median", num(median_of(shares))},
          {"foveal_psnr_db", num(quality.fovea.psnr_db())},
          {"foveal_ssim", num(quality.fovea.ssim())},
          {"peripheral_psnr_db", num(quality.periphery.psnr_db())},
          {"peripheral_ssim", num(quality.periphery.ssim())},
          {"fwqi", num(quality.fwqi())},
          {"foveal_psnr_db_min", num(*std::min_element(fovea_psnrs.begin(), fovea_psnrs.end()))},
          {"foveal_psnr_content_db", num(fovea_content.psnr_db())},
          {"central_psnr_content_db", num(central_content.psnr_db())},
          {"foveal_psnr_content_db_min", num(finite_min(collect([](const Config& k) { return k.fovea_content_psnr; })))},
          {"central_psnr_content_db_min", num(finite_min(collect([](const Config& k) { return k.central_content_psnr; })))},
          {"configurations_with_foveal_content", std::count_if(configs.begin(), configs.end(), [](const Config& k) {
             return std::isfinite(k.fovea_content_psnr);
           })},
          {"passes_ms", {{"compact", num(pass_compact)}, {"raycast", num(pass_raycast)}, {"reconstruct", num(recon_med)},
                         {"temporal", num(pass_temporal)}, {"upsample", num(pass_upsample)},
                         {"other", num(pass_other)}}},
          {"exact_fraction_median", num(median_of(collect([](const Config& k) { return k.exact_fraction; })))},
          {"fixed_share_median", num(fixed_share)},  // (reconstruction + temporal) / foveated frame time
          {"quality_by_eccentricity", rings},
          {"samples_by_eccentricity", census},
          {"images", {{"regular", (out_dir / (slug(name) + "-" + res + "-regular.png")).string()},
                      {"foveated", (out_dir / (slug(name) + "-" + res + "-foveated.png")).string()},
                      {"sparse", (out_dir / (slug(name) + "-" + res + "-sparse.png")).string()},
                      {"diff", (out_dir / (slug(name) + "-" + res + "-diff.png")).string()}}},
      };
      results.push_back(entry);
      std::printf("%-24s %-9s speedup min %5.2f p5 %5.2f median %5.2f p95 %5.2f max %5.2f | %6.2f / %6.2f fps | rays "
                  "%.2f%% | samples/ray %.1f (regular %.1f) | recon %.2f ms (%.1f%%) | temporal %.2f ms | fovea %.1f dB SSIM %.3f | "
                  "content: fovea %.1f dB, centre %.1f dB | periphery SSIM %.3f | FWQI %.3f\n",
                  name.c_str(), res.c_str(), sp.min, sp.p5, sp.median, sp.p95, sp.max, 1000.0 / reg_med, 1000.0 / fov_med,
                  100.0 * median_of(fractions), median_of(collect([](const Config& k) { return k.samples_foveated; })),
                  median_of(collect([](const Config& k) { return k.samples_regular; })), recon_med, 100.0 * median_of(shares), pass_temporal, quality.fovea.psnr_db(),
                  quality.fovea.ssim(), fovea_content.psnr_db(), central_content.psnr_db(), quality.periphery.ssim(),
                  quality.fwqi());
      std::fflush(stdout);
    }
  }

  fs::path sets_csv = out_dir / "speedup.csv", rings_csv = out_dir / "quality_by_eccentricity.csv";
  fs::path passes_csv = out_dir / "passes.csv";
  (void)write_text_atomic(sets_csv, csv_sets.str());
  (void)write_text_atomic(passes_csv, csv_passes.str());
  (void)write_text_atomic(rings_csv, csv_rings.str());
  if (auto s = write_text_atomic(csv_path, csv.str()); !s) throw ErrorException(s.error());
  if (cfg.plots) {
    if (auto s = write_plots(out_dir, sets_csv.string(), rings_csv.string(), passes_csv.string(), series); !s) {
      log::warn("render bench: plots: ", s.error().message);
    }
  }
  const bool mid_on = cfg.mid_termination_alpha >= 0 && cfg.mid_termination_from_deg >= 0;
  nlohmann::json cfg_json = {
      {"resolutions", nlohmann::json::array()},
      {"volumes", sets},
      {"transfer_function", cfg.tf},
      {"cameras", cfg.cameras},
      {"gazes", cfg.gazes},
      {"frames", cfg.frames},
      {"regular_frames", cfg.regular_frames},
      {"seed", cfg.seed},
      {"temporal", cfg.temporal},
      {"coarse_periphery", cfg.coarse_periphery},
      {"coarse_step", cfg.coarse_step},
      {"passes",
       "reconstruct = the coarse grid (+ the exact region when temporal smoothing is off; the raycaster writes the colours "
       "in mask order, so there is no scatter pass since session 9); temporal = the exact "
       "region's reconstruction and temporal mean in one pass; upsample = the coarse grid interpolated onto the pixels "
       "outside the exact region (a compute pass since session 5, before it a blit over every pixel)"},
      {"mar_samples", mar_samples_used},
      {"density_floor", cfg.density_floor},
      {"step_start_deg", step_start_used},
      {"step_periphery_start_deg", cfg.step_periphery_start_deg},
      {"early_termination", true},
      {"termination_alpha", rounded_alpha_or_null(gr::RenderOptions{}.termination_alpha)},
      {"coarse_termination_alpha", rounded_alpha_or_null(cfg.coarse_termination_alpha)},
      // The fovea's outer band (null: off, as when either option is negative).
      {"mid_termination_alpha", mid_on ? rounded_alpha_or_null(cfg.mid_termination_alpha) : nlohmann::json(nullptr)},
      {"mid_termination_from_deg", mid_on ? nlohmann::json(cfg.mid_termination_from_deg) : nlohmann::json(nullptr)},
      {"empty_space_skipping", true},
      {"shading", true},
      {"timing", "host wall time from submit to fence per frame (both modes), median of the frames of a configuration; "
                 "every configuration times its own regular_frames regular frames, each right before one of its foveated "
                 "frames, so each speedup is one pair measured side by side"},
      {"gaze_on", gaze_on},
      {"gaze_file", cfg.gaze_file},
      {"content_alpha", kContentAlpha},
      {"cameras_protocol", "azimuth uniform 0-360 deg, elevation uniform -60..60 deg, distance 0.6-1.0 x the "
                           "distance at which the bounding sphere fits the screen, target at the centre"},
      {"gazes_protocol", gaze_on == "content"
                             ? "uniform over the pixels where the camera's regular image shows content (opacity >= "
                               "content_alpha / 255); each new gaze counts as a saccade (temporal history restarts)"
                         : gaze_on == "uniform"
                             ? "uniform over the screen; each new gaze counts as a saccade (temporal history restarts)"
                             : "from the recording gaze_file, evenly spaced over its valid samples on the viewport; "
                               "each new gaze counts as a saccade"},
      {"display", "24\" 1920x1080 monitor at 60 cm (the thesis' set-up), the viewport centred on it"},
      {"mask_cache", cache.string()},
  };
  for (const auto& s : sizes) cfg_json["resolutions"].push_back(std::to_string(s[0]) + "x" + std::to_string(s[1]));
  nlohmann::json doc = {
      {"benchmark", "render"},
      {"commit", build_commit()},
      {"commit_dirty", build_commit_dirty()},
      {"machine", to_json(describe_machine())},
      {"device", ctx.info().name},
      {"device_is_cpu", ctx.info().is_cpu()},
      {"load_average_start", load_at_start},
      {"load_average_end", load_average()},
      {"config", cfg_json},
      {"datasets", results},
      {"csv", csv_path.string()},
      {"images_dir", out_dir.string()},
      {"plots", {(out_dir / "speedup.png").string(), (out_dir / "quality.png").string(), (out_dir / "passes.png").string()}},
  };
  if (auto s = write_json_atomic(json_path, doc); !s) throw ErrorException(s.error());
  std::printf("JSON: %s\nCSV: %s\nimages and plots: %s\n", json_path.string().c_str(), csv_path.string().c_str(),
              out_dir.string().c_str());
  return 0;
}

}  // namespace

Body add_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "foveated vs regular raycasting: speedup, rays, reconstruction time, quality");
  auto cfg = std::make_shared<RenderBenchConfig>();
  cmd->add_option("--resolution", cfg->resolutions, "WIDTHxHEIGHT, repeatable (default: 512x512 and 1024x1024)");
  cmd->add_option("--volume", cfg->volumes,
                  "volume file or synthetic:<kind>[:<size>], repeatable (default: mandelbulb:256, highfreq:128, "
                  "mricron ch2better)");
  cmd->add_option("--tf", cfg->tf, "transfer function preset or file")->capture_default_str();
  cmd->add_option("--cameras", cfg->cameras, "random cameras per data set")->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--gazes", cfg->gazes, "random gazes per camera")->capture_default_str()->check(CLI::Range(1, 100000));
  cmd->add_option("--frames", cfg->frames, "frames per configuration (median)")->capture_default_str()->check(CLI::Range(1, 1000));
  cmd->add_option("--regular-frames", cfg->regular_frames,
                  "regular frames per configuration (median), each right before one of its foveated frames")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--seed", cfg->seed, "random seed (cameras, gazes, mask)")->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  cmd->add_option("--json", cfg->json_path, "JSON report")->capture_default_str();
  cmd->add_option("--csv", cfg->csv_path, "per-configuration CSV (default: beside the JSON)");
  cmd->add_option("--out-dir", cfg->out_dir, "images and plots (default: <json stem>-images beside the JSON)");
  cmd->add_option("--mask-cache", cfg->mask_cache, "sampling mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  cmd->add_option("--gaze-on", cfg->gaze_on,
                  "where the gazes land: content (pixels of the regular image that show the data) or uniform (the "
                  "whole screen, the thesis' protocol)")
      ->capture_default_str()
      ->check(CLI::IsMember({"content", "uniform"}));
  cmd->add_option("--gaze", cfg->gaze_file,
                  "gazes from a recording (Tobii, EyeLink ASC, Pupil, gazecast CSV), mapped onto the viewport; "
                  "replaces --gaze-on")
      ->check(CLI::ExistingFile);
  cmd->add_option("--mar-samples", cfg->mar_samples,
                  "cap the mask's density at (K pixel / MAR(e))^2, K samples per minimum angle of resolution "
                  "(0: no cap, the whole fovea at one ray per pixel)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--density-floor", cfg->density_floor, "the mask's least density (rays per pixel)")
      ->capture_default_str()
      ->check(CLI::Range(1e-4, 1.0));
  cmd->add_option("--step-start-deg", cfg->step_start_deg,
                  "eccentricity where the step factor starts to grow (-1: the fovea's edge)")
      ->capture_default_str();
  cmd->add_option("--step-periphery-start-deg", cfg->step_periphery_start_deg,
                  "beyond the fovea's edge, steps at least as coarse as a start at this eccentricity gives (-1: no "
                  "such floor)")
      ->capture_default_str();
  cmd->add_option("--coarse-termination-alpha", cfg->coarse_termination_alpha,
                  "foveated rays with a step factor above 1 (beyond the fovea's edge) stop at this accumulated "
                  "alpha instead of 0.99 (-1: off, every ray at 0.99)")
      ->capture_default_str()
      ->check(CLI::Range(-1.0f, 1.0f));
  cmd->add_option("--mid-termination-alpha", cfg->mid_termination_alpha,
                  "foveated rays with step factor 1 from --mid-termination-from-deg outwards (the fovea's outer "
                  "band) stop at this accumulated alpha instead of 0.99 (-1: off)")
      ->capture_default_str()
      ->check(CLI::Range(-1.0f, 1.0f));
  cmd->add_option("--mid-termination-from-deg", cfg->mid_termination_from_deg,
                  "where --mid-termination-alpha starts (eccentricity, deg; -1: off)")
      ->capture_default_str();
  cmd->add_flag("!--no-coarse-periphery", cfg->coarse_periphery,
                "reconstruct every pixel exactly (no coarse grid in the far periphery)");
  cmd->add_option("--coarse-step", cfg->coarse_step, "pixels per coarse grid point in each axis (4 or 8)")
      ->capture_default_str()
      ->check(CLI::IsMember({4, 8}));
  cmd->add_flag("!--no-temporal", cfg->temporal, "foveated frames without temporal smoothing");
  cmd->add_flag("!--no-plots", cfg->plots, "skip the gnuplot PNGs");
  return [cfg] { return run(*cfg); };
}

}  // namespace gazecast::bench
