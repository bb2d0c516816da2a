// gazecast-stipple: builds the sampling mask (ray origins + natural-neighbour weights) for one
// screen size, display geometry and acuity model, and reports what it built.
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace fov = gazecast::foveation;
namespace st = gazecast::stippling;

namespace {

struct Config {
  st::StippleConfig stipple;
  int display_w = 1920, display_h = 1080;
  double diagonal_inch = 24.0;
  double distance_m = 0.60;
  std::string acuity_model = "gaussian";
  std::string out_path;
  std::string stats_path;
  std::string preview_dir;
  bool quiet = false;
};

int run(Config& c) {
  c.stipple.display = fov::Display::from_diagonal(c.display_w, c.display_h, c.diagonal_inch, c.distance_m);
  if (!fov::parse_acuity_model(c.acuity_model, c.stipple.acuity.model))
    throw gazecast::ErrorException({"unknown acuity model '" + c.acuity_model + "'"});
  c.stipple.progress = !c.quiet;
  const auto t_start = std::chrono::steady_clock::now();
  auto since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  auto built = st::build_sampling_mask(c.stipple);
  if (!built) throw gazecast::ErrorException(built.error());
  st::StippleOutput& out = built.value();
  auto& s = out.stats;
  s["build_seconds"] = s["seconds"];
  if (!c.out_path.empty()) {
    const auto t0 = std::chrono::steady_clock::now();
    if (auto r = st::save_sampling_mask(c.out_path, out.mask); !r) throw gazecast::ErrorException(r.error());
    s["stage_seconds"]["write"] = since(t0);
  }
  if (!c.preview_dir.empty()) {
    const auto t0 = std::chrono::steady_clock::now();
    if (auto r = st::write_previews(out, c.preview_dir, c.stipple.threads); !r) throw gazecast::ErrorException(r.error());
    s["stage_seconds"]["preview"] = since(t0);
  }
  // `seconds`: everything from the start of the build to the last file but the stats.
  s["seconds"] = since(t_start);
  if (!c.stats_path.empty()) {
    if (auto r = gazecast::write_json_atomic(c.stats_path, s); !r) throw gazecast::ErrorException(r.error());
  }
  if (!c.quiet) {
    std::printf("gazecast-stipple: %dx%d screen, %dx%d mask\n", c.stipple.screen_width, c.stipple.screen_height,
                out.mask.mask_width, out.mask.mask_height);
    std::printf("  rays            %zu (target %.0f), %zu on screen = %.2f%% of the screen's pixels (centred gaze)\n",
                out.mask.ray_count(), s["target_rays"].get<double>(), s["rays_on_screen"].get<std::size_t>(),
                100.0 * s["rays_on_screen_fraction"].get<double>());
    std::printf("  fovea           %.3f rays per pixel within %.1f deg\n", s["fovea_rays_per_pixel"].get<double>(),
                s["fovea_radius_deg"].get<double>());
    std::printf("  LBG             %d iterations, %s\n", s["iterations"].get<int>(),
                s["converged"].get<bool>() ? "converged (ray count stable)" : "NOT converged (iteration limit)");
    std::printf("  neighbours      up to %d per pixel; %d slots, largest dropped weight %.4f (total %.4f)\n",
                s["neighbours_max"].get<int>(), out.mask.slots, s["max_dropped_weight"].get<double>(),
                s["max_dropped_weight_total"].get<double>());
    std::printf("  GPU memory      %.1f MiB neighbours+weights (%d index + %d weight bits per slot)\n",
                s["weights_gpu_bytes"].get<double>() / (1024.0 * 1024.0), out.mask.index_bits, out.mask.weight_bits);
    std::printf("  time            %.2f s:", s["seconds"].get<double>());
    for (auto it = s["stage_seconds"].begin(); it != s["stage_seconds"].end(); ++it)
      std::printf(" %s %.2f", it.key().c_str(), it.value().get<double>());
    std::printf("\n");
    if (!c.out_path.empty()) std::printf("  mask            %s\n", c.out_path.c_str());
  }
  return gazecast::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Config c;
  auto& sc = c.stipple;
  CLI::App app{"Build a foveated sampling mask: weighted LBG ray origins in Morton order and natural-neighbour "
               "weights for every pixel of a 2W x 2H mask",
               "gazecast-stipple"};
  app.set_config("--config", "", "Read options from a TOML/INI file (keys are the long option names)");
  app.add_option("--width", sc.screen_width, "Screen (viewport) width in pixels")->capture_default_str()->check(CLI::Range(4, 32767));
  app.add_option("--height", sc.screen_height, "Screen (viewport) height in pixels")->capture_default_str()->check(CLI::Range(4, 32767));
  app.add_option("--out", c.out_path, "Mask file to write");
  app.add_option("--stats", c.stats_path, "Write statistics (rays, coverage, times per stage) as JSON");
  app.add_option("--preview", c.preview_dir, "Write PNG previews (density, Voronoi cells, Morton path, neighbours) here");
  app.add_option("--display-width", c.display_w, "Display width in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--display-height", c.display_h, "Display height in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--diagonal", c.diagonal_inch, "Display diagonal in inches")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--distance", c.distance_m, "Viewing distance in metres")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--acuity", c.acuity_model, "Acuity model: gaussian, linear-mar or geisler-perry")->capture_default_str();
  app.add_option("--user-scale", sc.acuity.user_scale, "Per-user acuity scale (1 = average adult under 50)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--fovea-radius", sc.acuity.fovea_radius_deg, "Gaussian model: fovea radius in degrees")->capture_default_str();
  app.add_option("--sigma", sc.acuity.gaussian_sigma_deg, "Gaussian model: fall-off sigma in degrees")->capture_default_str();
  app.add_option("--density-floor", sc.acuity.density_floor, "Lowest density (rays per pixel)")->capture_default_str();
  app.add_option("--seed", sc.seed, "Random seed of the LBG start")->capture_default_str();
  app.add_option("--rays", sc.target_rays, "Target ray count on the mask (0: integral of Phi, one ray per pixel in the fovea)")
      ->capture_default_str()->check(CLI::NonNegativeNumber);
  app.add_option("--eps0", sc.eps0, "LBG hysteresis eps0")->capture_default_str();
  app.add_option("--eps-delta", sc.eps_delta, "LBG hysteresis growth per iteration")->capture_default_str();
  app.add_option("--max-iterations", sc.max_iterations, "LBG iteration limit")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--slots", sc.slots, "Neighbour slots per pixel (0: fewest within --max-drop)")->capture_default_str();
  app.add_option("--max-slots", sc.max_slots, "Most neighbour slots auto may choose")->capture_default_str();
  app.add_option("--max-drop", sc.max_drop, "Auto slots: largest weight total a pixel may lose")->capture_default_str();
  app.add_option("--threads", sc.threads, "Worker threads")->capture_default_str()->check(CLI::Range(1, 256));
  app.add_flag("--quiet", c.quiet, "No progress bars and no summary");
  gazecast::add_log_level_option(app);
  return gazecast::run_app(app, argc, argv, [&] { return run(c); });
}
