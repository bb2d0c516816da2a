#pragma once
// Sort-first rendering with balanced strips (volume content). Display nodes are the unit of
// encoding and sending, but not a good unit of rendering work: the volume covers some nodes more
// than others, and with whole nodes per rank the rank holding the busy ones sets the frame rate
// (measured on the 4-node wall: 58 and 75 ms per frame for the two ranks' halves). So each rank
// renders a vertical strip of the whole wall, full height, and the strips' borders move every
// frame towards equal cost, from the render times the ranks measured on the previous frame;
// pixels of a node that another rank rendered are sent to the node's rank (MPI) before encoding.

#include <vector>

namespace gazecast::client {

// K + 1 column borders of K strips covering [0, width): bounds[0] = 0, bounds[K] = width, each
// strip at least `quantum` columns wide and every inner border a multiple of `quantum` (fewer
// image size changes in the renderer).
std::vector<int> equal_strips(int width, int ranks, int quantum);

// The next frame's borders. `ms[r]`: what strip r took to render on the last frame. `bin_work`
// (optional): the work the last frame did in each bin of `quantum` columns across the wall
// (ceil(width / quantum) bins; e.g. volume samples plus a per-ray constant), the shape of the cost
// within each strip; without it the cost is taken as uniform within each strip. Each strip's
// shape is scaled to its measured time, the borders that split that profile into equal shares
// are the target, and each border moves `damping` of the way there (1: all the way), rounded to
// `quantum`. Times that are not positive and finite keep the borders as they are.
//
// The shape matters: a volume covers a few central columns of a wide wall, where a uniform
// profile puts a border into a dense region with a wrong slope and the borders oscillate
// (measured: 16 / 105 ms and 150 / 13 ms on alternate frames).
std::vector<int> rebalance_strips(const std::vector<int>& bounds, const std::vector<double>& ms, int quantum,
                                  double damping = 0.5, const std::vector<double>& bin_work = {});

// A rectangle of wall pixels [x, x + width) x [y, y + height).
struct WallRect {
  int x = 0, y = 0, width = 0, height = 0;
  bool empty() const { return width <= 0 || height <= 0; }
  friend bool operator==(const WallRect&, const WallRect&) = default;
};

// The part of `node` inside the strip of columns [x0, x1) (empty when they do not meet).
WallRect strip_part(const WallRect& node, int x0, int x1);

}  // namespace gazecast::client
