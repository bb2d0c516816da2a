#pragma once
// What a frame will cost, estimated before it is drawn (issue 15; thesis chapter 4.2): the
// volume is summarised once into cells (4^3 voxels, the renderer's skipping block) with a value
// histogram each, and the renderer's skipping blocks (kSkipBlockSize^3, the same per-block value
// ranges); a transfer function turns every cell's histogram into its mean transmittance per base
// step (thesis: opacity histograms H_alpha) and the share of its voxels that are visible, and the
// blocks into the renderer's Chebyshev distance field. A few hundred probe rays are then marched
// on the CPU the way raycast.comp walks a ray - a jump out of the empty cube of blocks the
// distance field names, samples only inside occupied blocks - stopping where the expected
// accumulated opacity passes the early-termination threshold, to give the samples a ray will take
// (thesis: D'_ERT - D_front, from its ERT pre-pass), how many of them are shaded (alpha > 0: the
// shader's six-fetch gradient) and the jumps.
//
// The thesis draws random opacities from the block histograms on the GPU; here the expected
// transmittance is used (deterministic, no PRNG), which is exact for cells of uniform opacity and
// optimistic about termination behind cells that mix empty and opaque voxels. The regressor on
// top (adapt.hpp) learns what is left.
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gazecast::renderer {

// One probe: a continuous pixel position, the ray's own step factor (1 for dense frames, the
// foveated factor of its eccentricity otherwise) and the accumulated alpha it stops at (the
// foveated renderer's rays beyond the fovea's edge stop earlier; negative: the estimate's
// termination_alpha).
struct ProbeRay {
  float x = 0, y = 0;
  float step_factor = 1;
  float termination_alpha = -1;
};

struct CostEstimate {
  double samples_per_ray = 0;  // mean over probes of the samples at step scale 1
  double shaded_per_ray = 0;   // of them, the ones at a visible (alpha > 0) value
  double jumps_per_ray = 0;    // empty-space jumps (distance-field reads that skip)
  double max_samples = 0;      // the longest probe's (the wavefront's straggler)
  double box_depth = 0;        // mean world length of the probes inside the volume box
  double hit_fraction = 0;     // probes that enter the box
  int probes = 0;
};

class VolumeCostModel {
 public:
  VolumeCostModel() = default;
  static VolumeCostModel create(const Volume& volume, int cell_voxels = kSkipBlockSize);
  // Cell transmittances and visible shares, block occupancy and the distance field (the
  // renderer's rules, renderer.cpp upload_transfer_function) under a transfer function.
  void set_transfer_function(const TransferFunction& tf);
  // termination_alpha: where a probe without its own alpha stops (early_termination off: none stops).
  CostEstimate estimate(const Camera& camera, int width, int height, std::span<const ProbeRay> probes,
                        bool early_termination = true, float termination_alpha = 0.99f) const;
  double base_step() const { return base_step_; }
  bool empty() const { return cells_ == 0; }

 private:
  static constexpr int kBins = 32;
  std::array<int, 3> dims_{0, 0, 0};
  std::array<double, 3> half_{0, 0, 0};
  int cell_ = 8;
  std::array<int, 3> cell_counts_{0, 0, 0};
  std::size_t cells_ = 0;
  std::vector<std::uint16_t> histograms_;  // cells_ x kBins (cells of at most 16^3 voxels)
  std::vector<float> log_transmittance_;   // per cell: log of the mean transmittance per base step
  std::vector<float> visible_;             // per cell: share of its voxels with alpha > 0
  BlockRanges ranges_;                     // the renderer's skipping blocks (kSkipBlockSize^3)
  std::vector<std::uint32_t> distance_;    // per block: Chebyshev distance to an occupied one
  double base_step_ = 0;
};

// An n x n grid of probes over a width x height viewport (step factor 1).
std::vector<ProbeRay> grid_probes(int width, int height, int n);

}  // namespace gazecast::renderer
