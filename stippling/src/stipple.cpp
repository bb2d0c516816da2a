// The stippler's pipeline: density, weighted LBG, snapping to pixel centres, Morton order,
// natural-neighbour weights, slot choice and packing, checks and statistics.
#include "gazecast/stippling/stipple.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <string>
#include <thread>

#include "detail.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/progress.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::stippling {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Phi on the mask, rows split over threads (each band is one call of foveation::density_map
// with the centre moved into the band's coordinates).
std::vector<float> mask_density(const foveation::View& view, const foveation::AcuityParams& acuity, int mw, int mh,
                                int threads) {
  std::vector<float> phi(static_cast<std::size_t>(mw) * mh);
  threads = std::clamp(threads, 1, mh);
  std::vector<std::thread> pool;
  auto band = [&](int t) {
    const int y0 = mh * t / threads, y1 = mh * (t + 1) / threads;
    if (y1 <= y0) return;
    auto m = foveation::density_map(view, acuity, mw, y1 - y0, 0.5 * mw, 0.5 * mh - y0);
    std::copy(m.phi.begin(), m.phi.end(), phi.begin() + static_cast<std::ptrdiff_t>(y0) * mw);
  };
  for (int t = 1; t < threads; ++t) pool.emplace_back(band, t);
  band(0);
  for (auto& th : pool) th.join();
  return phi;
}

struct SnapResult {
  std::vector<detail::Site> rays;  // pixel centres, Morton order
  std::size_t relocated = 0;
  std::size_t dropped = 0;
};

// One ray per pixel: every site moves to the centre of its pixel; a site whose pixel is taken
// goes to the nearest free pixel within 3 pixels (dropped only if there is none). Sites are
// taken in their LBG order, fixed border sites first.
SnapResult snap_and_sort(const std::vector<detail::Site>& sites, int w, int h) {
  SnapResult out;
  std::vector<std::uint8_t> taken(static_cast<std::size_t>(w) * h, 0);
  std::vector<std::pair<int, int>> pix;
  pix.reserve(sites.size());
  for (const auto& s : sites) {
    const int px = std::clamp(static_cast<int>(std::floor(s.x)), 0, w - 1);
    const int py = std::clamp(static_cast<int>(std::floor(s.y)), 0, h - 1);
    auto is_free = [&](int x, int y) { return x >= 0 && y >= 0 && x < w && y < h && !taken[static_cast<std::size_t>(y) * w + x]; };
    int bx = px, by = py;
    if (!is_free(px, py)) {
      double best = 1e30;
      bx = -1;
      for (int r = 1; r <= 3 && bx < 0; ++r) {
        for (int y = py - r; y <= py + r; ++y)
          for (int x = px - r; x <= px + r; ++x) {
            if (std::max(std::abs(x - px), std::abs(y - py)) != r || !is_free(x, y)) continue;
            const double dx = x + 0.5 - s.x, dy = y + 0.5 - s.y, d = dx * dx + dy * dy;
            if (d < best) {
              best = d;
              bx = x;
              by = y;
            }
          }
      }
      if (bx < 0) {
        ++out.dropped;
        continue;
      }
      ++out.relocated;
    }
    taken[static_cast<std::size_t>(by) * w + bx] = 1;
    pix.emplace_back(bx, by);
  }
  std::vector<std::uint32_t> code(pix.size());
  for (std::size_t i = 0; i < pix.size(); ++i)
    code[i] = morton_code(static_cast<std::uint32_t>(pix[i].first), static_cast<std::uint32_t>(pix[i].second));
  std::vector<std::size_t> order(pix.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return code[a] < code[b]; });
  out.rays.reserve(pix.size());
  for (std::size_t i : order) out.rays.push_back({pix[i].first + 0.5, pix[i].second + 0.5});
  return out;
}

