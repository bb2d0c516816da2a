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
  auto again = parse_layout(to_json(layout.value()).dump());
  GAZECAST_FUZZ_CHECK(again.ok());
  GAZECAST_FUZZ_CHECK(again.value().nodes.size() == layout.value().nodes.size());
  return 0;
}
