// Natural-neighbour (Sibson) coordinates of every mask pixel centre, with CGAL's
// natural_neighbor_coordinates_2 on the Delaunay triangulation of the final ray origins.
//
// The rays include the mask's four corner pixels and sites along its edge pixels, so the convex
// hull of the rays is the rectangle through the edge pixels' centres. Pixel centres on that
// rectangle (the edge rows and columns) lie on the hull boundary, where Sibson coordinates
// reduce to linear interpolation between the two rays on the edge that bracket the pixel; those
// pixels are done in 1D here. Every other pixel centre is strictly inside the hull.
#include <CGAL/natural_neighbor_coordinates_2.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>
#include <utility>
#include <vector>

#include "cgal_types.hpp"
#include "detail.hpp"

namespace gazecast::stippling::detail {
namespace {

using Entry = std::pair<std::uint32_t, double>;  // ray index, weight

struct ToIndex {
  Entry operator()(const std::pair<Delaunay::Vertex_handle, Kernel::FT>& p) const { return {p.first->info(), p.second}; }
};

// Rays on one edge line, sorted by their coordinate along it.
struct EdgeRays {
  std::vector<std::pair<double, std::uint32_t>> by_pos;
  void interpolate(double pos, std::vector<Entry>& out) const {
    auto it = std::lower_bound(by_pos.begin(), by_pos.end(), std::make_pair(pos, 0u));
    if (it != by_pos.end() && it->first == pos) {
      out.push_back({it->second, 1.0});
      return;
    }
    // Corners are rays, so a pixel on an edge always has a ray on each side.
    auto hi = it;
    auto lo = it - 1;
    double t = (pos - lo->first) / (hi->first - lo->first);
    out.push_back({lo->second, 1.0 - t});
    out.push_back({hi->second, t});
  }
};

struct Worker {
  std::vector<double> max_drop_total, max_drop_single;
  std::vector<std::uint64_t> histogram;
  std::size_t edge_pixels = 0, failed = 0;
};

}  // namespace

NeighbourTable natural_neighbour_weights(const std::vector<Site>& rays, int w, int h, int cap, int threads,
                                         const std::function<void(double)>& on_progress) {
  NeighbourTable tab;
  tab.width = w;
  tab.height = h;
  tab.cap = cap;
  const std::size_t npix = static_cast<std::size_t>(w) * h;
  tab.index.assign(npix * cap, 0);
  tab.weight.assign(npix * cap, 0.0f);
  tab.count.assign(npix, 0);

  std::vector<std::pair<CgalPoint, std::uint32_t>> pts;
  pts.reserve(rays.size());
  EdgeRays top, bottom, left, right;
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const auto idx = static_cast<std::uint32_t>(i);
    pts.emplace_back(CgalPoint(rays[i].x, rays[i].y), idx);
    if (rays[i].y == 0.5) top.by_pos.emplace_back(rays[i].x, idx);
    if (rays[i].y == h - 0.5) bottom.by_pos.emplace_back(rays[i].x, idx);
    if (rays[i].x == 0.5) left.by_pos.emplace_back(rays[i].y, idx);
    if (rays[i].x == w - 0.5) right.by_pos.emplace_back(rays[i].y, idx);
  }
  for (EdgeRays* e : {&top, &bottom, &left, &right}) std::sort(e->by_pos.begin(), e->by_pos.end());
  Delaunay dt;
  dt.insert(pts.begin(), pts.end());

  threads = std::max(1, threads);
  std::vector<Worker> workers(threads);
  for (auto& wk : workers) {
    wk.max_drop_total.assign(cap + 1, 0.0);
    wk.max_drop_single.assign(cap + 1, 0.0);
    wk.histogram.assign(256, 0);
  }
  constexpr int kBlock = 4;
  std::atomic<int> next{0};
  std::atomic<int> rows_done{0};

  auto work = [&](int t) {
    Worker& wk = workers[t];
    std::vector<Entry> nb;
    nb.reserve(32);
    for (;;) {
      const int y0 = next.fetch_add(kBlock);
      if (y0 >= h) return;
      const int y1 = std::min(h, y0 + kBlock);
      for (int y = y0; y < y1; ++y) {
        const double py = y + 0.5;
        Delaunay::Face_handle hint;  // a fresh locate per row: results do not depend on threads
        for (int x = 0; x < w; ++x) {
          const double px = x + 0.5;
          nb.clear();
          if (y == 0 || y == h - 1 || x == 0 || x == w - 1) {
            ++wk.edge_pixels;
            if (y == 0) top.interpolate(px, nb);
            else if (y == h - 1) bottom.interpolate(px, nb);
            else if (x == 0) left.interpolate(py, nb);
            else right.interpolate(py, nb);
          } else {
            const CgalPoint p(px, py);
            Delaunay::Locate_type lt;
            int li = 0;
            Delaunay::Face_handle fh = dt.locate(p, lt, li, hint);
            hint = dt.is_infinite(fh) ? Delaunay::Face_handle() : fh;
            if (lt == Delaunay::VERTEX) {
              nb.push_back({fh->vertex(li)->info(), 1.0});
            } else {
              auto r = CGAL::natural_neighbor_coordinates_2(dt, p, std::back_inserter(nb), ToIndex(), fh);
              if (!r.third || !(r.second > 0)) {
                ++wk.failed;  // outside the hull: cannot happen with the border rays; keep valid data
                nb.clear();
                nb.push_back({dt.nearest_vertex(p, fh)->info(), 1.0});
              } else {
                for (auto& e : nb) e.second /= r.second;
              }
            }
          }
          std::sort(nb.begin(), nb.end(), [](const Entry& a, const Entry& b) {
            return a.second != b.second ? a.second > b.second : a.first < b.first;
          });
          const std::size_t pix = static_cast<std::size_t>(y) * w + x;
          const auto c = static_cast<int>(nb.size());
          tab.count[pix] = static_cast<std::uint8_t>(std::min(c, 255));
          wk.histogram[std::min(c, 255)] += 1;
          // Suffix sums: the weight lost when only the k largest are kept.
          double tail = 0;
          for (int k = c - 1; k >= 0; --k) {
            if (k <= cap) {
              wk.max_drop_total[k] = std::max(wk.max_drop_total[k], tail + nb[k].second);
              wk.max_drop_single[k] = std::max(wk.max_drop_single[k], nb[k].second);
            }
            tail += nb[k].second;
          }
          const int keep = std::min(c, cap);
          for (int k = 0; k < keep; ++k) {
            tab.index[pix * cap + k] = nb[k].first;
            tab.weight[pix * cap + k] = static_cast<float>(nb[k].second);
          }
        }
        rows_done.fetch_add(1, std::memory_order_relaxed);
      }
      if (t == 0 && on_progress) on_progress(static_cast<double>(rows_done.load()) / h);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  if (on_progress) on_progress(1.0);

  tab.max_drop_total.assign(cap + 1, 0.0);
  tab.max_drop_single.assign(cap + 1, 0.0);
  tab.histogram.assign(256, 0);
  for (const auto& wk : workers) {
    for (int k = 0; k <= cap; ++k) {
      tab.max_drop_total[k] = std::max(tab.max_drop_total[k], wk.max_drop_total[k]);
      tab.max_drop_single[k] = std::max(tab.max_drop_single[k], wk.max_drop_single[k]);
    }
    for (int i = 0; i < 256; ++i) tab.histogram[i] += wk.histogram[i];
    tab.edge_pixels += wk.edge_pixels;
    tab.failed_pixels += wk.failed;
  }
  return tab;
}

}  // namespace gazecast::stippling::detail
