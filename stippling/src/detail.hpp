#pragma once
// Internal interfaces of the stippler. The CGAL work sits behind these functions, in lbg.cpp and
// weights.cpp only, so every other file compiles without CGAL headers.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

namespace gazecast::stippling::detail {

struct Site {
  double x = 0;  // mask pixels, continuous; pixel (i, j) covers [i, i+1) x [j, j+1)
  double y = 0;
};

// Phi in fixed point: exact integer sums make the LBG independent of the thread split.
inline constexpr double kPhiFixedScale = 16777216.0;  // 2^24

struct LbgParams {
  double target_rays = 0;
  double eps0 = 0.5;
  double eps_delta = 0.1;
  int max_iterations = 100;
  std::uint64_t seed = 1;
  int threads = 2;
};

struct LbgIteration {
  int iteration = 0;
  std::size_t sites = 0;    // after the update
  std::size_t splits = 0;
  std::size_t deletes = 0;
  double lower = 0;         // hysteresis bounds used
  double upper = 0;
  double mean_abs_rel_error = 0;  // mean |T_r - A_r| / A_r over the free sites
  double seconds = 0;
};

struct LbgResult {
  std::vector<Site> sites;       // fixed border sites first, then free sites
  std::size_t fixed_sites = 0;
  double ray_area = 0;           // A_r
  std::vector<LbgIteration> log;
  bool converged = false;
};

// Weighted Linde-Buzo-Gray stippling of a w x h density (row-major, values > 0).
// Border sites are placed on the mask's edge pixels (corners included) at twice the local
// spacing sqrt(A_r / Phi) and stay fixed, so the sites' convex hull covers every pixel centre.
LbgResult weighted_lbg(const std::vector<float>& phi, int w, int h, const LbgParams& params,
                       const std::function<void(const LbgIteration&)>& on_iteration);

// Index of the nearest site for every pixel centre (Voronoi cells rasterised), row-major.
std::vector<std::uint32_t> voronoi_labels(const std::vector<Site>& sites, int w, int h, int threads);

// Natural-neighbour (Sibson) coordinates of every pixel centre over `rays`.
struct NeighbourTable {
  int width = 0;
  int height = 0;
  int cap = 0;                        // slots kept here (the largest choice)
  std::vector<std::uint32_t> index;   // width * height * cap; sorted by weight, descending
  std::vector<float> weight;          // unused slots hold 0
  std::vector<std::uint8_t> count;    // true neighbour count (saturates at 255)
  // max_drop_total[k]: over all pixels, the largest sum of the weights beyond the k largest;
  // max_drop_single[k]: the largest single weight beyond the k largest (k = 0..cap).
  std::vector<double> max_drop_total;
  std::vector<double> max_drop_single;
  std::vector<std::uint64_t> histogram;  // pixels by neighbour count (index = count)
  std::size_t edge_pixels = 0;           // pixels on the hull boundary (1D interpolation)
  std::size_t failed_pixels = 0;         // outside the hull: must stay 0
};

NeighbourTable natural_neighbour_weights(const std::vector<Site>& rays, int w, int h, int cap, int threads,
                                         const std::function<void(double)>& on_progress);

}  // namespace gazecast::stippling::detail
