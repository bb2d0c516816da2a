// gazecast-bench render: the speedup of foveated over regular raycasting (issue 8), the thesis'
// protocol (METHOD.md section 5) scaled to this machine. Per data set and resolution: random
// cameras around the volume (distance from "fits the screen" inward, target at the centre) x
// random gazes on screen x frames per configuration, the median frame time per configuration.
// The regular frame does not depend on the gaze, so each camera's regular median serves all
// its gazes; both modes run in the same process on the same device with the same options
// (early termination and empty-space skipping on). Quality: the foveated image against the
// regular one of the same camera, in the fovea (2.5 deg), the periphery and per ring.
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
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/foveated_quality.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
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
  std::uint32_t seed = 1;
  std::string device = "auto";
  std::string json_path = "render.json";
  std::string csv_path;   // default: beside the JSON
  std::string out_dir;    // images and plots; default: <json stem>-images beside the JSON
  std::string mask_cache; // default: renderer::default_mask_cache_dir()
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
  std::uint32_t rays = 0;
  double mean_step = 1;
  double samples_regular = 0, samples_foveated = 0;  // mean volume samples per ray cast (untimed frames)
  double fovea_psnr = 0, periphery_psnr = 0, fovea_ssim = 0, periphery_ssim = 0, fwqi = 0;
};

