// The NIfTI-1 loader on arbitrary bytes, as .nii and (gzip-compressed by the harness, so the
// mutations land in the header and data, not in the deflate stream) as .nii.gz. The first
// byte picks which. A volume that loads must validate.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz_util.hpp"
#include "gazecast/renderer/volume.hpp"

using namespace gazecast::renderer;
namespace gf = gazecast::fuzz;

namespace {

std::vector<std::uint8_t> gzip(const std::uint8_t* data, std::size_t size) {
  z_stream z{};
  if (deflateInit2(&z, 1, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) return {};
  std::vector<std::uint8_t> out(deflateBound(&z, static_cast<uLong>(size)) + 32);
  z.next_in = const_cast<Bytef*>(data);
  z.avail_in = static_cast<uInt>(size);
  z.next_out = out.data();
  z.avail_out = static_cast<uInt>(out.size());
  deflate(&z, Z_FINISH);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const bool gz = data[0] & 1;
  const auto path = gf::scratch_dir() / (gz ? "input.nii.gz" : "input.nii");
  if (gz) {
    gf::write_bytes(path, gzip(data + 1, size - 1));
  } else {
    gf::write_bytes(path, std::span<const std::uint8_t>(data + 1, size - 1));
  }
  auto v = load_volume(path);
  if (!v.ok()) {
    GAZECAST_FUZZ_CHECK(!v.error().message.empty());
    return 0;
  }
  GAZECAST_FUZZ_CHECK(v.value().validate().ok());
  GAZECAST_FUZZ_CHECK(v.value().data.size() == v.value().voxel_count() * voxel_bytes(v.value().format));
  return 0;
}
