#pragma once
// What the server streams and who looks at it, when no renderer or tracker is attached:
// synthetic moving content cut per node region (drawn in wall coordinates, so tiles line up),
// and simulated users walking in front of the wall (the head positions a tracker would give).
#include <cstdint>
#include <vector>

#include "gazecast/client/tile_codec.hpp"
#include "gazecast/foveation/geometry.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace gazecast::client {

// Node picture for frame `frame` of a wall `wall_w` x `wall_h`: the node covers wall pixels
// [x, x + pic.width) x [y, y + pic.height). Moving gradient, bars and a bouncing square.
void draw_synthetic(Picture& pic, std::int64_t frame, int x, int y, int wall_w, int wall_h);

// Users walking along the wall at varying distance, looking straight at it. Deterministic.
class Walkers {
 public:
  Walkers(const foveation::Wall& wall, int users, double speed_m_s = 0.8);
  std::vector<foveation::Vec3> heads_at(double t_s) const;
  // foveation::foveal_region of every user (empty regions left out), wall pixels.
  std::vector<foveation::PixelRect> regions_at(double t_s) const;

 private:
  foveation::Wall wall_;
  int users_;
  double speed_;
};

}  // namespace gazecast::client