std::string short_name(const std::string& spec) {
  if (spec.rfind("synthetic:", 0) == 0) return spec.substr(10);
  std::string s = fs::path(spec).filename().string();
  for (const char* ext : {".nii.gz", ".nii", ".mhd", ".mha", ".dat"}) {
    std::string e(ext);
    if (s.size() > e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0) return s.substr(0, s.size() - e.size());
  }
  return s;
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
                   const std::vector<std::string>& series) {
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
         "foveal_ssim,peripheral_ssim,fwqi,samples_per_ray_regular,samples_per_ray\n";
  std::ostringstream csv_sets, csv_rings;
  csv_sets << "series,dataset,min,p5,median,p95,max\n";
  csv_rings << "series,dataset,index,ecc_deg,psnr_db,ssim\n";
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
    auto mask = gr::cached_sampling_mask(sc, cache, &built).value();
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
      const float aspect = static_cast<float>(w) / static_cast<float>(h);

      // Cameras and gazes for this data set and resolution.
      std::uniform_real_distribution<float> az(0.0f, 360.0f), el(-60.0f, 60.0f), zoom(0.6f, 1.0f);
      std::uniform_real_distribution<double> gxd(0.0, w), gyd(0.0, h);
      std::vector<Config> configs;
      gr::FoveatedQuality quality;
      std::vector<double> frame_ratio;
      bool images_written = false;
      {  // Warm-up: pipelines, caches, first-touch allocations.
        (void)renderer.render(gr::frame_box(vol.half_extent(), aspect), w, h, ro).value();
        (void)fov.render(gr::frame_box(vol.half_extent(), aspect), {w / 2.0, h / 2.0, true}, fo).value();
      }
      for (int c = 0; c < cfg.cameras; ++c) {
        gr::Camera cam = gr::frame_box(vol.half_extent(), aspect, az(rng), el(rng));
        cam.distance *= zoom(rng);
        std::vector<double> reg;
        for (int f = 0; f < cfg.frames; ++f) {
          auto fr = renderer.render(cam, w, h, ro).value();
          reg.push_back(fr.stats.cpu_ms);
        }
        double regular_ms = median_of(reg);
        gr::RenderOptions rb = ro;
        rb.readback = true;
        rb.count_samples = true;  // untimed: counting writes host-visible memory
        auto reference_frame = renderer.render(cam, w, h, rb).value();
        ImageRGBA8 reference = std::move(reference_frame.image);
        const double samples_regular = reference_frame.stats.samples_per_ray;
        for (int g = 0; g < cfg.gazes; ++g) {
          Config k;
          k.camera = c;
          k.cam = cam;
          gr::GazeInput gaze{gxd(rng), gyd(rng), true};  // a new gaze: a saccade away from the last one
          std::vector<double> ms, comp, ray, rec, tmp, gpu;
          for (int f = 0; f < cfg.frames; ++f) {
            auto fr = fov.render(cam, gaze, fo).value();
            gaze.saccade = false;
            ms.push_back(fr.stats.cpu_ms);
            comp.push_back(fr.stats.compact_gpu_ms);
            ray.push_back(fr.stats.raycast_gpu_ms);
            rec.push_back(fr.stats.reconstruct_gpu_ms);
            tmp.push_back(fr.stats.temporal_gpu_ms);
            gpu.push_back(fr.stats.frame_gpu_ms);
            k.rays = fr.stats.rays_cast;
            k.gaze_x = fr.stats.gaze_x;
            k.gaze_y = fr.stats.gaze_y;
          }
          k.regular_ms = regular_ms;
          k.foveated_ms = median_of(ms);
          k.speedup = k.regular_ms / k.foveated_ms;
          k.compact_ms = median_of(comp);
          k.raycast_ms = median_of(ray);
          k.recon_ms = median_of(rec);
          k.temporal_ms = median_of(tmp);
          k.fov_gpu_ms = median_of(gpu);
          // The image the viewer sees after these frames (untimed readback).
          auto shown = fov.render(cam, gaze, [&] {
                             auto o = fo;
                             o.readback = true;
                             o.render.count_samples = true;
                             return o;
                           }()).value();
          k.samples_regular = samples_regular;
          k.samples_foveated = shown.stats.samples_per_ray;
          auto q = gr::compare_foveated(shown.image, reference, mask.view, mask.acuity, k.gaze_x, k.gaze_y);
          quality.add(q);
          k.fovea_psnr = q.fovea.psnr_db();
          k.periphery_psnr = q.periphery.psnr_db();
          k.fovea_ssim = q.fovea.ssim();
          k.periphery_ssim = q.periphery.ssim();
          k.fwqi = q.fwqi();
          // Mean step factor of the cast rays (from the mask and the acuity model; compare with
          // the counted samples per ray).
          {
            double sum = 0;
            std::size_t n = 0;
            for (std::size_t i = 0; i < mask.ray_count(); i += 7) {
              double x = mask.ray_x[i] + k.gaze_x - w, y = mask.ray_y[i] + k.gaze_y - h;
              if (x <= 0 || y <= 0 || x >= w || y >= h) continue;
              sum += foveation::step_factor(mask.acuity, mask.view.eccentricity_deg(x, y, k.gaze_x, k.gaze_y));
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
              << k.periphery_ssim << ',' << k.fwqi << ',' << k.samples_regular << ',' << k.samples_foveated << '\n';
          log::info("render bench: ", label, " camera ", c, " gaze (", k.gaze_x, ",", k.gaze_y, "): regular ",
                    k.regular_ms, " ms, foveated ", k.foveated_ms, " ms, speedup ", k.speedup, ", ", k.rays, " rays");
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
      nlohmann::json entry = {
          {"dataset", name},
          {"source", spec},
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
          {"quality_by_eccentricity", rings},
          {"images", {{"regular", (out_dir / (slug(name) + "-" + res + "-regular.png")).string()},
                      {"foveated", (out_dir / (slug(name) + "-" + res + "-foveated.png")).string()},
                      {"sparse", (out_dir / (slug(name) + "-" + res + "-sparse.png")).string()},
                      {"diff", (out_dir / (slug(name) + "-" + res + "-diff.png")).string()}}},
      };
      results.push_back(entry);
      std::printf("%-24s %-9s speedup min %5.2f p5 %5.2f median %5.2f p95 %5.2f max %5.2f | %6.2f / %6.2f fps | rays "
                  "%.2f%% | samples/ray %.1f (regular %.1f) | recon %.2f ms (%.1f%%) | fovea %.1f dB SSIM %.3f | periphery SSIM %.3f | "
                  "FWQI %.3f\n",
                  name.c_str(), res.c_str(), sp.min, sp.p5, sp.median, sp.p95, sp.max, 1000.0 / reg_med, 1000.0 / fov_med,
                  100.0 * median_of(fractions), median_of(collect([](const Config& k) { return k.samples_foveated; })),
                  median_of(collect([](const Config& k) { return k.samples_regular; })), recon_med, 100.0 * median_of(shares), quality.fovea.psnr_db(),
                  quality.fovea.ssim(), quality.periphery.ssim(), quality.fwqi());
      std::fflush(stdout);
    }
  }

  fs::path sets_csv = out_dir / "speedup.csv", rings_csv = out_dir / "quality_by_eccentricity.csv";
  (void)write_text_atomic(sets_csv, csv_sets.str());
  (void)write_text_atomic(rings_csv, csv_rings.str());
  if (auto s = write_text_atomic(csv_path, csv.str()); !s) throw ErrorException(s.error());
  if (cfg.plots) {
    if (auto s = write_plots(out_dir, sets_csv.string(), rings_csv.string(), series); !s) {
      log::warn("render bench: plots: ", s.error().message);
    }
  }
  nlohmann::json cfg_json = {
      {"resolutions", nlohmann::json::array()},
      {"volumes", sets},
      {"transfer_function", cfg.tf},
      {"cameras", cfg.cameras},
      {"gazes", cfg.gazes},
      {"frames", cfg.frames},
      {"seed", cfg.seed},
      {"temporal", cfg.temporal},
      {"early_termination", true},
      {"empty_space_skipping", true},
      {"shading", true},
      {"timing", "host wall time from submit to fence per frame (both modes), median of the frames of a configuration; "
                 "the regular median of a camera serves all its gazes (the regular frame ignores the gaze)"},
      {"cameras_protocol", "azimuth uniform 0-360 deg, elevation uniform -60..60 deg, distance 0.6-1.0 x the "
                           "distance at which the bounding sphere fits the screen, target at the centre"},
      {"gazes_protocol", "uniform over the screen; each new gaze counts as a saccade (temporal history restarts)"},
      {"display", "24\" 1920x1080 monitor at 60 cm (the thesis' set-up), the viewport centred on it"},
      {"mask_cache", cache.string()},
  };
  for (const auto& s : sizes) cfg_json["resolutions"].push_back(std::to_string(s[0]) + "x" + std::to_string(s[1]));
  nlohmann::json doc = {
      {"benchmark", "render"},
      {"machine", to_json(describe_machine())},
      {"device", ctx.info().name},
      {"device_is_cpu", ctx.info().is_cpu()},
      {"load_average_start", load_at_start},
      {"load_average_end", load_average()},
      {"config", cfg_json},
      {"datasets", results},
      {"csv", csv_path.string()},
      {"images_dir", out_dir.string()},
      {"plots", {(out_dir / "speedup.png").string(), (out_dir / "quality.png").string()}},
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
  cmd->add_option("--seed", cfg->seed, "random seed (cameras, gazes, mask)")->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  cmd->add_option("--json", cfg->json_path, "JSON report")->capture_default_str();
  cmd->add_option("--csv", cfg->csv_path, "per-configuration CSV (default: beside the JSON)");
  cmd->add_option("--out-dir", cfg->out_dir, "images and plots (default: <json stem>-images beside the JSON)");
  cmd->add_option("--mask-cache", cfg->mask_cache, "sampling mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  cmd->add_flag("!--no-temporal", cfg->temporal, "foveated frames without temporal smoothing");
  cmd->add_flag("!--no-plots", cfg->plots, "skip the gnuplot PNGs");
  return [cfg] { return run(*cfg); };
}

}  // namespace gazecast::bench
