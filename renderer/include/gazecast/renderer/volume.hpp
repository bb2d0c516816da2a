#pragma once
// Scalar volumes on the CPU: loaders for the formats volume tools use, synthetic test volumes,
// and the per-block value ranges that empty-space skipping needs.
//
// Voxel (x, y, z) sits at data[(z * ny + y) * nx + x]; x varies fastest. Values keep their
// type (8-bit, 16-bit or float); [value_min, value_max] is the range the transfer function's
// domain [0, 1] is mapped onto (by default the data's own range).
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::renderer {

enum class VoxelFormat { u8, u16, f32 };
const char* to_string(VoxelFormat f);
std::size_t voxel_bytes(VoxelFormat f);

struct Volume {
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1};  // voxel size per axis (any unit; only ratios matter)
  VoxelFormat format = VoxelFormat::u8;
  std::vector<std::byte> data;             // dims[0] * dims[1] * dims[2] * voxel_bytes(format)
  double value_min = 0;                    // mapped to the transfer function's 0
  double value_max = 1;                    // mapped to the transfer function's 1
  std::string name;                        // file stem or synthetic name, for logs and reports

  std::size_t voxel_count() const {
    return static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) * static_cast<std::size_t>(dims[2]);
  }
  // Raw value of one voxel as a double (no range mapping).
  double value(int x, int y, int z) const;
  // The value mapped into [0, 1] by [value_min, value_max] and clamped.
  double normalized(int x, int y, int z) const;
  // Half the box the volume fills in world space: the longest physical side spans [-0.5, 0.5].
  std::array<double, 3> half_extent() const;
  // World-space size of the smallest voxel side; the base ray step is half of it.
  double min_voxel_world() const;
  Status validate() const;
};

// Computes value_min / value_max from the data (a constant volume gets [v, v + 1]).
void compute_value_range(Volume& v);

// ---- Loaders. Every failure names the file and what is wrong with it. ----

// Chooses by name: "synthetic:<kind>[:<size>]", *.dat, *.mhd, *.mha, *.nii, *.nii.gz.
// Headerless raw needs load_raw (the CLI's --raw-dims).
Result<Volume> load_volume(const std::filesystem::path& path);

// VolumeRendererCL-style descriptor: "Key: value" lines with ObjectFileName, Resolution,
// SliceThickness (optional, default 1 1 1), Format UCHAR | USHORT | FLOAT, optional
// Endianness LITTLE | BIG. Unknown keys are ignored.
Result<Volume> load_dat(const std::filesystem::path& path);
// MetaImage: NDims = 3, DimSize, ElementSpacing, ElementType MET_UCHAR | MET_CHAR | MET_USHORT |
// MET_SHORT | MET_FLOAT, ElementDataFile (LOCAL for .mha or a file beside the header), optional
// ElementByteOrderMSB / BinaryDataByteOrderMSB and CompressedData (zlib).
Result<Volume> load_metaimage(const std::filesystem::path& path);
// NIfTI-1 single file (.nii, or gzip-compressed .nii.gz), either byte order; datatypes uint8,
// int8, int16, uint16, int32, float32, float64; scl_slope / scl_inter applied.
Result<Volume> load_nifti(const std::filesystem::path& path);

enum class Endianness { little, big };
struct RawDesc {
  std::array<int, 3> dims{0, 0, 0};
  VoxelFormat format = VoxelFormat::u8;
  std::array<double, 3> spacing{1, 1, 1};
  Endianness endianness = Endianness::little;
};
Result<Volume> load_raw(const std::filesystem::path& path, const RawDesc& desc);

// Parses "256x256x128" or "256,256,128".
Result<std::array<int, 3>> parse_dims(std::string_view text);
Result<VoxelFormat> parse_voxel_format(std::string_view text);  // uchar|u8|ushort|u16|float|f32

// ---- Synthetic volumes (8-bit), for tests, benchmarks and the embedded default. ----
enum class SyntheticKind {
  uniform,        // every voxel the same value: a box of constant density
  gradient,       // a linear ramp along x
  high_frequency, // a product of sines with a period of a few voxels
  mandelbulb,     // the power-8 Mandelbulb fractal (smooth escape value)
  sphere,         // a solid ball in empty space (empty-space skipping's best case)
};
const char* to_string(SyntheticKind k);
Result<SyntheticKind> parse_synthetic_kind(std::string_view text);
Volume make_synthetic(SyntheticKind kind, int size, std::uint8_t uniform_value = 128);
// "synthetic:mandelbulb:128" (size optional, default 128).
Result<Volume> make_synthetic_from_name(std::string_view spec);
inline constexpr const char* kDefaultVolume = "synthetic:mandelbulb:128";

// ---- Empty-space skipping support ----
inline constexpr int kBlockSize = 16;
// The raycaster's skipping blocks: small enough that few transparent samples are left inside
// occupied blocks, and jumped over many at a time through a distance field (below).
inline constexpr int kSkipBlockSize = 4;
// Per block (kBlockSize^3 unless asked otherwise), the normalized [min, max] of the voxels any
// sample inside the block can touch (the block plus a one-voxel border, for trilinear filtering).
struct BlockRanges {
  std::array<int, 3> blocks{0, 0, 0};
  int block_size = kBlockSize;
  std::vector<float> min;  // block-major, x fastest
  std::vector<float> max;
  std::size_t count() const { return min.size(); }
};
BlockRanges compute_block_ranges(const Volume& v, int block_size = kBlockSize);

// Chebyshev (L-infinity) distance in blocks from every block to the nearest occupied one, capped
// at `cap`: 0 for an occupied block; d > 0 means every block within d - 1 of it (in each axis)
// is empty, so a ray may leave that whole cube of blocks in one jump. No occupied block: cap.
std::vector<std::uint32_t> chebyshev_block_distance(const std::vector<std::uint8_t>& occupied,
                                                    const std::array<int, 3>& blocks, std::uint32_t cap = 255);

}  // namespace gazecast::renderer
