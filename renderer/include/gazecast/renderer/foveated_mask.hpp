#pragma once
// Sampling masks for foveated rendering, built in-process with the stippling library and kept in
// a cache folder keyed by every build parameter (a 1024x1024 screen's mask takes seconds to tens
// of seconds to build; loading it takes a fraction of that).
#include <filesystem>
#include <string>

#include "gazecast/common/result.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gazecast::renderer {

// $GAZECAST_MASK_CACHE, else $XDG_CACHE_HOME/gazecast/masks, else ~/.cache/gazecast/masks.
std::filesystem::path default_mask_cache_dir();

// The cache file name for a configuration: mask-<w>x<h>-<16 hex digits of a parameter hash>.mask.
std::string mask_cache_name(const stippling::StippleConfig& config);

// Loads the cached mask for `config` or builds and caches it. `built` (optional) tells which.
// An empty cache_dir builds without caching.
Result<stippling::SamplingMask> cached_sampling_mask(const stippling::StippleConfig& config,
                                                     const std::filesystem::path& cache_dir, bool* built = nullptr);

}  // namespace gazecast::renderer
