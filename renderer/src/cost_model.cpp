#include "gazecast/renderer/cost_model.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::renderer {

VolumeCostModel VolumeCostModel::create(const Volume& v, int cell_voxels) {
  VolumeCostModel m;
  m.dims_ = v.dims;
  m.half_ = v.half_extent();
  m.cell_ = std::max(1, cell_voxels);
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
  m.ranges_ = compute_block_ranges(v);
  m.base_step_ = 0.5 * v.min_voxel_world();
  m.log_transmittance_.assign(m.cells_, 0.0f);
  m.occupied_.assign(m.ranges_.count(), 1);
  return m;
}

void VolumeCostModel::set_transfer_function(const TransferFunction& tf) {
  auto table = tf.table();
  // Mean (1 - alpha) of the table entries each histogram bin spans.
  std::array<double, kBins> bin_trans{};
  for (int b = 0; b < kBins; ++b) {
    int i0 = b * (kTableSize - 1) / kBins, i1 = (b + 1) * (kTableSize - 1) / kBins;
    double s = 0;
    for (int i = i0; i <= i1; ++i) s += 1.0 - std::clamp(table[static_cast<std::size_t>(i)][3], 0.0f, 1.0f);
    bin_trans[static_cast<std::size_t>(b)] = s / (i1 - i0 + 1);
  }
  for (std::size_t c = 0; c < cells_; ++c) {
    double n = 0, s = 0;
    for (int b = 0; b < kBins; ++b) {
      double k = histograms_[c * kBins + static_cast<std::size_t>(b)];
      n += k;
      s += k * bin_trans[static_cast<std::size_t>(b)];
    }
    log_transmittance_[c] = n > 0 ? static_cast<float>(std::log(std::max(s / n, 1e-30))) : 0.0f;
  }
  // The renderer's rule (renderer.cpp upload_transfer_function): a block is empty when no
  // table entry its value range can reach is opaque.
  for (std::size_t b = 0; b < ranges_.count(); ++b) {
    int i0 = std::max(0, static_cast<int>(std::floor(ranges_.min[b] * (kTableSize - 1))) - 1);
    int i1 = std::min(kTableSize - 1, static_cast<int>(std::ceil(ranges_.max[b] * (kTableSize - 1))) + 1);
    bool visible = false;
    for (int i = i0; i <= i1 && !visible; ++i) visible = table[static_cast<std::size_t>(i)][3] > 0.0f;
    occupied_[b] = visible ? 1 : 0;
  }
}

CostEstimate VolumeCostModel::estimate(const Camera& camera, int width, int height, std::span<const ProbeRay> probes,
                                       bool early_termination, float termination_alpha) const {
  CostEstimate e;
  e.probes = static_cast<int>(probes.size());
  if (probes.empty() || cells_ == 0) return e;
  const Vec3f eye = camera.eye();
  // March in half-cell steps: fine enough to see every cell a ray crosses.
  double voxel = 2.0 * half_[0] / dims_[0];
  for (int a = 1; a < 3; ++a) voxel = std::min(voxel, 2.0 * half_[a] / dims_[a]);
  const double march = 0.5 * cell_ * voxel;
  const double stop_log = early_termination ? std::log(std::max(1e-30, 1.0 - double(termination_alpha))) : -1e300;
  double sum_samples = 0, sum_depth = 0;
  int hits = 0;
  for (const ProbeRay& p : probes) {
    Vec3f d = camera.ray_direction(p.x, p.y, width, height);
    double t0 = 0, t1 = 1e30;
    bool miss = false;
    for (int a = 0; a < 3; ++a) {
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
    ++hits;
    sum_depth += t1 - t0;
    double log_trans = 0.0, occupied_len = 0;
    const double inv_base = 1.0 / base_step_;
    for (double t = t0; t < t1; t += march) {
      double len = std::min(march, t1 - t);
      double tm = t + 0.5 * len;
      int vx[3];
      for (int a = 0; a < 3; ++a) {
        double tc = (eye[a] + tm * d[a] + half_[a]) / (2.0 * half_[a]);
        vx[a] = std::clamp(static_cast<int>(tc * dims_[a]), 0, dims_[a] - 1);
      }
      std::size_t block = (static_cast<std::size_t>(vx[2] / kBlockSize) * ranges_.blocks[1] + vx[1] / kBlockSize) *
                              ranges_.blocks[0] + vx[0] / kBlockSize;
      if (!occupied_[block]) continue;  // skipped: no samples, no opacity
      std::size_t cell = (static_cast<std::size_t>(vx[2] / cell_) * cell_counts_[1] + vx[1] / cell_) * cell_counts_[0] +
                         vx[0] / cell_;
      occupied_len += len;
      log_trans += static_cast<double>(log_transmittance_[cell]) * len * inv_base;
      if (log_trans < stop_log) break;
    }
    double samples = occupied_len / (base_step_ * std::max(p.step_factor, 1e-3f));
    sum_samples += samples;
    e.max_samples = std::max(e.max_samples, samples);
  }
  e.hit_fraction = static_cast<double>(hits) / static_cast<double>(probes.size());
  e.samples_per_ray = sum_samples / static_cast<double>(probes.size());
  e.box_depth = sum_depth / static_cast<double>(probes.size());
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
