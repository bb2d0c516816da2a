#include "gazecast/foveation/acuity.hpp"

#include <algorithm>
#include <cmath>

namespace gazecast::foveation {

const char* to_string(AcuityModel m) {
  switch (m) {
    case AcuityModel::linear_mar: return "linear-mar";
    case AcuityModel::geisler_perry: return "geisler-perry";
    case AcuityModel::gaussian: return "gaussian";
  }
  return "?";
}

bool parse_acuity_model(std::string_view text, AcuityModel& out) {
  for (AcuityModel m : {AcuityModel::linear_mar, AcuityModel::geisler_perry, AcuityModel::gaussian}) {
    if (text == to_string(m)) {
      out = m;
      return true;
    }
  }
  return false;
}

double mar_deg(const AcuityParams& p, double e) {
  return (p.mar_w0_deg + p.mar_slope * std::max(0.0, e)) / p.user_scale;
}

double gp_cutoff_cpd(const AcuityParams& p, double e) {
  return p.user_scale * p.gp_e2_deg * std::log(1.0 / p.gp_ct0) / (p.gp_alpha * (std::max(0.0, e) + p.gp_e2_deg));
}

double sampling_density(const AcuityParams& p, double e, double pixel_deg) {
  double d = 1.0;
  switch (p.model) {
    case AcuityModel::linear_mar: {
      // One sample per MAR x MAR patch.
      double r = pixel_deg / mar_deg(p, e);
      d = r * r;
      break;
    }
    case AcuityModel::geisler_perry: {
      // Nyquist: two samples per cycle of the finest visible frequency.
      double r = 2.0 * gp_cutoff_cpd(p, e) * pixel_deg;
      d = r * r;
      break;
    }
    case AcuityModel::gaussian: {
      double radius = p.fovea_radius_deg * p.user_scale;
      double sigma = p.gaussian_sigma_deg * p.user_scale;
      double over = std::max(0.0, e - radius);
      d = std::exp(-over * over / (2.0 * sigma * sigma));
      break;
    }
  }
  if (p.mar_samples > 0) {
    double r = p.mar_samples * pixel_deg / mar_deg(p, e);
    d = std::min(d, r * r);
  }
  return std::clamp(d, p.density_floor, 1.0);
}

double step_factor(const AcuityParams& p, double e) {
  auto mar = [&](double x) { return p.mar_w0_deg + p.mar_slope * x; };
  const double edge = p.fovea_radius_deg;
  double f = e <= edge ? 1.0 : mar(e) / mar(edge);
  if (p.step_start_deg >= 0 && p.step_start_deg < edge && e > p.step_start_deg) {
    // Coarsening from step_start_deg: the MAR ratio to its value there, up to the fovea's edge;
    // beyond it the factor stays at least that edge value and follows the usual curve once that
    // is larger, so the periphery steps no coarser than it does without the early start.
    f = std::max(f, mar(std::min(e, edge)) / mar(p.step_start_deg));
  }
  return std::clamp(f / p.user_scale, 1.0, p.max_step_factor);
}

}  // namespace gazecast::foveation
