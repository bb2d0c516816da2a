// gazecast-foveation: a report of what the foveation model asks for on a display: pixels per
// degree, eccentricities, ray budgets per acuity model, step factors and a wall QP map.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace fov = gazecast::foveation;

namespace {

struct Config {
  int display_w = 1920, display_h = 1080;
  double diagonal_inch = 24.0;
  double distance_m = 0.60;
  int viewport_w = 1024, viewport_h = 1024;
  double user_scale = 1.0;
  std::string json_path;
  std::string png_path;
};

nlohmann::json model_report(const fov::View& view, fov::AcuityParams acuity, fov::AcuityModel model) {
  acuity.model = model;
  double cx = 0.5 * view.width_px, cy = 0.5 * view.height_px;
  double rays = fov::expected_rays_on_viewport(view, acuity, cx, cy);
  double pixels = static_cast<double>(view.width_px) * view.height_px;
  double fovea = fov::mean_density_within(view, acuity, cx, cy, 2.5);
  return {{"model", fov::to_string(model)},
          {"rays_on_screen", rays},
          {"rays_on_screen_fraction", rays / pixels},
          {"fovea_rays_per_pixel", fovea}};
}

gazecast::ImageRGBA8 density_preview(const fov::View& view, const fov::AcuityParams& acuity) {
  auto map = fov::density_map(view, acuity, view.width_px, view.height_px, 0.5 * view.width_px, 0.5 * view.height_px);
  gazecast::ImageRGBA8 img(map.width, map.height);
  for (int y = 0; y < map.height; ++y)
    for (int x = 0; x < map.width; ++x) {
      std::uint8_t rgb[3];
      gazecast::colormap_viridis(map.at(x, y), rgb);
      img.set(x, y, rgb[0], rgb[1], rgb[2]);
    }
  return img;
}

int run(const Config& c) {
  auto display = fov::Display::from_diagonal(c.display_w, c.display_h, c.diagonal_inch, c.distance_m);
  if (!display.valid()) throw gazecast::ErrorException({"display geometry is not valid"});
  auto view = fov::View::centred(display, c.viewport_w, c.viewport_h);
  fov::AcuityParams acuity;
  acuity.user_scale = c.user_scale;

  double cx = 0.5 * view.width_px, cy = 0.5 * view.height_px;
  nlohmann::json report;
  report["display"] = {{"width_px", display.width_px}, {"height_px", display.height_px},
                       {"width_m", display.width_m},   {"height_m", display.height_m},
                       {"distance_m", display.distance_m}, {"pixels_per_degree", display.pixels_per_degree()}};
  report["viewport"] = {{"width_px", view.width_px}, {"height_px", view.height_px},
                        {"corner_eccentricity_deg", view.eccentricity_deg(0, 0, cx, cy)},
                        {"edge_eccentricity_deg", view.eccentricity_deg(0, cy, cx, cy)}};
  std::printf("gazecast foveation report\n");
  std::printf("  display   %dx%d px, %.3f x %.3f m, %.2f m away: %.2f px/deg\n", display.width_px,
              display.height_px, display.width_m, display.height_m, display.distance_m, display.pixels_per_degree());
  std::printf("  viewport  %dx%d centred; edge %.1f deg, corner %.1f deg from a centred gaze\n\n", view.width_px,
              view.height_px, view.eccentricity_deg(0, cy, cx, cy), view.eccentricity_deg(0, 0, cx, cy));

  std::printf("  %-14s %12s %10s %16s\n", "acuity model", "rays", "of pixels", "fovea rays/px");
  for (auto m : {fov::AcuityModel::gaussian, fov::AcuityModel::linear_mar, fov::AcuityModel::geisler_perry}) {
    auto r = model_report(view, acuity, m);
    std::printf("  %-14s %12.0f %9.2f%% %16.3f\n", fov::to_string(m), r["rays_on_screen"].get<double>(),
                100 * r["rays_on_screen_fraction"].get<double>(), r["fovea_rays_per_pixel"].get<double>());
    report["models"].push_back(r);
  }

  std::printf("\n  eccentricity  MAR(deg)  GP cutoff(cpd)  density(gauss)  step factor\n");
  for (double e : {0.0, 1.0, 2.5, 5.0, 10.0, 15.0, 20.0}) {
    std::printf("  %8.1f deg %9.4f %15.2f %15.4f %12.2f\n", e, fov::mar_deg(acuity, e), fov::gp_cutoff_cpd(acuity, e),
                fov::sampling_density(acuity, e, display.pixel_angle_deg()), fov::step_factor(acuity, e));
    report["eccentricity_table"].push_back({{"eccentricity_deg", e},
                                            {"mar_deg", fov::mar_deg(acuity, e)},
                                            {"gp_cutoff_cpd", fov::gp_cutoff_cpd(acuity, e)},
                                            {"density", fov::sampling_density(acuity, e, display.pixel_angle_deg())},
                                            {"step_factor", fov::step_factor(acuity, e)}});
  }

  // Two users in front of the thesis' wall, 1 m and 3 m away.
  auto wall = fov::Wall::thesis();
  std::vector<fov::PixelRect> regions{fov::foveal_region(wall, {1.5, 1.6, 1.0}),
                                      fov::foveal_region(wall, {4.5, 1.6, 3.0})};
  auto qp = fov::qp_map(wall.width_px, wall.height_px, regions, {});
  std::size_t best = 0, worst = 0;
  for (auto q : qp.qp) {
    best += q == fov::QpMapParams{}.best_qp;
    worst += q == fov::QpMapParams{}.worst_qp;
  }
  std::printf("\n  wall %dx%d px (%.1f x %.2f m), users at 1 m and 3 m:\n", wall.width_px, wall.height_px,
              wall.width_m, wall.height_m);
  for (std::size_t i = 0; i < regions.size(); ++i) {
    const auto& r = regions[i];
    std::printf("    region %zu: x %.0f..%.0f, y %.0f..%.0f px (%.2f m wide)\n", i, r.x0, r.x1, r.y0, r.y1,
                (r.x1 - r.x0) / wall.pixels_per_metre_x());
    report["wall_regions"].push_back({{"x0", r.x0}, {"y0", r.y0}, {"x1", r.x1}, {"y1", r.y1}});
  }
  std::printf("    macroblocks %dx%d: %.1f%% at the best QP, %.1f%% at the worst\n", qp.mb_width, qp.mb_height,
              100.0 * best / qp.qp.size(), 100.0 * worst / qp.qp.size());

  if (!c.png_path.empty()) {
    if (auto s = gazecast::write_png(c.png_path, density_preview(view, acuity)); !s) throw gazecast::ErrorException(s.error());
    std::printf("\n  density preview: %s\n", c.png_path.c_str());
  }
  if (!c.json_path.empty()) {
    if (auto s = gazecast::write_json_atomic(c.json_path, report); !s) throw gazecast::ErrorException(s.error());
    std::printf("  report JSON: %s\n", c.json_path.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Config c;
  CLI::App app{"Report what the foveation model asks for on a display (ray budget, step factors, wall QP map)",
               "gazecast-foveation"};
  app.add_option("--display-width", c.display_w, "Display width in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--display-height", c.display_h, "Display height in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--diagonal", c.diagonal_inch, "Display diagonal in inches")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--distance", c.distance_m, "Viewing distance in metres")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--width", c.viewport_w, "Viewport width in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--height", c.viewport_h, "Viewport height in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--user-scale", c.user_scale, "Per-user acuity scale (1 = average adult under 50)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--json", c.json_path, "Write the report as JSON");
  app.add_option("--png", c.png_path, "Write a PNG of the sampling density for a centred gaze");
  gazecast::add_log_level_option(app);
  return gazecast::run_app(app, argc, argv, [&] { return run(c); });
}
