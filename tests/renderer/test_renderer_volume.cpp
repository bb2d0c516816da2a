// Unit tests of the renderer's CPU side (label unit): volume loaders and their error messages,
// synthetic volumes, block ranges, transfer functions, the camera.
#include <algorithm>
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

namespace {

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("gazecast-renderer-" + std::to_string(::getpid()) + "-" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

void write_bytes(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}
void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

std::vector<std::uint8_t> ramp_u8(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(i * 7);
  return v;
}

// Expects an error whose message contains every fragment.
template <class T>
void expect_error(const gazecast::Result<T>& r, std::initializer_list<std::string> fragments) {
  ASSERT_FALSE(r.ok()) << "expected an error";
  for (const auto& f : fragments) EXPECT_NE(r.error().message.find(f), std::string::npos) << r.error().message;
}

// A minimal NIfTI-1 header for dims x datatype, followed by voxel bytes at offset 352.
std::vector<std::uint8_t> nifti(std::array<short, 3> dims, short datatype, short bitpix, const std::vector<std::uint8_t>& voxels,
                                float slope = 0, float inter = 0) {
  std::vector<std::uint8_t> b(352, 0);
  auto put32 = [&](std::size_t off, std::int32_t v) { std::memcpy(b.data() + off, &v, 4); };
  auto put16 = [&](std::size_t off, std::int16_t v) { std::memcpy(b.data() + off, &v, 2); };
  auto putf = [&](std::size_t off, float v) { std::memcpy(b.data() + off, &v, 4); };
  put32(0, 348);
  short d[8] = {3, dims[0], dims[1], dims[2], 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put16(40 + 2 * i, d[i]);
  put16(70, datatype);
  put16(72, bitpix);
  float pix[8] = {1, 0.5f, 1.0f, 2.0f, 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) putf(76 + 4 * i, pix[i]);
  putf(108, 352);
  putf(112, slope);
  putf(116, inter);
  std::memcpy(b.data() + 344, "n+1\0", 4);
  b.insert(b.end(), voxels.begin(), voxels.end());
  return b;
}

}  // namespace

TEST(renderer_volume, LoadsDatDescriptorWithSpacingAndEndianness) {
  TempDir dir;
  std::vector<std::uint8_t> raw(4 * 3 * 2 * 2);
  for (std::size_t i = 0; i < raw.size() / 2; ++i) {
    raw[2 * i] = 0;                                  // big endian: high byte first
    raw[2 * i + 1] = static_cast<std::uint8_t>(i);
  }
  write_bytes(dir / "v.raw", raw);
  write_text(dir / "v.dat",
             "ObjectFileName: v.raw\nTaggedFileName: ---\nResolution: 4 3 2\nSliceThickness: 1 1 2.5\n"
             "Format: USHORT\nEndianness: BIG\nObjectModel: I\n");
  auto v = gr::load_volume(dir / "v.dat");
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_EQ(v->dims, (std::array<int, 3>{4, 3, 2}));
  EXPECT_EQ(v->format, gr::VoxelFormat::u16);
  EXPECT_DOUBLE_EQ(v->spacing[2], 2.5);
  EXPECT_DOUBLE_EQ(v->value(3, 2, 1), 23.0);
  EXPECT_DOUBLE_EQ(v->value_min, 0.0);
  EXPECT_DOUBLE_EQ(v->value_max, 23.0);
  // Anisotropic: z is 2 * 2.5 = 5 units long, the longest side, so it spans [-0.5, 0.5].
  auto h = v->half_extent();
  EXPECT_DOUBLE_EQ(h[2], 0.5);
  EXPECT_DOUBLE_EQ(h[0], 0.5 * 4.0 / 5.0);
  EXPECT_DOUBLE_EQ(v->min_voxel_world(), 1.0 / 5.0);
}

TEST(renderer_volume, DatRejectsMalformedHeadersSizesAndTypes) {
  TempDir dir;
  write_bytes(dir / "v.raw", ramp_u8(24));
  write_text(dir / "nores.dat", "ObjectFileName: v.raw\nFormat: UCHAR\n");
  expect_error(gr::load_volume(dir / "nores.dat"), {"nores.dat", "missing Resolution"});
  write_text(dir / "badres.dat", "ObjectFileName: v.raw\nResolution: 4 three 2\nFormat: UCHAR\n");
  expect_error(gr::load_volume(dir / "badres.dat"), {"Resolution", "three integers"});
  write_text(dir / "noline.dat", "ObjectFileName v.raw\n");
  expect_error(gr::load_volume(dir / "noline.dat"), {"noline.dat:1", "malformed line"});
  write_text(dir / "type.dat", "ObjectFileName: v.raw\nResolution: 4 3 2\nFormat: DOUBLE\n");
  expect_error(gr::load_volume(dir / "type.dat"), {"type.dat", "unsupported voxel format 'DOUBLE'"});
  write_text(dir / "size.dat", "ObjectFileName: v.raw\nResolution: 4 3 3\nFormat: UCHAR\n");
  expect_error(gr::load_volume(dir / "size.dat"), {"size mismatch", "holds 24 bytes", "asks for 36"});
  write_text(dir / "missing.dat", "ObjectFileName: nothere.raw\nResolution: 4 3 2\nFormat: UCHAR\n");
  expect_error(gr::load_volume(dir / "missing.dat"), {"nothere.raw", "cannot open"});
  write_text(dir / "zero.dat", "ObjectFileName: v.raw\nResolution: 0 3 2\nFormat: UCHAR\n");
  expect_error(gr::load_volume(dir / "zero.dat"), {"outside 1..16384"});
  write_text(dir / "endian.dat", "ObjectFileName: v.raw\nResolution: 4 3 2\nFormat: UCHAR\nEndianness: MIDDLE\n");
  expect_error(gr::load_volume(dir / "endian.dat"), {"Endianness"});
}

TEST(renderer_volume, LoadsMetaImageLocalExternalAndCompressed) {
  TempDir dir;
  // .mha with LOCAL data, signed shorts, MSB byte order.
  std::string header =
      "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementSpacing = 0.5 0.5 1\nElementType = MET_SHORT\n"
      "ElementByteOrderMSB = True\nElementDataFile = LOCAL\n";
  std::vector<std::uint8_t> bytes(header.begin(), header.end());
  for (int i = 0; i < 8; ++i) {
    std::int16_t v = static_cast<std::int16_t>(i * 100 - 300);
    bytes.push_back(static_cast<std::uint8_t>((v >> 8) & 0xff));
    bytes.push_back(static_cast<std::uint8_t>(v & 0xff));
  }
  write_bytes(dir / "a.mha", bytes);
  auto v = gr::load_volume(dir / "a.mha");
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_EQ(v->format, gr::VoxelFormat::f32);
  EXPECT_DOUBLE_EQ(v->value(0, 0, 0), -300.0);
  EXPECT_DOUBLE_EQ(v->value(1, 1, 1), 400.0);
  EXPECT_DOUBLE_EQ(v->spacing[0], 0.5);
  // .mhd + external raw, zlib-compressed.
  auto raw = ramp_u8(27);
  std::vector<std::uint8_t> packed(compressBound(27));
  uLongf packed_size = static_cast<uLongf>(packed.size());
  ASSERT_EQ(compress(packed.data(), &packed_size, raw.data(), 27), Z_OK);
  packed.resize(packed_size);
  write_bytes(dir / "b.zraw", packed);
  write_text(dir / "b.mhd",
             "ObjectType = Image\nNDims = 3\nDimSize = 3 3 3\nElementType = MET_UCHAR\nCompressedData = True\n"
             "ElementDataFile = b.zraw\n");
  auto w = gr::load_volume(dir / "b.mhd");
  ASSERT_TRUE(w) << w.error().message;
  EXPECT_EQ(w->format, gr::VoxelFormat::u8);
  EXPECT_DOUBLE_EQ(w->value(2, 2, 2), static_cast<double>(static_cast<std::uint8_t>(26 * 7)));
}

TEST(renderer_volume, MetaImageRejectsMalformedHeadersSizesAndTypes) {
  TempDir dir;
  write_bytes(dir / "d.raw", ramp_u8(8));
  write_text(dir / "nodata.mhd", "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n");
  expect_error(gr::load_volume(dir / "nodata.mhd"), {"nodata.mhd", "no ElementDataFile"});
  write_text(dir / "twod.mhd", "NDims = 2\nDimSize = 2 2\nElementType = MET_UCHAR\nElementDataFile = d.raw\n");
  expect_error(gr::load_volume(dir / "twod.mhd"), {"only 3D"});
  write_text(dir / "type.mhd", "NDims = 3\nDimSize = 2 2 2\nElementType = MET_DOUBLE\nElementDataFile = d.raw\n");
  expect_error(gr::load_volume(dir / "type.mhd"), {"unsupported ElementType MET_DOUBLE"});
  write_text(dir / "size.mhd", "NDims = 3\nDimSize = 2 2 3\nElementType = MET_UCHAR\nElementDataFile = d.raw\n");
  expect_error(gr::load_volume(dir / "size.mhd"), {"size mismatch", "8 bytes", "asks for 12"});
  write_text(dir / "rgb.mhd",
             "NDims = 3\nDimSize = 2 2 2\nElementNumberOfChannels = 3\nElementType = MET_UCHAR\nElementDataFile = d.raw\n");
  expect_error(gr::load_volume(dir / "rgb.mhd"), {"ElementNumberOfChannels"});
  write_text(dir / "junk.mhd", "this is not a header\n");
  expect_error(gr::load_volume(dir / "junk.mhd"), {"junk.mhd:1", "malformed header line"});
}

TEST(renderer_volume, LoadsNiftiPlainGzipAndScaled) {
  TempDir dir;
  // uint8 voxels, anisotropic pixdim.
  write_bytes(dir / "a.nii", nifti({3, 2, 2}, 2, 8, ramp_u8(12)));
  auto a = gr::load_volume(dir / "a.nii");
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_EQ(a->dims, (std::array<int, 3>{3, 2, 2}));
  EXPECT_EQ(a->format, gr::VoxelFormat::u8);
  EXPECT_DOUBLE_EQ(a->spacing[0], 0.5);
  EXPECT_DOUBLE_EQ(a->spacing[2], 2.0);
  EXPECT_DOUBLE_EQ(a->value(2, 1, 1), static_cast<double>(static_cast<std::uint8_t>(11 * 7)));
  // int16 with scl_slope 2 and scl_inter 10, gzip-compressed.
  std::vector<std::uint8_t> v16;
  for (int i = 0; i < 8; ++i) {
    std::int16_t s = static_cast<std::int16_t>(i - 4);
    v16.push_back(static_cast<std::uint8_t>(s & 0xff));
    v16.push_back(static_cast<std::uint8_t>((s >> 8) & 0xff));
  }
  auto file = nifti({2, 2, 2}, 4, 16, v16, 2.0f, 10.0f);
  gzFile gz = gzopen((dir / "b.nii.gz").c_str(), "wb");
  ASSERT_NE(gz, nullptr);
  gzwrite(gz, file.data(), static_cast<unsigned>(file.size()));
  gzclose(gz);
  auto b = gr::load_volume(dir / "b.nii.gz");
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ(b->format, gr::VoxelFormat::f32);
  EXPECT_DOUBLE_EQ(b->value(0, 0, 0), 2.0);    // -4 * 2 + 10
  EXPECT_DOUBLE_EQ(b->value(1, 1, 1), 16.0);   // 3 * 2 + 10
  EXPECT_EQ(b->name, "b");
}

TEST(renderer_volume, NiftiRejectsMalformedHeadersSizesAndTypes) {
  TempDir dir;
  write_bytes(dir / "short.nii", std::vector<std::uint8_t>(100, 0));
  expect_error(gr::load_volume(dir / "short.nii"), {"short.nii", "header needs 348"});
  auto bad = nifti({2, 2, 2}, 2, 8, ramp_u8(8));
  bad[0] = 1;  // sizeof_hdr
  write_bytes(dir / "sizeof.nii", bad);
  expect_error(gr::load_volume(dir / "sizeof.nii"), {"sizeof_hdr"});
  auto magic = nifti({2, 2, 2}, 2, 8, ramp_u8(8));
  std::memcpy(magic.data() + 344, "abc\0", 4);
  write_bytes(dir / "magic.nii", magic);
  expect_error(gr::load_volume(dir / "magic.nii"), {"magic"});
  write_bytes(dir / "type.nii", nifti({2, 2, 2}, 128, 24, ramp_u8(24)));  // RGB24
  expect_error(gr::load_volume(dir / "type.nii"), {"unsupported NIfTI datatype 128"});
  write_bytes(dir / "size.nii", nifti({2, 2, 3}, 2, 8, ramp_u8(8)));
  expect_error(gr::load_volume(dir / "size.nii"), {"size mismatch", "8 bytes", "asks for 12"});
  auto four = nifti({2, 2, 2}, 2, 8, ramp_u8(16));
  std::int16_t d0 = 4, d4 = 2;
  std::memcpy(four.data() + 40, &d0, 2);
  std::memcpy(four.data() + 48, &d4, 2);
  write_bytes(dir / "four.nii", four);
  expect_error(gr::load_volume(dir / "four.nii"), {"only 3D"});
  write_bytes(dir / "trunc.nii.gz", {0x1f, 0x8b, 0x08, 0x00, 0x00, 0x00});
  expect_error(gr::load_volume(dir / "trunc.nii.gz"), {"trunc.nii.gz"});
}

TEST(renderer_volume, LoadsRealMriTemplate) {
  auto v = gr::load_volume("/usr/share/mricron/templates/ch2.nii.gz");
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_EQ(v->dims, (std::array<int, 3>{181, 217, 181}));
  EXPECT_GT(v->value_max, v->value_min);
}

TEST(renderer_volume, RawNeedsMatchingSize) {
  TempDir dir;
  write_bytes(dir / "r.raw", ramp_u8(64));
  gr::RawDesc d;
  d.dims = {4, 4, 2};
  d.format = gr::VoxelFormat::u16;
  auto ok = gr::load_raw(dir / "r.raw", d);
  ASSERT_TRUE(ok) << ok.error().message;
  EXPECT_EQ(ok->voxel_count(), 32u);
  d.format = gr::VoxelFormat::f32;
  expect_error(gr::load_raw(dir / "r.raw", d), {"size mismatch", "64 bytes", "asks for 128"});
  expect_error(gr::load_volume(dir / "r.raw"), {"--raw-dims"});
  expect_error(gr::load_volume(dir / "r.xyz"), {"unknown volume format"});
  expect_error(gr::parse_dims("12x13"), {"WxHxD"});
  expect_error(gr::parse_voxel_format("int64"), {"unsupported voxel format"});
  auto dims = gr::parse_dims("256x128,64");
  ASSERT_TRUE(dims);
  EXPECT_EQ(*dims, (std::array<int, 3>{256, 128, 64}));
}

TEST(renderer_volume, SyntheticVolumesAndNames) {
  auto m = gr::make_synthetic_from_name("synthetic:mandelbulb:32");
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->dims, (std::array<int, 3>{32, 32, 32}));
  EXPECT_DOUBLE_EQ(m->value(16, 16, 16), 255.0);  // the centre is inside the set
  EXPECT_LT(m->value(0, 0, 0), 60.0);              // a corner escapes early
  auto u = gr::make_synthetic(gr::SyntheticKind::uniform, 8, 77);
  for (int z = 0; z < 8; ++z) EXPECT_DOUBLE_EQ(u.value(3, 5, z), 77.0);
  auto g = gr::make_synthetic(gr::SyntheticKind::gradient, 16);
  EXPECT_LT(g.value(0, 3, 3), g.value(15, 3, 3));
  auto h = gr::make_synthetic(gr::SyntheticKind::high_frequency, 16);
  EXPECT_NE(h.value(1, 2, 1), h.value(3, 2, 1));
  expect_error(gr::make_synthetic_from_name("synthetic:teapot"), {"unknown synthetic volume 'teapot'"});
  expect_error(gr::make_synthetic_from_name("synthetic:sphere:1"), {"size"});
  auto d = gr::load_volume("synthetic:sphere");
  ASSERT_TRUE(d);
  EXPECT_EQ(d->dims[0], 128);
}

TEST(renderer_volume, BlockRangesCoverTrilinearNeighbours) {
  // One bright voxel on a block boundary: both blocks it touches must see it.
  gr::Volume v = gr::make_synthetic(gr::SyntheticKind::uniform, 48, 0);
  v.data[(static_cast<std::size_t>(20) * 48 + 20) * 48 + 16] = std::byte{255};  // x = 16: first voxel of block 1
  auto br = gr::compute_block_ranges(v);
  EXPECT_EQ(br.blocks, (std::array<int, 3>{3, 3, 3}));
  auto at = [&](int bx, int by, int bz) { return (static_cast<std::size_t>(bz) * 3 + by) * 3 + bx; };
  EXPECT_FLOAT_EQ(br.max[at(1, 1, 1)], 1.0f);
  EXPECT_FLOAT_EQ(br.max[at(0, 1, 1)], 1.0f);  // border voxel of block 0
  EXPECT_FLOAT_EQ(br.max[at(2, 1, 1)], 0.0f);
  EXPECT_FLOAT_EQ(br.max[at(1, 0, 1)], 0.0f);
}

TEST(renderer_volume, SkippingBlockRangesCoverTrilinearNeighbours) {
  // The raycaster's 4^3 blocks: voxel (7, 9, 8) is the last voxel of block x = 1, a middle voxel
  // of block y = 2 and the first voxel of block z = 2, so blocks x 1..2, y 2, z 1..2 must see it.
  gr::Volume v = gr::make_synthetic(gr::SyntheticKind::uniform, 16, 0);
  v.data[(static_cast<std::size_t>(8) * 16 + 9) * 16 + 7] = std::byte{255};
  auto br = gr::compute_block_ranges(v, gr::kSkipBlockSize);
  ASSERT_EQ(gr::kSkipBlockSize, 4);
  EXPECT_EQ(br.blocks, (std::array<int, 3>{4, 4, 4}));
  EXPECT_EQ(br.block_size, 4);
  std::size_t lit = 0;
  for (int bz = 0; bz < 4; ++bz)
    for (int by = 0; by < 4; ++by)
      for (int bx = 0; bx < 4; ++bx) {
        bool expect = (bx == 1 || bx == 2) && by == 2 && (bz == 1 || bz == 2);
        float mx = br.max[(static_cast<std::size_t>(bz) * 4 + by) * 4 + bx];
        EXPECT_FLOAT_EQ(mx, expect ? 1.0f : 0.0f) << bx << " " << by << " " << bz;
        lit += mx > 0 ? 1 : 0;
      }
  EXPECT_EQ(lit, 4u);
}

TEST(renderer_volume, ChebyshevBlockDistance) {
  // A row of 7 blocks with block 2 occupied: 2 1 0 1 2 3 4.
  std::vector<std::uint8_t> row(7, 0);
  row[2] = 1;
  EXPECT_EQ(gr::chebyshev_block_distance(row, {7, 1, 1}), (std::vector<std::uint32_t>{2, 1, 0, 1, 2, 3, 4}));
  // 5x4x3 blocks, occupied (0, 0, 0) and (4, 3, 2): d = min(max(x, y, z), max(4 - x, 3 - y, 2 - z)).
  std::array<int, 3> dims{5, 4, 3};
  std::vector<std::uint8_t> occ(60, 0);
  occ[0] = 1;
  occ[59] = 1;
  auto d = gr::chebyshev_block_distance(occ, dims);
  ASSERT_EQ(d.size(), 60u);
  for (int z = 0; z < 3; ++z)
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 5; ++x) {
        int a = std::max({x, y, z}), b = std::max({4 - x, 3 - y, 2 - z});
        EXPECT_EQ(d[(z * 4 + y) * 5 + x], static_cast<std::uint32_t>(std::min(a, b))) << x << " " << y << " " << z;
      }
  // Nothing occupied: every block gets the cap; the cap also bounds long distances.
  EXPECT_EQ(gr::chebyshev_block_distance(std::vector<std::uint8_t>(8, 0), {2, 2, 2}, 9),
            std::vector<std::uint32_t>(8, 9));
  std::vector<std::uint8_t> longrow(40, 0);
  longrow[0] = 1;
  auto ld = gr::chebyshev_block_distance(longrow, {40, 1, 1}, 16);
  EXPECT_EQ(ld[10], 10u);
  EXPECT_EQ(ld[39], 16u);
}

