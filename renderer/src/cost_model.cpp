#include "gazecast/renderer/cost_model.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::renderer {

VolumeCostModel VolumeCostModel::create(const Volume& v, int cell_voxels) {
  VolumeCostModel m;
  m.dims_ = v.dims;
  m.half_ = v.half_extent();
  m.cell_ = std::clamp(cell_voxels, 1, 16);  // 16^3 voxels fit a bin's uint16 count
  for (int a = 0; a < 3; ++a) m.cell_counts_[a] = (v.dims[a] + m.cell_ - 1) / m.cell_;
  m.cells_ = static_cast<std::size_t>(m.cell_counts_[0]) * m.cell_counts_[1] * m.cell_counts_[2];
  m.histograms_.assign(m.cells_ * kBins, 0);
  for (int z = 0; z < v.dims[2]; ++z) {
    for (int y = 0; y < v.dims[1]; ++y) {
      std::size_t row = (static_cast<std::size_t>(z / m.cell_) * m.cell_counts_[1] + y / m.cell_) * m.cell_counts_[0];
      for (int x = 0; x < v.dims[0]; ++x) {
        double t = v.normalized(x, y, z);
        int bin = std::clamp(static_cast<int>(t * kBins), 0, kBins - 1);
        ++m.histograms_[(row + x / m.cell_) * kBins + bin];
      }
    }
  }
  m.ranges_ = compute_block_ranges(v, kSkipBlockSize);
  m.base_step_ = 0.5 * v.min_voxel_world();
  m.log_transmittance_.assign(m.cells_, 0.0f);
  m.visible_.assign(m.cells_, 1.0f);
  m.distance_.assign(m.ranges_.count(), 0);
  return m;
}

void VolumeCostModel::set_transfer_function(const TransferFunction& tf) {
  auto table = tf.table();
  // Mean (1 - alpha) of the table entries each histogram bin spans, and their visible share.
  std::array<double, kBins> bin_trans{}, bin_visible{};
  for (int b = 0; b < kBins; ++b) {
    int i0 = b * (kTableSize - 1) / kBins, i1 = (b + 1) * (kTableSize - 1) / kBins;
    double s = 0, vis = 0;
    for (int i = i0; i <= i1; ++i) {
      float a = std::clamp(table[static_cast<std::size_t>(i)][3], 0.0f, 1.0f);
      s += 1.0 - a;
      vis += a > 0.0f ? 1.0 : 0.0;
    }
    bin_trans[static_cast<std::size_t>(b)] = s / (i1 - i0 + 1);
    bin_visible[static_cast<std::size_t>(b)] = vis / (i1 - i0 + 1);
  }
  for (std::size_t c = 0; c < cells_; ++c) {
    double n = 0, s = 0, vis = 0;
    for (int b = 0; b < kBins; ++b) {
      double k = histograms_[c * kBins + static_cast<std::size_t>(b)];
      n += k;
      s += k * bin_trans[static_cast<std::size_t>(b)];
      vis += k * bin_visible[static_cast<std::size_t>(b)];
    }
    log_transmittance_[c] = n > 0 ? static_cast<float>(std::log(std::max(s / n, 1e-30))) : 0.0f;
    visible_[c] = n > 0 ? static_cast<float>(vis / n) : 0.0f;
  }
  // The renderer's rule (renderer.cpp upload_transfer_function): a block is empty when no
  // table entry its value range can reach is opaque; the shader reads each block's Chebyshev
  // distance to the nearest occupied one.
  std::vector<std::uint8_t> occupied(ranges_.count());
  for (std::size_t b = 0; b < ranges_.count(); ++b) {
    int i0 = std::max(0, static_cast<int>(std::floor(ranges_.min[b] * (kTableSize - 1))) - 1);
    int i1 = std::min(kTableSize - 1, static_cast<int>(std::ceil(ranges_.max[b] * (kTableSize - 1))) + 1);
    bool visible = false;
    for (int i = i0; i <= i1 && !visible; ++i) visible = table[static_cast<std::size_t>(i)][3] > 0.0f;
    occupied[b] = visible ? 1 : 0;
  }
  distance_ = chebyshev_block_distance(occupied, ranges_.blocks);
}

