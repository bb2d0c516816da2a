#pragma once
// The offline stippler: weighted Linde-Buzo-Gray placement of ray origins following the sampling
// density Phi, Morton order, and exact natural-neighbour (Sibson) weights for every mask pixel.
// See ../shared/docs/METHOD.md section 2 and docs/FORMATS.md.
#include <cstdint>
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "gazecast/common/result.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/geometry.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::stippling {

struct StippleConfig {
  // Screen (viewport) the mask serves; the mask is twice as large in each axis.
  int screen_width = 1024;
  int screen_height = 1024;
  // The thesis' set-up: 24" 1920x1080 monitor at 60 cm, the viewport centred on it.
  foveation::Display display = foveation::Display::thesis_monitor();
  foveation::AcuityParams acuity;
  std::uint64_t seed = 1;

  // Target number of rays on the whole mask. 0: the integral of Phi over the mask, i.e. one ray
  // per unit of density, so the fovea (Phi = 1) asks for one ray per pixel.
  double target_rays = 0;

  // LBG hysteresis h(i) = A_r * (1 +- (eps0 + i * eps_delta) / 2) (thesis eq. 6.2).
  double eps0 = 0.5;
  double eps_delta = 0.1;
  int max_iterations = 100;

  // Neighbour slots per pixel; 0 chooses the fewest slots (at most max_slots) whose largest
  // dropped weight total stays at or below max_drop.
  int slots = 0;
  int max_slots = 8;
  double max_drop = 0.02;

  int threads = 2;
  bool progress = true;  // progress bars on a terminal
};

struct StippleOutput {
  SamplingMask mask;
  std::vector<float> phi;          // mask-sized density, row-major (for previews)
  std::vector<std::uint8_t> neighbour_count;  // natural neighbours per mask pixel before capping
  nlohmann::json stats;            // everything the benchmark and the checks read
};

// Runs density, LBG, snapping + Morton sort, weights and packing; fills stats with per-stage
// seconds. Fails (never aborts) on configurations it cannot serve.
Result<StippleOutput> build_sampling_mask(const StippleConfig& config);

// The view a config stands for (viewport centred on the display).
foveation::View stipple_view(const StippleConfig& config);

// PNG previews into `dir`: density.png, voronoi.png (cells + ray origins), morton.png (the
// ray order as a path) and neighbours.png (natural neighbours per pixel).
Status write_previews(const StippleOutput& out, const std::filesystem::path& dir, int threads);

// Centred-gaze figures of a mask: rays on screen, fovea rays per pixel, eccentricity rings
// (ray counts against the integral of Phi). Used by the stats and the tests.
nlohmann::json mask_coverage(const SamplingMask& mask, const std::vector<float>& phi);

}  // namespace gazecast::stippling
