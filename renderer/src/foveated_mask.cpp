#include "gazecast/renderer/foveated_mask.hpp"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "gazecast/common/log.hpp"

namespace gazecast::renderer {

std::filesystem::path default_mask_cache_dir() {
  if (const char* d = std::getenv("GAZECAST_MASK_CACHE"); d && *d) return d;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "gazecast" / "masks";
  if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "gazecast" / "masks";
  return std::filesystem::temp_directory_path() / "gazecast-masks";
}

std::string mask_cache_name(const stippling::StippleConfig& c) {
  // Every parameter that changes the mask, printed exactly (hex floats), then FNV-1a.
  std::ostringstream k;
  k << std::hexfloat << "v" << stippling::kMaskFormatVersion << ' ' << c.screen_width << ' ' << c.screen_height << ' '
    << c.display.width_px << ' ' << c.display.height_px << ' ' << c.display.width_m << ' ' << c.display.height_m << ' '
    << c.display.distance_m << ' ' << foveation::to_string(c.acuity.model) << ' ' << c.acuity.user_scale << ' '
    << c.acuity.mar_w0_deg << ' ' << c.acuity.mar_slope << ' ' << c.acuity.gp_alpha << ' ' << c.acuity.gp_e2_deg << ' '
    << c.acuity.gp_ct0 << ' ' << c.acuity.fovea_radius_deg << ' ' << c.acuity.gaussian_sigma_deg << ' '
    << c.acuity.density_floor << ' ' << c.acuity.max_step_factor << ' ' << c.acuity.mar_samples << ' ' << c.seed << ' ' << c.target_rays << ' '
    << c.eps0 << ' ' << c.eps_delta << ' ' << c.max_iterations << ' ' << c.slots << ' ' << c.max_slots << ' '
    << c.max_drop;
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char ch : k.str()) {
    h ^= ch;
    h *= 1099511628211ull;
  }
  char name[96];
  std::snprintf(name, sizeof(name), "mask-%dx%d-%016llx.mask", c.screen_width, c.screen_height,
                static_cast<unsigned long long>(h));
  return name;
}

Result<stippling::SamplingMask> cached_sampling_mask(const stippling::StippleConfig& config,
                                                     const std::filesystem::path& cache_dir, bool* built) {
  if (built) *built = false;
  stippling::MaskExpectation expect{config.screen_width, config.screen_height};
  std::filesystem::path file = cache_dir.empty() ? std::filesystem::path() : cache_dir / mask_cache_name(config);
  if (!file.empty()) {
    std::error_code ec;
    if (std::filesystem::exists(file, ec)) {
      auto m = stippling::load_sampling_mask(file, expect);
      if (m) {
        log::info("mask: loaded ", file.string(), " (", m->ray_count(), " rays)");
        return m;
      }
      log::warn("mask: ignoring the cached ", file.string(), ": ", m.error().message, "; building it again");
    }
  }
  log::info("mask: building the ", config.screen_width, "x", config.screen_height, " screen's mask (seed ", config.seed,
            ")");
  auto out = stippling::build_sampling_mask(config);
  if (!out) return out.error().wrap("building the sampling mask");
  if (built) *built = true;
  if (!file.empty()) {
    if (auto s = stippling::save_sampling_mask(file, out->mask); !s) {
      log::warn("mask: could not cache it: ", s.error().message);
    } else {
      log::info("mask: cached as ", file.string());
    }
  }
  return std::move(out->mask);
}

}  // namespace gazecast::renderer
