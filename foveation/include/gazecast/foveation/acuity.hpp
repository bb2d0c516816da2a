#pragma once
// Acuity models: how fine a detail the eye resolves at an eccentricity, and the sampling density
// (rays per pixel) each model asks for. All three forms of the thesis' chapter 2 and 6 live here.
#include <string>
#include <string_view>

namespace gazecast::foveation {

enum class AcuityModel {
  // Minimum angle of resolution grows linearly: MAR(e) = w0 + m * e (Guenter et al. 2012).
  linear_mar,
  // Contrast threshold CT(f, e) = CT0 * exp(alpha * f * (e + e2) / e2) (Geisler and Perry 1998);
  // the cutoff frequency is where CT reaches 1.
  geisler_perry,
  // The thesis' sampling mask: full density in the fovea, a Gaussian fall-off outside it.
  gaussian,
};

const char* to_string(AcuityModel m);
bool parse_acuity_model(std::string_view text, AcuityModel& out);

struct AcuityParams {
  AcuityModel model = AcuityModel::gaussian;
  // Per-user calibration: > 1 for a viewer who resolves finer detail than the average adult
  // under 50 (every model then asks for more samples), < 1 for coarser.
  double user_scale = 1.0;

  // linear_mar: w0 = 1/48 deg (20/20 foveal acuity); m from 0.022 to 0.0275 (Guenter et al.).
  double mar_w0_deg = 1.0 / 48.0;
  double mar_slope = 0.0275;

  // geisler_perry: published constants; CT0 = 1/64 is the minimal contrast threshold.
  double gp_alpha = 0.106;
  double gp_e2_deg = 2.3;
  double gp_ct0 = 1.0 / 64.0;

  // gaussian: the fovea (radius 2.5 deg) is sampled at one ray per pixel; outside it the
  // density falls as exp(-(e - r)^2 / (2 sigma^2)). sigma = 1.0 deg keeps a 1024^2 viewport on
  // the thesis' monitor under 8% rays (see docs/ARCHITECTURE.md, the foveation report).
  double fovea_radius_deg = 2.5;
  double gaussian_sigma_deg = 1.0;

  // No model goes below this density: the periphery keeps about one ray per 16x16 pixels.
  double density_floor = 1.0 / 255.0;

  // Rays may step at most this many times the base step (half a voxel) in the far periphery.
  double max_step_factor = 4.0;

  // Eccentricity (deg) inside the fovea where the step factor starts to grow (the MAR ratio to
  // its value there, up to the fovea's edge; beyond the edge at least that and otherwise the
  // usual curve); negative: the fovea's edge.
  double step_start_deg = -1.0;

  // Acuity cap on the density: k > 0 caps every model's density at (k * pixel / MAR(e))^2, i.e.
  // k samples per minimum angle of resolution of the linear model (k = 1: its Nyquist rate).
  // 0: no cap (the gaussian model then samples the whole fovea at one ray per pixel).
  double mar_samples = 0.0;
};

// Minimum angle of resolution in degrees at eccentricity e (linear model, scaled by the user).
double mar_deg(const AcuityParams& p, double eccentricity_deg);

// Geisler-Perry cutoff frequency in cycles/degree at eccentricity e (scaled by the user).
double gp_cutoff_cpd(const AcuityParams& p, double eccentricity_deg);

// Rays per pixel that the chosen model asks for at eccentricity e on a display whose pixel
// subtends `pixel_deg` degrees; in [density_floor, 1] (a display cannot show more than one
// sample per pixel: its Nyquist limit).
double sampling_density(const AcuityParams& p, double eccentricity_deg, double pixel_deg);

// Factor on the base step along a ray at eccentricity e: 1 inside the fovea, growing as the
// linear MAR grows relative to its value at the foveal edge, at most max_step_factor (with
// step_start_deg: growing from there already, see above).
double step_factor(const AcuityParams& p, double eccentricity_deg);

}  // namespace gazecast::foveation
