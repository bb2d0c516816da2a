// NIfTI-1 single-file reader (.nii / .nii.gz), written against the NIfTI-1 header layout
// (348 bytes, magic "n+1" at byte 344), plus the zlib helpers the loaders share.
#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

#include "compression.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gazecast::renderer {
namespace fs = std::filesystem;

Result<std::vector<std::uint8_t>> inflate_zlib(const std::vector<std::uint8_t>& compressed, std::size_t expected) {
  std::vector<std::uint8_t> out(expected);
  uLongf size = static_cast<uLongf>(expected);
  int r = uncompress(out.data(), &size, compressed.data(), static_cast<uLong>(compressed.size()));
  if (r == Z_BUF_ERROR) return Error{"compressed voxel data expands to more than the " + std::to_string(expected) + " bytes the header asks for"};
  if (r != Z_OK) return Error{std::string("corrupt zlib voxel data (") + zError(r) + ")"};
  if (size != expected) {
    return Error{"size mismatch: compressed voxel data expands to " + std::to_string(size) + " bytes, the header asks for " +
                 std::to_string(expected)};
  }
  return out;
}

Result<std::vector<std::uint8_t>> read_maybe_gzip(const fs::path& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (!f) return Error{path.string() + ": cannot open"};
  gzbuffer(f, 1 << 17);
  std::vector<std::uint8_t> out;
  std::vector<std::uint8_t> chunk(1 << 16);  // small files are common (and fuzzed): no 1 MiB per call
  for (;;) {
    int n = gzread(f, chunk.data(), static_cast<unsigned>(chunk.size()));
    if (n < 0) {
      int err = 0;
      std::string msg = gzerror(f, &err);
      gzclose(f);
      return Error{path.string() + ": corrupt or truncated gzip data (" + msg + ")"};
    }
    if (n == 0) break;
    out.insert(out.end(), chunk.begin(), chunk.begin() + n);
  }
  gzclose(f);
  return out;
}

namespace {

template <class T>
T get(const std::vector<std::uint8_t>& b, std::size_t off, bool swap) {
  T v;
  std::memcpy(&v, b.data() + off, sizeof(T));
  if (swap) {
    auto* p = reinterpret_cast<std::uint8_t*>(&v);
    std::reverse(p, p + sizeof(T));
  }
  return v;
}

template <class T>
void convert_to_float(const std::uint8_t* src, std::size_t n, bool swap, double slope, double inter, std::vector<std::byte>& out) {
  out.resize(n * 4);
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, src + i * sizeof(T), sizeof(T));
    if (swap) {
      auto* p = reinterpret_cast<std::uint8_t*>(&v);
      std::reverse(p, p + sizeof(T));
    }
    float f = static_cast<float>(static_cast<double>(v) * slope + inter);
    std::memcpy(out.data() + i * 4, &f, 4);
  }
}

}  // namespace