// Smallest slot count whose largest dropped weight total stays within the tolerance.
int choose_slots(const detail::NeighbourTable& t, int requested, double max_drop) {
  if (requested > 0) return std::min(requested, t.cap);
  for (int k = 1; k <= t.cap; ++k)
    if (t.max_drop_total[k] <= max_drop) return k;
  return t.cap;
}

// Renormalises the kept weights and quantises them so each pixel's words sum to exactly
// 2^weight_bits - 1 (largest remainders get the leftover units).
void pack(const detail::NeighbourTable& t, SamplingMask& m, int threads) {
  const std::size_t npix = static_cast<std::size_t>(t.width) * t.height;
  m.neighbours.assign(npix * m.slots, 0);
  const double wmax = static_cast<double>((std::uint64_t{1} << m.weight_bits) - 1);
  auto work = [&](std::size_t p0, std::size_t p1) {
    std::vector<double> w(m.slots), frac(m.slots);
    std::vector<std::uint64_t> q(m.slots);
    std::vector<int> order(m.slots);
    for (std::size_t p = p0; p < p1; ++p) {
      const int kept = std::min<int>(m.slots, std::min<int>(t.count[p], t.cap));
      double sum = 0;
      for (int k = 0; k < kept; ++k) sum += w[k] = std::max(0.0f, t.weight[p * t.cap + k]);
      if (!(sum > 0)) continue;  // no neighbour: cannot happen; validate_sampling_mask reports it
      std::uint64_t total = 0;
      for (int k = 0; k < kept; ++k) {
        const double v = w[k] / sum * wmax;
        q[k] = static_cast<std::uint64_t>(std::floor(v));
        frac[k] = v - static_cast<double>(q[k]);
        total += q[k];
      }
      const int kk = std::max(kept, 1);
      std::iota(order.begin(), order.begin() + kk, 0);
      std::sort(order.begin(), order.begin() + kk, [&](int a, int b) { return frac[a] != frac[b] ? frac[a] > frac[b] : a < b; });
      auto left = static_cast<std::uint64_t>(wmax) - total;
      for (int i = 0; left > 0; i = (i + 1) % kk, --left) q[order[i]] += 1;
      for (int k = 0; k < kept; ++k)
        m.neighbours[p * m.slots + k] =
            static_cast<std::uint32_t>(q[k] << m.index_bits) | t.index[p * t.cap + k];
    }
  };
  threads = std::max(1, threads);
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work, npix * i / threads, npix * (i + 1) / threads);
  work(0, npix / threads);
  for (auto& th : pool) th.join();
}

}  // namespace

foveation::View stipple_view(const StippleConfig& c) {
  return foveation::View::centred(c.display, c.screen_width, c.screen_height);
}

