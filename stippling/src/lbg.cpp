// Weighted Linde-Buzo-Gray stippling (thesis section 6.1, eq. 6.1 and 6.2).
//
// Every iteration builds the Delaunay triangulation of the sites with CGAL and rasterises their
// Voronoi cells: each pixel centre finds its nearest site by a greedy walk over the Delaunay
// graph, starting at the previous pixel's site (a site that is closer than all its Delaunay
// neighbours is the nearest site, so the walk is exact). Rows run on several threads; the sums
// per cell are exact integers, so the result does not depend on how rows were split.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include "cgal_types.hpp"
#include "detail.hpp"

namespace gazecast::stippling::detail {
namespace {

// Delaunay graph in compressed rows: neighbours of site i are adj[offset[i] .. offset[i+1]).
struct SiteGraph {
  std::vector<double> x, y;
  std::vector<std::uint32_t> offset;
  std::vector<std::uint32_t> adj;
};

Delaunay triangulate(const std::vector<Site>& sites) {
  std::vector<std::pair<CgalPoint, std::uint32_t>> pts;
  pts.reserve(sites.size());
  for (std::size_t i = 0; i < sites.size(); ++i) pts.emplace_back(CgalPoint(sites[i].x, sites[i].y), static_cast<std::uint32_t>(i));
  Delaunay dt;
  dt.insert(pts.begin(), pts.end());  // spatially sorted insertion; duplicates keep one vertex
  return dt;
}

SiteGraph site_graph(const Delaunay& dt, const std::vector<Site>& sites) {
  SiteGraph g;
  const std::size_t n = sites.size();
  g.x.resize(n);
  g.y.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    g.x[i] = sites[i].x;
    g.y[i] = sites[i].y;
  }
  std::vector<std::uint32_t> degree(n, 0);
  for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) {
    auto c = dt.incident_vertices(v), end = c;
    std::uint32_t d = 0;
    if (c != nullptr) {
      do {
        if (!dt.is_infinite(c)) ++d;
      } while (++c != end);
    }
    degree[v->info()] = d;
  }
  g.offset.assign(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) g.offset[i + 1] = g.offset[i] + degree[i];
  g.adj.resize(g.offset[n]);
  for (auto v = dt.finite_vertices_begin(); v != dt.finite_vertices_end(); ++v) {
    auto c = dt.incident_vertices(v), end = c;
    std::uint32_t k = g.offset[v->info()];
    if (c != nullptr) {
      do {
        if (!dt.is_infinite(c)) g.adj[k++] = c->info();
      } while (++c != end);
    }
  }
  return g;
}

inline std::uint32_t walk_to_nearest(const SiteGraph& g, std::uint32_t v, double px, double py) {
  double dx = g.x[v] - px, dy = g.y[v] - py;
  double best_d = dx * dx + dy * dy;
  for (;;) {
    std::uint32_t best = v;
    for (std::uint32_t k = g.offset[v]; k < g.offset[v + 1]; ++k) {
      std::uint32_t u = g.adj[k];
      double ux = g.x[u] - px, uy = g.y[u] - py;
      double d = ux * ux + uy * uy;
      if (d < best_d) {
        best_d = d;
        best = u;
      }
    }
    if (best == v) return v;
    v = best;
  }
}

// Calls f(x, y, site) for every pixel of rows handed out in blocks to `threads` workers;
// f(worker, ...) gets the worker number so it can write per-worker sums.
template <class F>
void raster_cells(const Delaunay& dt, const SiteGraph& g, int w, int h, int threads, F&& f) {
  constexpr int kBlock = 8;
  std::atomic<int> next{0};
  auto work = [&](int worker) {
    for (;;) {
      int y0 = next.fetch_add(kBlock);
      if (y0 >= h) return;
      int y1 = std::min(h, y0 + kBlock);
      for (int y = y0; y < y1; ++y) {
        const double py = y + 0.5;
        // A fresh start per row keeps the walk (and its tie-breaking) independent of threads.
        std::uint32_t v = dt.nearest_vertex(CgalPoint(0.5, py))->info();
        for (int x = 0; x < w; ++x) {
          v = walk_to_nearest(g, v, x + 0.5, py);
          f(worker, x, y, v);
        }
      }
    }
  };
  threads = std::max(1, threads);
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& t : pool) t.join();
}

