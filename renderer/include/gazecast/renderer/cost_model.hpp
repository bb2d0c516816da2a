#pragma once
// What a frame will cost, estimated before it is drawn (issue 15; thesis chapter 4.2): the
// volume is summarised once into coarse cells (8^3 voxels) with a value histogram each, and the
// renderer's 16^3 empty-space blocks; a transfer function turns every cell's histogram into its
// mean transmittance per base step (thesis: opacity histograms H_alpha), and a few hundred probe
// rays are marched through the cells on the CPU - skipping the blocks the renderer skips and
// stopping where the expected accumulated opacity passes the early-termination threshold - to
// give the samples a ray will take (thesis: D'_ERT - D_front, from its ERT pre-pass).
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

// One probe: a continuous pixel position and the ray's own step factor (1 for dense frames,
// the foveated factor of its eccentricity otherwise).
struct ProbeRay {
  float x = 0, y = 0;
  float step_factor = 1;
};

struct CostEstimate {
  double samples_per_ray = 0;  // mean over probes of the samples at step scale 1
  double max_samples = 0;      // the longest probe's (the wavefront's straggler)
  double box_depth = 0;        // mean world length of the probes inside the volume box
  double hit_fraction = 0;     // probes that enter the box
  int probes = 0;
};

class VolumeCostModel {
 public:
  VolumeCostModel() = default;
  static VolumeCostModel create(const Volume& volume, int cell_voxels = 8);
  // Cell transmittances and block occupancy (the renderer's rule) under a transfer function.
  void set_transfer_function(const TransferFunction& tf);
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
  std::vector<std::uint32_t> histograms_;  // cells_ x kBins
  std::vector<float> log_transmittance_;   // per cell: log of the mean transmittance per base step
  BlockRanges ranges_;
  std::vector<std::uint8_t> occupied_;     // per 16^3 block
  double base_step_ = 0;
};

// An n x n grid of probes over a width x height viewport (step factor 1).
std::vector<ProbeRay> grid_probes(int width, int height, int n);

}  // namespace gazecast::renderer
