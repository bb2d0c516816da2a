#pragma once
// Foveation prefilter (Geisler and Perry 1998): before the encoder sees a picture, each region
// is low-passed to the finest detail any tracked viewer resolves there, so x264 spends no bits
// on detail nobody can see, whatever the QP. QP 51 is H.264's ceiling; this is the way past it.
// docs/ENCODER.md, "Foveation prefilter".
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gazecast/encoder/frame.hpp"
#include "gazecast/foveation/acuity_qp.hpp"

namespace gazecast::encoder {

struct PrefilterParams {
  bool enabled = true;  // with Regions::acuity (gazecast-bench stream / gazecast-server --no-prefilter)
  // Pyramid level of a macroblock: log2(detail_px) - level_offset, within [0, max_level]. Level k
  // (k reductions by the binomial [1 4 6 4 1] / 16 and bilinear expansion) is close to a
  // Gaussian of sigma sqrt((4^k - 1) / 3) px, which halves a grating of half-period about
  // 1.4 x 2^k px: offset 0.5 puts that half-amplitude point at the viewer's resolvable detail,
  // where the Geisler-Perry threshold needs full contrast (CT = 1) to see anything.
  double level_offset = 0.5;
  int max_level = 6;
  // Untouched within this eccentricity of any viewer's gaze (the acuity models' fovea).
  double fovea_deg = 2.5;
};

// Per macroblock (16x16 luma, raster order) the pyramid level the prefilter blends to; 0 keeps
// the macroblock's pixels bit-identical.
struct BlurMap {
  int mb_width = 0;
  int mb_height = 0;
  std::vector<float> level;
  float max_level() const;
};

// level = clamp(log2(detail) - level_offset, 0, max_level) per macroblock.
BlurMap blur_map(const foveation::DetailMap& detail, const PrefilterParams& params);

// The filter with its scratch buffers (one per plane, reused from frame to frame). The level
// is interpolated bilinearly between macroblock corners, each corner taking the least level of
// the macroblocks that share it: it is continuous across macroblock edges (no block edges in
// the picture) and never above a macroblock's own level (a fovea macroblock stays exact).
// Per pixel the picture is a blend of Gaussian pyramid levels (Burt-Adelson collapse with a
// weight clamp(level - k, 0, 1) at level k).
class Prefilter {
 public:
  // Filters a 4:2:0 picture in place: luma with the map's levels on 16-px macroblocks, chroma
  // (a chroma pixel spans two luma pixels) one level lower on 8-px ones. Unless `threads` is 1, a
  // second thread builds luma's pyramid while the caller filters chroma, then both share luma's
  // full-resolution rows; the pixels are the same as with one thread.
  void apply(std::uint8_t* const planes[3], const int strides[3], int width, int height, const BlurMap& map,
             int threads = 0);
  void apply(Yuv420Image& image, const BlurMap& map, int threads = 0);

  // One plane in place: level(pixel) - level_shift on macroblocks of mb_px plane pixels.
  void apply_plane(std::uint8_t* data, std::ptrdiff_t stride, int width, int height, const BlurMap& map, int mb_px,
                   int level_shift);

 private:
  struct RowBuffers {
    std::vector<float> col, up;  // one row of the level above, expanded
    std::vector<float> rc;       // the row's corner levels
  };
  struct Workspace {
    std::vector<std::vector<float>> levels;  // level k >= 1, tightly packed
    std::vector<float> tmp;                  // a reduction's vertical pass
    std::vector<std::uint16_t> tmp16;        // the same for the 8-bit plane
    std::vector<float> corners;
    std::vector<int> w, h;                   // each level's size (level 0: the plane)
    bool active = false;
    RowBuffers rows;
  };
  // Corner levels and the Gaussian pyramid; false when the plane stays as it is.
  bool prepare(Workspace& ws, const std::uint8_t* data, std::ptrdiff_t stride, int width, int height, const BlurMap& map,
               int level_shift);
  // Rows [j0, j1) of level k (0: the plane itself), from level k + 1 already collapsed.
  void collapse(Workspace& ws, RowBuffers& buf, std::uint8_t* data, std::ptrdiff_t stride, const BlurMap& map,
                int mb_px, int k, int j0, int j1);
  void filter(Workspace& ws, std::uint8_t* data, std::ptrdiff_t stride, int width, int height, const BlurMap& map,
              int mb_px, int level_shift);
  Workspace ws_[3];
  RowBuffers helper_rows_;  // the calling thread's share of luma's full-resolution rows
};

}  // namespace gazecast::encoder