nlohmann::json mask_coverage(const SamplingMask& m, const std::vector<float>& phi) {
  const int W = m.screen_width, H = m.screen_height, mw = m.mask_width, mh = m.mask_height;
  const double gx = 0.5 * W, gy = 0.5 * H;  // centred gaze, viewport pixels
  // Mask pixel centre (mx + 0.5) lands on viewport coordinate gx + (mx + 0.5 - mw / 2).
  auto vx = [&](double mx) { return gx + (mx - 0.5 * mw); };
  auto vy = [&](double my) { return gy + (my - 0.5 * mh); };
  const double fovea_deg = m.acuity.fovea_radius_deg;
  const std::vector<double> edges{0.0, fovea_deg, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 1e9};
  const std::size_t nr = edges.size() - 1;
  auto ring_of = [&](double e) {
    return static_cast<std::size_t>(std::upper_bound(edges.begin(), edges.end(), e) - edges.begin()) - 1;
  };
  std::vector<double> ring_phi(nr, 0), ring_pixels(nr, 0), ring_rays(nr, 0);
  double fovea_pixels = 0, fovea_rays = 0, total_phi = 0;
  for (int y = 0; y < mh; ++y)
    for (int x = 0; x < mw; ++x) {
      const double e = m.view.eccentricity_deg(vx(x + 0.5), vy(y + 0.5), gx, gy);
      const std::size_t r = std::min(ring_of(e), nr - 1);
      const double p = phi.empty() ? 0.0 : phi[static_cast<std::size_t>(y) * mw + x];
      ring_phi[r] += p;
      total_phi += p;
      ring_pixels[r] += 1;
      if (e <= fovea_deg) fovea_pixels += 1;
    }
  std::size_t on_screen = 0;
  std::vector<std::uint8_t> needed(m.ray_count(), 0);
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    const double sx = vx(m.ray_x[i]), sy = vy(m.ray_y[i]);
    const double e = m.view.eccentricity_deg(sx, sy, gx, gy);
    ring_rays[std::min(ring_of(e), nr - 1)] += 1;
    if (e <= fovea_deg) fovea_rays += 1;
    if (sx >= 0 && sy >= 0 && sx < W && sy < H) {
      ++on_screen;
      needed[i] = 1;
    }
  }
  // Rays a reconstruction of the screen reads: on-screen rays and the off-screen natural
  // neighbours of on-screen pixels.
  const int x0 = mw / 2 - W / 2, y0 = mh / 2 - H / 2;
  if (!m.neighbours.empty())
    for (int y = y0; y < y0 + H; ++y)
      for (int x = x0; x < x0 + W; ++x)
        for (int s = 0; s < m.slots; ++s) {
          const auto nw = m.neighbour(x, y, s);
          if (nw.weight > 0) needed[nw.index] = 1;
        }
  const auto needed_count = std::accumulate(needed.begin(), needed.end(), std::size_t{0});
  const double screen_pixels = static_cast<double>(W) * H;
  nlohmann::json j;
  j["rays_on_screen"] = on_screen;
  j["rays_on_screen_fraction"] = static_cast<double>(on_screen) / screen_pixels;
  j["rays_read_by_reconstruction"] = needed_count;
  j["rays_read_by_reconstruction_fraction"] = static_cast<double>(needed_count) / screen_pixels;
  j["fovea_radius_deg"] = fovea_deg;
  j["fovea_pixels"] = fovea_pixels;
  j["fovea_rays"] = fovea_rays;
  j["fovea_rays_per_pixel"] = fovea_pixels > 0 ? fovea_rays / fovea_pixels : 0.0;
  const double rays_total = static_cast<double>(m.ray_count());
  for (std::size_t r = 0; r < nr; ++r) {
    if (ring_pixels[r] == 0) continue;
    const double expected = m.ray_area > 0 ? ring_phi[r] / m.ray_area : 0.0;
    const double share = total_phi > 0 ? ring_phi[r] / total_phi * rays_total : 0.0;
    j["rings"].push_back({{"from_deg", edges[r]},
                          {"to_deg", r + 1 == nr ? -1.0 : edges[r + 1]},
                          {"pixels", ring_pixels[r]},
                          {"phi_integral", ring_phi[r]},
                          {"rays", ring_rays[r]},
                          {"rays_expected", expected},          // integral of Phi / A_r
                          {"rays_expected_by_share", share}});  // Phi's share of the rays built
  }
  return j;
}