TEST(renderer_tf, ParsesTextAndJson) {
  auto t = gr::parse_transfer_function("# comment\n0 0 0 0 0\n0.5 1 0 0 0.5  # half\n1 1 1 1 1\n", false);
  ASSERT_TRUE(t) << t.error().message;
  ASSERT_EQ(t->points.size(), 3u);
  auto mid = t->evaluate(0.25f);
  EXPECT_FLOAT_EQ(mid[0], 0.5f);
  EXPECT_FLOAT_EQ(mid[3], 0.25f);
  auto table = t->table();
  ASSERT_EQ(table.size(), static_cast<std::size_t>(gr::kTableSize));
  EXPECT_FLOAT_EQ(table.back()[3], 1.0f);
  auto j = gr::parse_transfer_function(R"({"name": "j", "points": [{"x": 0, "rgba": [0,0,0,0]}, [1, 1, 1, 1, 0.5]]})", true);
  ASSERT_TRUE(j) << j.error().message;
  EXPECT_EQ(j->name, "j");
  EXPECT_FLOAT_EQ(j->evaluate(1.0f)[3], 0.5f);
  auto round = gr::parse_transfer_function(gr::to_text(*t), false);
  ASSERT_TRUE(round);
  EXPECT_EQ(round->points.size(), 3u);
}

