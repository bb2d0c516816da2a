// Wall-layout config parsing (explicit node list or a grid). A layout that parses must
// validate and survive to_json -> parse_layout unchanged.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include <nlohmann/json.hpp>

#include "fuzz_util.hpp"
#include "gazecast/encoder/layout.hpp"

using namespace gazecast::encoder;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto layout = parse_layout(text);
  if (!layout.ok()) {
    GAZECAST_FUZZ_CHECK(!layout.error().message.empty());
    return 0;
  }
  GAZECAST_FUZZ_CHECK(validate(layout.value()).ok());
  const WallLayout& a = layout.value();
  auto again = parse_layout(to_json(a).dump());
  GAZECAST_FUZZ_CHECK(again.ok());
  // Unchanged: every field, exactly (nlohmann writes doubles so they read back bit for bit).
  const WallLayout& b = again.value();
  GAZECAST_FUZZ_CHECK(a.width_px == b.width_px && a.height_px == b.height_px);
  GAZECAST_FUZZ_CHECK(a.width_m == b.width_m && a.height_m == b.height_m);
  GAZECAST_FUZZ_CHECK(a.nodes.size() == b.nodes.size());
  for (std::size_t i = 0; i < a.nodes.size(); ++i) {
    const NodeRegion &p = a.nodes[i], &q = b.nodes[i];
    GAZECAST_FUZZ_CHECK(p.name == q.name && p.x == q.x && p.y == q.y && p.width == q.width && p.height == q.height);
  }
  GAZECAST_FUZZ_CHECK(validate(b).ok());
  return 0;
}