Result<Volume> load_nifti(const fs::path& path) {
  const std::string where = path.string();
  auto bytes = read_maybe_gzip(path);
  if (!bytes) return bytes.error();
  const auto& b = *bytes;
  if (b.size() < 348) return Error{where + ": malformed NIfTI header: file has " + std::to_string(b.size()) + " bytes, a header needs 348"};
  std::int32_t sizeof_hdr = get<std::int32_t>(b, 0, false);
  bool swap = false;
  if (sizeof_hdr != 348) {
    if (get<std::int32_t>(b, 0, true) == 348) {
      swap = true;
    } else {
      return Error{where + ": malformed NIfTI header: sizeof_hdr is " + std::to_string(sizeof_hdr) + ", expected 348"};
    }
  }
  const char* magic = reinterpret_cast<const char*>(b.data() + 344);
  if (std::memcmp(magic, "ni1\0", 4) == 0) {
    return Error{where + ": two-file NIfTI (.hdr + .img) is not supported; convert to a single .nii"};
  }
  if (std::memcmp(magic, "n+1\0", 4) != 0) {
    return Error{where + ": malformed NIfTI header: magic is not \"n+1\" (NIfTI-2 and Analyze 7.5 are not supported)"};
  }
  std::int16_t dim[8];
  for (int i = 0; i < 8; ++i) dim[i] = get<std::int16_t>(b, 40 + 2 * i, swap);
  if (dim[0] < 3 || dim[0] > 7) return Error{where + ": malformed NIfTI header: dim[0] = " + std::to_string(dim[0])};
  for (int i = 4; i <= dim[0]; ++i) {
    if (dim[i] > 1) return Error{where + ": only 3D NIfTI volumes are supported (dim[" + std::to_string(i) + "] = " + std::to_string(dim[i]) + ")"};
  }
  Volume v;
  v.dims = {dim[1], dim[2], dim[3]};
  for (int a = 0; a < 3; ++a) {
    if (v.dims[a] <= 0) return Error{where + ": malformed NIfTI header: dim[" + std::to_string(a + 1) + "] = " + std::to_string(v.dims[a])};
  }
  for (int a = 0; a < 3; ++a) {
    float p = std::fabs(get<float>(b, 76 + 4 * (a + 1), swap));
    v.spacing[a] = (std::isfinite(p) && p > 0) ? p : 1.0;
  }
  std::int16_t datatype = get<std::int16_t>(b, 70, swap);
  float vox_offset = get<float>(b, 108, swap);
  float slope = get<float>(b, 112, swap);
  float inter = get<float>(b, 116, swap);
  if (!std::isfinite(vox_offset) || vox_offset < 348) {
    return Error{where + ": malformed NIfTI header: vox_offset " + std::to_string(vox_offset) + " < 348"};
  }
  if (static_cast<double>(vox_offset) > static_cast<double>(b.size())) {
    return Error{where + ": malformed NIfTI header: vox_offset " + std::to_string(vox_offset) + " is past the end of the " +
                 std::to_string(b.size()) + "-byte file"};
  }
  std::size_t width = 0;
  switch (datatype) {
    case 2: case 256: width = 1; break;      // uint8, int8
    case 4: case 512: width = 2; break;      // int16, uint16
    case 8: case 16: case 768: width = 4; break;  // int32, float32, uint32
    case 64: width = 8; break;               // float64
    default:
      return Error{where + ": unsupported NIfTI datatype " + std::to_string(datatype) +
                   " (supported: uint8, int8, int16, uint16, int32, uint32, float32, float64)"};
  }
  std::size_t offset = static_cast<std::size_t>(vox_offset);
  std::size_t expected = v.voxel_count() * width;
  if (b.size() < offset || b.size() - offset < expected) {
    std::size_t have = b.size() > offset ? b.size() - offset : 0;
    return Error{where + ": size mismatch: " + std::to_string(have) + " bytes of voxel data, the header asks for " +
                 std::to_string(expected)};
  }
  const std::uint8_t* src = b.data() + offset;
  bool scaled = std::isfinite(slope) && slope != 0 && !(slope == 1 && inter == 0);
  double s = scaled ? slope : 1.0, o = scaled ? inter : 0.0;
  std::size_t n = v.voxel_count();
  if (!scaled && datatype == 2) {
    v.format = VoxelFormat::u8;
    v.data.resize(n);
    std::memcpy(v.data.data(), src, n);
  } else if (!scaled && datatype == 512) {
    v.format = VoxelFormat::u16;
    v.data.resize(n * 2);
    std::memcpy(v.data.data(), src, n * 2);
    if (swap) {
      for (std::size_t i = 0; i < n; ++i) std::swap(v.data[2 * i], v.data[2 * i + 1]);
    }
  } else {
    v.format = VoxelFormat::f32;
    switch (datatype) {
      case 2: convert_to_float<std::uint8_t>(src, n, swap, s, o, v.data); break;
      case 256: convert_to_float<std::int8_t>(src, n, swap, s, o, v.data); break;
      case 4: convert_to_float<std::int16_t>(src, n, swap, s, o, v.data); break;
      case 512: convert_to_float<std::uint16_t>(src, n, swap, s, o, v.data); break;
      case 8: convert_to_float<std::int32_t>(src, n, swap, s, o, v.data); break;
      case 768: convert_to_float<std::uint32_t>(src, n, swap, s, o, v.data); break;
      case 16: convert_to_float<float>(src, n, swap, s, o, v.data); break;
      case 64: convert_to_float<double>(src, n, swap, s, o, v.data); break;
      default: break;
    }
  }
  std::string stem = path.filename().string();
  for (const char* ext : {".nii.gz", ".nii"}) {
    if (stem.size() > std::strlen(ext) && stem.compare(stem.size() - std::strlen(ext), std::strlen(ext), ext) == 0) {
      stem.resize(stem.size() - std::strlen(ext));
      break;
    }
  }
  v.name = stem;
  compute_value_range(v);
  if (auto st = v.validate(); !st) return st.error().wrap(where);
  return v;
}

}  // namespace gazecast::renderer