double u01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0); }

// Fixed sites on the mask's edge pixels, corners included. A site on the edge owns only half a
// cell, so border sites sit twice the local spacing sqrt(A_r / Phi) apart; free sites fill in
// between. (At 1x the outermost rings got ~8% more rays than their share of Phi, at 2x ~4%.)
constexpr double kBorderSpacing = 2.0;
std::vector<Site> border_sites(const std::vector<float>& phi, int w, int h, double ray_area) {
  std::vector<std::pair<int, int>> loop;  // perimeter pixels, clockwise from the top-left corner
  for (int x = 0; x < w; ++x) loop.emplace_back(x, 0);
  for (int y = 1; y < h; ++y) loop.emplace_back(w - 1, y);
  for (int x = w - 2; x >= 0; --x) loop.emplace_back(x, h - 1);
  for (int y = h - 2; y >= 1; --y) loop.emplace_back(0, y);
  auto is_corner = [&](int x, int y) { return (x == 0 || x == w - 1) && (y == 0 || y == h - 1); };
  std::vector<Site> out;
  double since = 1e30;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    auto [x, y] = loop[i];
    double spacing = kBorderSpacing * std::sqrt(ray_area / std::max(1e-9, static_cast<double>(phi[static_cast<std::size_t>(y) * w + x])));
    // Do not crowd the next corner: skip a site closer than half a spacing to it.
    bool near_corner_ahead = false;
    for (std::size_t k = i + 1; k < loop.size() && k <= i + static_cast<std::size_t>(0.5 * spacing); ++k)
      if (is_corner(loop[k].first, loop[k].second)) near_corner_ahead = true;
    if (is_corner(x, y) || (since + 0.5 >= spacing && !near_corner_ahead)) {
      out.push_back({x + 0.5, y + 0.5});
      since = 1;
    } else {
      since += 1;
    }
  }
  return out;
}

}  // namespace

