#pragma once
// Detailed synthetic wall content with camera motion, for tests and the stream benchmark:
// a tileable texture (value noise in several octaves, thin lines, rings, small glyph-like
// blocks: detail at every scale, like a data visualisation) seen by a camera that pans, zooms
// and turns slowly. Deterministic for a seed.
#include <cstdint>
#include <vector>

#include "gazecast/common/image.hpp"

namespace gazecast::encoder {

class SyntheticScene {
 public:
  // texture_size: edge of the square tileable texture (a power of two is fastest).
  explicit SyntheticScene(int texture_size = 2048, std::uint32_t seed = 1);

  // Renders frame `index` of a sequence at `fps` into `out` (resized to width x height).
  // pan_px_per_s: camera speed across the texture, in output pixels per second.
  void render(int index, int fps, int width, int height, ImageRGBA8& out, double pan_px_per_s = 240.0) const;

 private:
  int size_;
  std::vector<std::uint8_t> rgb_;  // size_ x size_ x 3
};

}  // namespace gazecast::encoder
