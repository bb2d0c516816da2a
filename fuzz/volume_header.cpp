// The text-descriptor volume loaders (.dat, .mhd, .mha) on arbitrary descriptor text, with a
// fixed 4x4x4 data file ("data.raw", 128 bytes: enough for 16-bit voxels) beside it, so a
// descriptor that names it reaches the size checks and the conversion. The first byte picks
// the extension. A volume that loads must validate.
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <vector>

#include "fuzz_util.hpp"
#include "gazecast/renderer/volume.hpp"

using namespace gazecast::renderer;
namespace gf = gazecast::fuzz;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const bool once = [] {
    std::vector<std::uint8_t> raw(128);
    for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<std::uint8_t>(i * 37u);
    gf::write_bytes(gf::scratch_dir() / "data.raw", raw);
    return true;
  }();
  (void)once;
  if (size == 0) return 0;
  static const char* const kExt[] = {".dat", ".mhd", ".mha"};
  const auto path = gf::scratch_dir() / (std::string("input") + kExt[data[0] % 3]);
  gf::write_text(path, std::string_view(reinterpret_cast<const char*>(data + 1), size - 1));
  auto v = load_volume(path);
  if (!v.ok()) {
    GAZECAST_FUZZ_CHECK(!v.error().message.empty());
    return 0;
  }
  GAZECAST_FUZZ_CHECK(v.value().validate().ok());
  GAZECAST_FUZZ_CHECK(v.value().data.size() == v.value().voxel_count() * voxel_bytes(v.value().format));
  return 0;
}
