#pragma once
// Who looks at the wall when no tracker is attached: simulated users walking in front of it (the
// head positions a tracker would give). The synthetic content the server streams without a
// renderer is gazecast::encoder's SyntheticScene (encoder/synthetic.hpp), the only one.
#include <cstdint>
#include <vector>

#include "gazecast/foveation/geometry.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace gazecast::client {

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