TEST(renderer_tf, RejectsBadFilesWithClearMessages) {
  expect_error(gr::parse_transfer_function("0 0 0 0\n", false), {"line 1", "expected 5 numbers"});
  expect_error(gr::parse_transfer_function("0 0 0 zero 0\n", false), {"'zero' is not a number"});
  expect_error(gr::parse_transfer_function("0.5 0 0 0 0\n0.2 0 0 0 0\n", false), {"must not decrease"});
  expect_error(gr::parse_transfer_function("0 2 0 0 0\n", false), {"[0, 1]"});
  expect_error(gr::parse_transfer_function("", false), {"no control points"});
  expect_error(gr::parse_transfer_function("{\"points\": 3}", true), {"array"});
  expect_error(gr::parse_transfer_function("{oops", true), {"not valid JSON"});
  expect_error(gr::preset("nope"), {"unknown transfer-function preset", "default"});
  for (const auto& name : gr::preset_names()) {
    auto p = gr::preset(name);
    ASSERT_TRUE(p) << name;
    EXPECT_TRUE(p->validate()) << name;
  }
}

TEST(renderer_tf, ShippedExampleFilesLoad) {
  for (const char* name : {"ct-bone.txt", "mri-warm.json"}) {
    auto tf = gr::load_transfer_function(fs::path(GAZECAST_SOURCE_DIR) / "renderer" / "transfer_functions" / name);
    ASSERT_TRUE(tf) << tf.error().message;
    EXPECT_GE(tf->points.size(), 4u);
    EXPECT_FLOAT_EQ(tf->evaluate(0.0f)[3], 0.0f) << "background must stay transparent";
  }
}

TEST(renderer_camera, RaysAndFraming) {
  gr::Camera c;
  c.azimuth_deg = 0;
  c.elevation_deg = 0;
  c.distance = 3;
  auto e = c.eye();
  EXPECT_NEAR(e[2], 3.0f, 1e-6);
  auto centre = c.ray_direction(50, 50, 100, 100);
  EXPECT_NEAR(centre[2], -1.0f, 1e-6);
  auto top_left = c.ray_direction(0, 0, 100, 100);
  EXPECT_LT(top_left[0], 0);  // left
  EXPECT_GT(top_left[1], 0);  // up
  // The top edge's ray makes half the field of view with the axis.
  auto top = c.ray_direction(50, 0, 100, 100);
  EXPECT_NEAR(std::atan2(top[1], -top[2]) * 180.0 / 3.14159265358979, c.fov_y_deg / 2, 1e-3);
  auto f = gr::frame_box({0.5, 0.5, 0.5}, 1.0f);
  EXPECT_GT(f.distance, std::sqrt(0.75) / std::sin(f.fov_y_deg / 2 * 3.14159265 / 180));
}