Result<StippleOutput> build_sampling_mask(const StippleConfig& c) {
  const auto t_all = Clock::now();
  if (c.screen_width < 4 || c.screen_height < 4 || c.screen_width > 32767 || c.screen_height > 32767)
    return Error{"screen size " + std::to_string(c.screen_width) + "x" + std::to_string(c.screen_height) +
                 " outside 4..32767"};
  if (!c.display.valid()) return Error{"display geometry is not valid"};
  if (c.max_slots < 1 || c.max_slots > 32) return Error{"max slots must be in 1..32"};
  if (c.slots < 0 || c.slots > c.max_slots) return Error{"slots must be 0 (auto) or in 1..max slots"};
  if (c.max_iterations < 1) return Error{"max iterations must be at least 1"};
  if (!(c.eps0 >= 0) || !(c.eps_delta >= 0)) return Error{"eps0 and eps delta must be non-negative"};
  const int threads = std::max(1, c.threads);
  const int mw = 2 * c.screen_width, mh = 2 * c.screen_height;
  const std::size_t npix = static_cast<std::size_t>(mw) * mh;

  StippleOutput out;
  nlohmann::json& st = out.stats;
  nlohmann::json stage;
  const foveation::View view = stipple_view(c);

  auto t0 = Clock::now();
  out.phi = mask_density(view, c.acuity, mw, mh, threads);
  stage["density"] = since(t0);
  const double phi_total = std::accumulate(out.phi.begin(), out.phi.end(), 0.0);
  for (float p : out.phi)
    if (!(p >= 0.0f && p <= 1.0f)) return Error{"the acuity model gave a density outside [0, 1]; check its parameters"};
  const double target = c.target_rays > 0 ? c.target_rays : phi_total;
  if (target < 8 || target > 0.95 * static_cast<double>(npix))
    return Error{"target of " + std::to_string(target) + " rays outside 8..95% of the mask's pixels (at most one ray per pixel)"};
  log::info("stipple: mask ", mw, "x", mh, ", integral of Phi ", phi_total, ", target ", std::llround(target), " rays");

  t0 = Clock::now();
  detail::LbgParams lp;
  lp.target_rays = target;
  lp.eps0 = c.eps0;
  lp.eps_delta = c.eps_delta;
  lp.max_iterations = c.max_iterations;
  lp.seed = c.seed;
  lp.threads = threads;
  detail::LbgResult lbg;
  {
    std::optional<ProgressBar> bar;
    if (c.progress) bar.emplace("LBG    ", c.max_iterations);
    lbg = detail::weighted_lbg(out.phi, mw, mh, lp, [&](const detail::LbgIteration& it) {
      if (bar)
        bar->update(it.iteration + 1, std::to_string(it.sites) + " rays, +" + std::to_string(it.splits) + " -" +
                                          std::to_string(it.deletes));
      log::debug("stipple: iteration ", it.iteration, ": ", it.sites, " sites, ", it.splits, " splits, ", it.deletes,
                 " deletes, mean |T_r - A_r| / A_r ", it.mean_abs_rel_error, ", ", it.seconds, " s");
    });
    if (bar) bar->finish(lbg.converged ? "converged" : "iteration limit");
  }
  stage["lbg"] = since(t0);
  log::info("stipple: LBG ", lbg.converged ? "converged" : "stopped at the iteration limit", " after ", lbg.log.size(),
            " iterations with ", lbg.sites.size(), " sites (", lbg.fixed_sites, " fixed on the border)");

  t0 = Clock::now();
  SnapResult snap = snap_and_sort(lbg.sites, mw, mh);
  stage["snap_sort"] = since(t0);
  if (snap.rays.size() >= (std::size_t{1} << 24)) return Error{"too many rays for 32-bit packed neighbour words"};

  t0 = Clock::now();
  detail::NeighbourTable table;
  {
    std::optional<ProgressBar> bar;
    if (c.progress) bar.emplace("weights", 1.0);
    table = detail::natural_neighbour_weights(snap.rays, mw, mh, c.max_slots, threads, [&](double f) {
      if (bar) bar->update(f);
    });
    if (bar) bar->finish();
  }
  stage["weights"] = since(t0);
  if (table.failed_pixels > 0)
    return Error{std::to_string(table.failed_pixels) + " mask pixels fell outside the rays' convex hull"};

  t0 = Clock::now();
  SamplingMask& m = out.mask;
  m.screen_width = c.screen_width;
  m.screen_height = c.screen_height;
  m.mask_width = mw;
  m.mask_height = mh;
  m.view = view;
  m.acuity = c.acuity;
  m.seed = c.seed;
  m.ray_area = lbg.ray_area;
  m.iterations = static_cast<std::uint32_t>(lbg.log.size());
  for (const auto& r : snap.rays) {
    m.ray_x.push_back(static_cast<float>(r.x));
    m.ray_y.push_back(static_cast<float>(r.y));
  }
  m.index_bits = index_bits_for(m.ray_count());
  m.weight_bits = 32 - m.index_bits;
  m.slots = choose_slots(table, c.slots, c.max_drop);
  pack(table, m, threads);
  out.neighbour_count = std::move(table.count);
  stage["pack"] = since(t0);

  t0 = Clock::now();
  if (auto s = validate_sampling_mask(m); !s) return s.error().wrap("internal check");
  stage["validate"] = since(t0);

  t0 = Clock::now();
  nlohmann::json cov = mask_coverage(m, out.phi);
  stage["coverage"] = since(t0);

  st["screen"] = {{"width", c.screen_width}, {"height", c.screen_height}};
  st["mask"] = {{"width", mw}, {"height", mh}};
  st["display"] = {{"width_px", c.display.width_px}, {"height_px", c.display.height_px},
                   {"width_m", c.display.width_m},   {"height_m", c.display.height_m},
                   {"distance_m", c.display.distance_m}, {"pixels_per_degree", c.display.pixels_per_degree()}};
  st["acuity_model"] = foveation::to_string(c.acuity.model);
  st["seed"] = c.seed;
  st["threads"] = threads;
  st["phi_integral"] = phi_total;
  st["target_rays"] = target;
  st["ray_area"] = lbg.ray_area;
  st["rays_total"] = m.ray_count();
  st["border_rays"] = lbg.fixed_sites;
  st["lbg_sites"] = lbg.sites.size();
  st["snap_relocated"] = snap.relocated;
  st["snap_dropped"] = snap.dropped;
  for (auto it = cov.begin(); it != cov.end(); ++it) st[it.key()] = it.value();
  st["iterations"] = lbg.log.size();
  st["converged"] = lbg.converged;
  for (const auto& it : lbg.log)
    st["lbg_log"].push_back({{"iteration", it.iteration}, {"sites", it.sites}, {"splits", it.splits},
                             {"deletes", it.deletes}, {"lower", it.lower}, {"upper", it.upper},
                             {"mean_abs_rel_error", it.mean_abs_rel_error}, {"seconds", it.seconds}});
  std::size_t max_nb = 0;
  nlohmann::json hist = nlohmann::json::object();
  for (std::size_t k = 0; k < table.histogram.size(); ++k)
    if (table.histogram[k]) {
      hist[std::to_string(k)] = table.histogram[k];
      max_nb = k;
    }
  st["neighbour_count_histogram"] = hist;
  st["neighbours_max"] = max_nb;
  st["edge_pixels_1d"] = table.edge_pixels;
  st["slots"] = m.slots;
  st["index_bits"] = m.index_bits;
  st["weight_bits"] = m.weight_bits;
  st["max_dropped_weight"] = table.max_drop_single[m.slots];
  st["max_dropped_weight_total"] = table.max_drop_total[m.slots];
  nlohmann::json per_k = nlohmann::json::array();
  for (int k = 1; k <= table.cap; ++k)
    per_k.push_back({{"slots", k}, {"max_dropped_weight", table.max_drop_single[k]},
                     {"max_dropped_weight_total", table.max_drop_total[k]},
                     {"weights_gpu_bytes", npix * static_cast<std::size_t>(k) * 4}});
  st["slot_choices"] = per_k;
  st["weights_gpu_bytes"] = m.weights_gpu_bytes();
  st["rays_gpu_bytes"] = m.ray_count() * 2 * sizeof(float);
  st["stage_seconds"] = stage;
  st["seconds"] = since(t_all);
  return out;
}

}  // namespace gazecast::stippling