LbgResult weighted_lbg(const std::vector<float>& phi, int w, int h, const LbgParams& params,
                       const std::function<void(const LbgIteration&)>& on_iteration) {
  const std::size_t npix = static_cast<std::size_t>(w) * h;
  std::vector<std::uint32_t> phiq(npix);
  double total = 0, phi_max = 0;
  for (std::size_t i = 0; i < npix; ++i) {
    phiq[i] = static_cast<std::uint32_t>(std::lround(static_cast<double>(phi[i]) * kPhiFixedScale));
    total += static_cast<double>(phiq[i]) / kPhiFixedScale;
    phi_max = std::max(phi_max, static_cast<double>(phi[i]));
  }
  LbgResult res;
  res.ray_area = total / params.target_rays;
  const double area = res.ray_area;

  std::mt19937_64 rng(params.seed);
  std::vector<Site> sites = border_sites(phi, w, h, area);
  res.fixed_sites = sites.size();

  // Random start: positions drawn with probability proportional to Phi (rejection sampling).
  const auto target = static_cast<std::size_t>(std::llround(params.target_rays));
  while (sites.size() < target) {
    double x = u01(rng) * w, y = u01(rng) * h;
    auto ix = std::min(w - 1, static_cast<int>(x)), iy = std::min(h - 1, static_cast<int>(y));
    if (u01(rng) * phi_max <= phi[static_cast<std::size_t>(iy) * w + ix]) sites.push_back({x, y});
  }

  const int threads = std::max(1, params.threads);
  struct Sums {
    std::vector<std::int64_t> t, sx, sy;
    std::vector<std::uint32_t> count;
  };
  std::vector<Sums> per(threads);

  for (int it = 0; it < params.max_iterations; ++it) {
    auto t0 = std::chrono::steady_clock::now();
    const std::size_t n = sites.size();
    Delaunay dt = triangulate(sites);
    SiteGraph g = site_graph(dt, sites);
    for (auto& s : per) {
      s.t.assign(n, 0);
      s.sx.assign(n, 0);
      s.sy.assign(n, 0);
      s.count.assign(n, 0);
    }
    raster_cells(dt, g, w, h, threads, [&](int worker, int x, int y, std::uint32_t v) {
      Sums& s = per[worker];
      const std::int64_t q = phiq[static_cast<std::size_t>(y) * w + x];
      s.t[v] += q;
      s.sx[v] += q * x;
      s.sy[v] += q * y;
      s.count[v] += 1;
    });
    for (int t = 1; t < threads; ++t) {
      for (std::size_t i = 0; i < n; ++i) {
        per[0].t[i] += per[t].t[i];
        per[0].sx[i] += per[t].sx[i];
        per[0].sy[i] += per[t].sy[i];
        per[0].count[i] += per[t].count[i];
      }
    }
    const Sums& s = per[0];

    LbgIteration log;
    log.iteration = it;
    const double eps = params.eps0 + it * params.eps_delta;
    log.lower = area * (1.0 - eps / 2.0);
    log.upper = area * (1.0 + eps / 2.0);
    std::vector<Site> next(sites.begin(), sites.begin() + static_cast<std::ptrdiff_t>(res.fixed_sites));
    next.reserve(n + n / 4);
    double err_sum = 0;
    std::size_t err_n = 0;
    for (std::size_t i = res.fixed_sites; i < n; ++i) {
      if (s.count[i] == 0) {  // no pixel centre in the cell (or a duplicate site): nothing to represent
        ++log.deletes;
        continue;
      }
      const double tr = static_cast<double>(s.t[i]) / kPhiFixedScale;
      err_sum += std::abs(tr - area) / area;
      ++err_n;
      const double cx = static_cast<double>(s.sx[i]) / static_cast<double>(s.t[i]) + 0.5;
      const double cy = static_cast<double>(s.sy[i]) / static_cast<double>(s.t[i]) + 0.5;
      if (tr < log.lower) {
        ++log.deletes;
      } else if (tr > log.upper) {
        ++log.splits;
        const double r = 0.25 * std::sqrt(static_cast<double>(s.count[i]));
        const double a = 2.0 * 3.14159265358979323846 * u01(rng);
        const double dx = r * std::cos(a), dy = r * std::sin(a);
        auto clampx = [&](double v) { return std::clamp(v, 0.5, w - 0.5); };
        auto clampy = [&](double v) { return std::clamp(v, 0.5, h - 0.5); };
        next.push_back({clampx(cx + dx), clampy(cy + dy)});
        next.push_back({clampx(cx - dx), clampy(cy - dy)});
      } else {
        next.push_back({cx, cy});
      }
    }
    log.mean_abs_rel_error = err_n ? err_sum / static_cast<double>(err_n) : 0.0;
    sites = std::move(next);
    log.sites = sites.size();
    log.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    res.log.push_back(log);
    if (on_iteration) on_iteration(log);
    if (log.splits == 0 && log.deletes == 0) {
      res.converged = true;
      break;
    }
  }
  res.sites = std::move(sites);
  return res;
}

std::vector<std::uint32_t> voronoi_labels(const std::vector<Site>& sites, int w, int h, int threads) {
  std::vector<std::uint32_t> labels(static_cast<std::size_t>(w) * h, 0);
  if (sites.empty()) return labels;
  Delaunay dt = triangulate(sites);
  SiteGraph g = site_graph(dt, sites);
  raster_cells(dt, g, w, h, threads, [&](int, int x, int y, std::uint32_t v) {
    labels[static_cast<std::size_t>(y) * w + x] = v;
  });
  return labels;
}

}  // namespace gazecast::stippling::detail
