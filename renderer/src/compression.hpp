#pragma once
// zlib helpers shared by the loaders (internal).
#include <cstdint>
#include <filesystem>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::renderer {

// Inflates a zlib stream that must expand to exactly `expected` bytes.
Result<std::vector<std::uint8_t>> inflate_zlib(const std::vector<std::uint8_t>& compressed, std::size_t expected);
// Reads a file, gunzipping it when it is gzip-compressed (plain files pass through).
Result<std::vector<std::uint8_t>> read_maybe_gzip(const std::filesystem::path& path);

}  // namespace gazecast::renderer
