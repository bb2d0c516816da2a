// The transfer-function parser (text and JSON forms; the first byte picks) and the
// name/spec lookup. A function that parses must validate and evaluate to finite colours.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_util.hpp"
#include "gazecast/renderer/transfer_function.hpp"

using namespace gazecast::renderer;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  auto tf = parse_transfer_function(text, data[0] & 1);
  if (!tf.ok()) {
    GAZECAST_FUZZ_CHECK(!tf.error().message.empty());
  } else {
    GAZECAST_FUZZ_CHECK(tf.value().validate().ok());
    for (const auto& rgba : tf.value().table())
      for (float v : rgba) GAZECAST_FUZZ_CHECK(std::isfinite(v));
  }
  if (size < 64 && (data[0] & 2)) (void)preset(text);
  return 0;
}