CostEstimate VolumeCostModel::estimate(const Camera& camera, int width, int height, std::span<const ProbeRay> probes,
                                       bool early_termination, float termination_alpha) const {
  CostEstimate e;
  e.probes = static_cast<int>(probes.size());
  if (probes.empty() || cells_ == 0) return e;
  const Vec3f eye = camera.eye();
  std::array<double, 3> voxel_world{};
  for (int a = 0; a < 3; ++a) voxel_world[a] = 2.0 * half_[a] / dims_[a];
  const double voxel = std::min({voxel_world[0], voxel_world[1], voxel_world[2]});
  // Inside occupied blocks: one-voxel steps (a skipping block is kSkipBlockSize voxels, a cell
  // cell_), each sampled at its middle.
  const double march = voxel;
  const int bs = ranges_.block_size;
  auto stop_log_of = [&](float alpha) {
    return early_termination ? std::log(std::max(1e-30, 1.0 - double(alpha))) : -1e300;
  };
  const double frame_stop_log = stop_log_of(termination_alpha);
  const double inv_base = 1.0 / base_step_;
  double sum_samples = 0, sum_shaded = 0, sum_jumps = 0, sum_depth = 0;
  int hits = 0;
  for (const ProbeRay& p : probes) {
    Vec3f d = camera.ray_direction(p.x, p.y, width, height);
    double t0 = 0, t1 = 1e30;
    bool miss = false;
    std::array<double, 3> inv{};
    for (int a = 0; a < 3; ++a) {
      inv[a] = std::fabs(d[a]) < 1e-12 ? 1e30 : 1.0 / d[a];
      if (std::fabs(d[a]) < 1e-12) {
        if (std::fabs(eye[a]) > half_[a]) miss = true;
        continue;
      }
      double ta = (-half_[a] - eye[a]) / d[a], tb = (half_[a] - eye[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (miss || t1 <= t0) continue;
    const double stop_log = p.termination_alpha >= 0 ? stop_log_of(p.termination_alpha) : frame_stop_log;
    ++hits;
    sum_depth += t1 - t0;
    double log_trans = 0.0, occupied_len = 0, shaded_len = 0;
    int jumps = 0;
    double t = t0;
    while (t < t1) {
      double len = std::min(march, t1 - t);
      double tm = t + 0.5 * len;
      int vx[3];
      for (int a = 0; a < 3; ++a) {
        double tc = (eye[a] + tm * d[a] + half_[a]) / (2.0 * half_[a]);
        vx[a] = std::clamp(static_cast<int>(tc * dims_[a]), 0, dims_[a] - 1);
      }
      int b[3] = {vx[0] / bs, vx[1] / bs, vx[2] / bs};
      std::size_t block = (static_cast<std::size_t>(b[2]) * ranges_.blocks[1] + b[1]) * ranges_.blocks[0] + b[0];
      if (std::uint32_t dist = distance_[block]; dist != 0) {
        // raycast.comp: every block within dist - 1 of this one is empty; leave that cube.
        const int r = static_cast<int>(dist) - 1;
        double t_exit = 1e30;
        for (int a = 0; a < 3; ++a) {
          double lo = std::max(b[a] - r, 0) * bs * voxel_world[a] - half_[a];
          double hi = std::min((b[a] + r + 1) * bs, dims_[a]) * voxel_world[a] - half_[a];
          double ea = (lo - eye[a]) * inv[a], eb = (hi - eye[a]) * inv[a];
          t_exit = std::min(t_exit, std::max(ea, eb));
        }
        ++jumps;
        t = std::max(t_exit, t) + 1e-3 * voxel;
        continue;
      }
      std::size_t cell = (static_cast<std::size_t>(vx[2] / cell_) * cell_counts_[1] + vx[1] / cell_) * cell_counts_[0] +
                         vx[0] / cell_;
      occupied_len += len;
      shaded_len += len * visible_[cell];
      log_trans += static_cast<double>(log_transmittance_[cell]) * len * inv_base;
      t += march;
      if (log_trans < stop_log) break;
    }
    const double per = 1.0 / (base_step_ * std::max(p.step_factor, 1e-3f));
    double samples = occupied_len * per;
    sum_samples += samples;
    sum_shaded += shaded_len * per;
    sum_jumps += jumps;
    e.max_samples = std::max(e.max_samples, samples);
  }
  const double n = static_cast<double>(probes.size());
  e.hit_fraction = hits / n;
  e.samples_per_ray = sum_samples / n;
  e.shaded_per_ray = sum_shaded / n;
  e.jumps_per_ray = sum_jumps / n;
  e.box_depth = sum_depth / n;
  return e;
}

std::vector<ProbeRay> grid_probes(int width, int height, int n) {
  std::vector<ProbeRay> out;
  out.reserve(static_cast<std::size_t>(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      out.push_back({(static_cast<float>(i) + 0.5f) * static_cast<float>(width) / static_cast<float>(n),
                     (static_cast<float>(j) + 0.5f) * static_cast<float>(height) / static_cast<float>(n), 1.0f});
  return out;
}

}  // namespace gazecast::renderer
