#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <vector>

#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/common/stats.hpp"

namespace fs = std::filesystem;

namespace {
fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("gazecast_test_common_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
std::size_t entries(const fs::path& d) {
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(d), fs::directory_iterator()));
}
}  // namespace

TEST(CommonResult, CarriesValueOrError) {
  gazecast::Result<int> good = 7;
  gazecast::Result<int> bad = gazecast::Error{"mask.bin: truncated"};
  EXPECT_TRUE(good.ok());
  EXPECT_EQ(*good, 7);
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().wrap("loading").message, "loading: mask.bin: truncated");
  EXPECT_THROW((void)bad.value(), gazecast::ErrorException);
}

TEST(CommonFiles, AtomicWriteReplacesAndLeavesNoTemporary) {
  auto d = fresh_dir("atomic");
  auto target = d / "out.txt";
  ASSERT_TRUE(gazecast::write_text_atomic(target, "first").ok());
  ASSERT_TRUE(gazecast::write_text_atomic(target, "second").ok());
  EXPECT_EQ(*gazecast::read_text_file(target), "second");
  EXPECT_EQ(entries(d), 1u);
  fs::remove_all(d);
}

TEST(CommonFiles, AbandonedWriterKeepsTheOldFile) {
  auto d = fresh_dir("abandon");
  auto target = d / "good.bin";
  ASSERT_TRUE(gazecast::write_text_atomic(target, "good").ok());
  {
    auto w = gazecast::AtomicFileWriter::open(target);
    ASSERT_TRUE(w.ok());
    std::vector<std::uint8_t> half{1, 2, 3};
    ASSERT_TRUE(w->write(half).ok());
    // Destroyed without commit(), as on an error path.
  }
  EXPECT_EQ(*gazecast::read_text_file(target), "good");
  EXPECT_EQ(entries(d), 1u);
  fs::remove_all(d);
}

TEST(CommonFiles, MissingFileSaysWhich) {
  auto r = gazecast::read_file("/nonexistent/gazecast/x.bin");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("/nonexistent/gazecast/x.bin"), std::string::npos);
}

TEST(CommonImage, PngRoundTrip) {
  auto d = fresh_dir("png");
  gazecast::ImageRGBA8 img(5, 3);
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 5; ++x) img.set(x, y, static_cast<std::uint8_t>(x * 50), static_cast<std::uint8_t>(y * 100), 7, 200);
  ASSERT_TRUE(gazecast::write_png(d / "a.png", img).ok());
  auto back = gazecast::read_png(d / "a.png");
  ASSERT_TRUE(back.ok()) << back.error().message;
  EXPECT_EQ(back->width, 5);
  EXPECT_EQ(back->height, 3);
  EXPECT_EQ(back->pixels, img.pixels);
  fs::remove_all(d);
}

TEST(CommonImage, CorruptPngIsRejected) {
  auto d = fresh_dir("badpng");
  gazecast::ImageRGBA8 img(16, 16);
  ASSERT_TRUE(gazecast::write_png(d / "a.png", img).ok());
  auto bytes = *gazecast::read_file(d / "a.png");
  bytes.resize(bytes.size() / 2);
  ASSERT_TRUE(gazecast::write_file_atomic(d / "half.png", bytes).ok());
  auto r = gazecast::read_png(d / "half.png");
  EXPECT_FALSE(r.ok());
  ASSERT_TRUE(gazecast::write_text_atomic(d / "text.png", "not an image").ok());
  EXPECT_FALSE(gazecast::read_png(d / "text.png").ok());
  fs::remove_all(d);
}

TEST(CommonStats, PercentilesInterpolate) {
  std::vector<double> v{5, 1, 4, 2, 3};  // sorted 1..5
  auto d = gazecast::summarize(v);
  EXPECT_EQ(d.count, 5u);
  EXPECT_DOUBLE_EQ(d.min, 1);
  EXPECT_DOUBLE_EQ(d.max, 5);
  EXPECT_DOUBLE_EQ(d.median, 3);
  EXPECT_DOUBLE_EQ(d.mean, 3);
  EXPECT_DOUBLE_EQ(d.p95, 4.8);  // position 0.95 * 4 = 3.8 between 4 and 5
  EXPECT_DOUBLE_EQ(d.p5, 1.2);
  EXPECT_DOUBLE_EQ(gazecast::percentile({10, 20}, 50), 15);
  auto j = gazecast::to_json(d);
  EXPECT_DOUBLE_EQ(j["p95"].get<double>(), 4.8);
}
