// The mask file: round trip, and a loader that rejects flipped bytes, truncation, a wrong
// version and a mask for another screen, with a message, never with garbage.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "small_config.hpp"

namespace st = gazecast::stippling;
using st::testing::build_or_die;
using st::testing::small_config;

namespace {

const st::SamplingMask& small_mask() {
  static const st::SamplingMask m = build_or_die(small_config(32, 32)).mask;
  return m;
}

std::filesystem::path temp_path(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("gazecast_test_" + std::to_string(::getpid()) + "_" + name);
}

constexpr std::size_t kHeaderBytes = 220;  // docs/FORMATS.md

}  // namespace

TEST(StipplingMaskFile, HeaderSizeMatchesTheDocumentedLayout) {
  auto bytes = st::serialise_sampling_mask(small_mask());
  const auto& m = small_mask();
  EXPECT_EQ(bytes.size(), kHeaderBytes + m.ray_count() * 8 + m.neighbours.size() * 4);
}

TEST(StipplingMaskFile, SaveLoadRoundTrip) {
  const auto& m = small_mask();
  auto path = temp_path("roundtrip.mask");
  ASSERT_TRUE(st::save_sampling_mask(path, m).ok());
  auto r = st::load_sampling_mask(path, {m.screen_width, m.screen_height});
  ASSERT_TRUE(r.ok()) << r.error().message;
  const auto& l = r.value();
  EXPECT_EQ(l.screen_width, m.screen_width);
  EXPECT_EQ(l.mask_height, m.mask_height);
  EXPECT_EQ(l.ray_x, m.ray_x);
  EXPECT_EQ(l.ray_y, m.ray_y);
  EXPECT_EQ(l.neighbours, m.neighbours);
  EXPECT_EQ(l.slots, m.slots);
  EXPECT_EQ(l.index_bits, m.index_bits);
  EXPECT_EQ(l.seed, m.seed);
  EXPECT_EQ(l.iterations, m.iterations);
  EXPECT_DOUBLE_EQ(l.view.display.distance_m, m.view.display.distance_m);
  EXPECT_DOUBLE_EQ(l.acuity.gaussian_sigma_deg, m.acuity.gaussian_sigma_deg);
  EXPECT_EQ(st::serialise_sampling_mask(l), st::serialise_sampling_mask(m));
  std::filesystem::remove(path);
}

TEST(StipplingMaskFile, RejectsEveryFlippedHeaderByteAndPayloadSamples) {
  const auto good = st::serialise_sampling_mask(small_mask());
  ASSERT_TRUE(st::parse_sampling_mask(good).ok());
  std::vector<std::size_t> positions;
  for (std::size_t i = 0; i < kHeaderBytes; ++i) positions.push_back(i);
  for (std::size_t i = kHeaderBytes; i < good.size(); i += 97) positions.push_back(i);
  positions.push_back(good.size() - 1);
  for (std::size_t pos : positions) {
    for (std::uint8_t bit : {std::uint8_t{0x01}, std::uint8_t{0x80}}) {
      auto bad = good;
      bad[pos] ^= bit;
      auto r = st::parse_sampling_mask(bad);
      ASSERT_FALSE(r.ok()) << "flipped bit " << int(bit) << " of byte " << pos << " was accepted";
      EXPECT_FALSE(r.error().message.empty());
    }
  }
}

TEST(StipplingMaskFile, RejectsTruncation) {
  const auto good = st::serialise_sampling_mask(small_mask());
  for (std::size_t len : {std::size_t{0}, std::size_t{7}, std::size_t{20}, kHeaderBytes - 1, kHeaderBytes,
                          kHeaderBytes + 5, good.size() / 2, good.size() - 1}) {
    std::vector<std::uint8_t> cut(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(len));
    auto r = st::parse_sampling_mask(cut);
    ASSERT_FALSE(r.ok()) << "accepted " << len << " of " << good.size() << " bytes";
    EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().message;
  }
  auto longer = good;
  longer.push_back(0);
  EXPECT_FALSE(st::parse_sampling_mask(longer).ok());
}

TEST(StipplingMaskFile, TruncatedFileOnDiskIsRejectedWithItsPath) {
  auto path = temp_path("truncated.mask");
  const auto good = st::serialise_sampling_mask(small_mask());
  {
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(good.data()), static_cast<std::streamsize>(good.size() - 100));
  }
  auto r = st::load_sampling_mask(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find(path.string()), std::string::npos);
  EXPECT_NE(r.error().message.find("truncated"), std::string::npos);
  std::filesystem::remove(path);
  EXPECT_FALSE(st::load_sampling_mask(path).ok());  // missing file
}

TEST(StipplingMaskFile, RejectsWrongVersionAndMagic) {
  auto bad = st::serialise_sampling_mask(small_mask());
  bad[8] = 2;  // version field (u32 at offset 8)
  auto r = st::parse_sampling_mask(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("version 2"), std::string::npos) << r.error().message;
  bad = st::serialise_sampling_mask(small_mask());
  bad[0] = 'X';
  r = st::parse_sampling_mask(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("magic"), std::string::npos);
}

TEST(StipplingMaskFile, RejectsAMaskForAnotherScreen) {
  auto bytes = st::serialise_sampling_mask(small_mask());
  auto r = st::parse_sampling_mask(bytes, {1024, 1024});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("expected 1024x1024"), std::string::npos) << r.error().message;
  EXPECT_TRUE(st::parse_sampling_mask(bytes, {32, 32}).ok());
}

TEST(StipplingMaskFile, RejectsWellFormedFilesWithBrokenContent) {
  // Checksums are right (the serialiser does not validate) but the content is garbage.
  auto m = small_mask();
  m.neighbours[5] = (m.neighbours[5] & ~m.index_mask()) | m.index_mask();  // a ray index out of range
  auto r = st::parse_sampling_mask(st::serialise_sampling_mask(m));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("names ray"), std::string::npos) << r.error().message;

  m = small_mask();
  std::swap(m.ray_x[3], m.ray_x[4]);
  std::swap(m.ray_y[3], m.ray_y[4]);
  r = st::parse_sampling_mask(st::serialise_sampling_mask(m));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("Morton"), std::string::npos) << r.error().message;

  m = small_mask();
  m.neighbours[0] += 1u << m.index_bits;  // weights no longer sum to one
  EXPECT_FALSE(st::parse_sampling_mask(st::serialise_sampling_mask(m)).ok());
  EXPECT_FALSE(st::save_sampling_mask(temp_path("never.mask"), m).ok());
  EXPECT_FALSE(std::filesystem::exists(temp_path("never.mask")));
}
