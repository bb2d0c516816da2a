#pragma once
// Quality of a foveated image against the regular (dense) one, split by eccentricity from the
// gaze: PSNR and SSIM (gazecast::quality: luma, 8x8 windows every 4 pixels, each window placed by
// its centre pixel) in the fovea and the periphery,
// per eccentricity ring, and a foveation-weighted quality index (FWQI, Wang, Bovik et al. 2001:
// local SSIM weighted by the local cutoff frequency of the eye - Geisler-Perry, capped at the
// display's Nyquist frequency).
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/foveation/geometry.hpp"

namespace gazecast::renderer {

// PSNR and SSIM sums as gazecast::quality defines them (luma, 99 dB cap; pool, then read).
using QualitySum = quality::QualitySum;

struct FoveatedQuality {
  QualitySum fovea, periphery;
  std::vector<QualitySum> rings;  // ring i: eccentricity [i * ring_deg, (i + 1) * ring_deg)
  double fwqi_num = 0, fwqi_den = 0;
  void add(const FoveatedQuality& o);
  double fwqi() const { return fwqi_den > 0 ? fwqi_num / fwqi_den : 0.0; }
};

struct QualityOptions {
  double fovea_deg = 2.5;
  double ring_deg = 2.5;
  int rings = 12;
};

FoveatedQuality compare_foveated(const ImageRGBA8& test, const ImageRGBA8& reference, const foveation::View& view,
                                 const foveation::AcuityParams& acuity, double gaze_x, double gaze_y,
                                 const QualityOptions& options = {});

}  // namespace gazecast::renderer
