// The sampling-mask loader on arbitrary bytes. If the first byte is odd, the harness repairs
// both CRC-32s of the rest before parsing, so mutations reach the size checks and the
// validation of rays and weights instead of stopping at the checksum. A mask that parses must
// validate, and what it serialises to must parse back to the same bytes.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>
#include <vector>

#include "fuzz_util.hpp"
#include "gazecast/stippling/mask.hpp"

using namespace gazecast::stippling;

namespace {

std::uint32_t crc_of(const std::uint8_t* p, std::size_t n) {
  uLong c = ::crc32(0L, Z_NULL, 0);
  while (n > 0) {
    const auto chunk = static_cast<uInt>(std::min<std::size_t>(n, 1u << 30));
    c = ::crc32(c, p, chunk);
    p += chunk;
    n -= chunk;
  }
  return static_cast<std::uint32_t>(c);
}

void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}

// Layout (mask.cpp): magic, version, header_bytes at offset 12, ..., payload CRC at
// header_bytes - 8, header CRC at header_bytes - 4, then the payload.
void repair_crcs(std::vector<std::uint8_t>& b) {
  if (b.size() < 16) return;
  std::uint32_t header_bytes = 0;
  for (int i = 0; i < 4; ++i) header_bytes |= static_cast<std::uint32_t>(b[12 + i]) << (8 * i);
  if (header_bytes < 24 || header_bytes > b.size()) return;
  put_u32(b.data() + header_bytes - 8, crc_of(b.data() + header_bytes, b.size() - header_bytes));
  put_u32(b.data() + header_bytes - 4, crc_of(b.data(), header_bytes - 4));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  std::vector<std::uint8_t> bytes(data + 1, data + size);
  if (data[0] & 1) repair_crcs(bytes);
  MaskExpectation expect;
  if (data[0] & 2) expect = {2, 2};
  auto mask = parse_sampling_mask(bytes, expect);
  if (!mask.ok()) {
    GAZECAST_FUZZ_CHECK(!mask.error().message.empty());
    return 0;
  }
  GAZECAST_FUZZ_CHECK(validate_sampling_mask(mask.value()).ok());
  // The writer's bytes read back to the same mask (the input itself may differ: the reserved
  // header word is not checked on read).
  const auto again = serialise_sampling_mask(mask.value());
  auto reread = parse_sampling_mask(again, expect);
  GAZECAST_FUZZ_CHECK(reread.ok());
  GAZECAST_FUZZ_CHECK(serialise_sampling_mask(reread.value()) == again);
  if (!mask.value().neighbours.empty()) (void)rays_read_by_screen(mask.value(), 0, 0);
  return 0;
}
