#pragma once
// Shared set-up for the GPU tests: one Vulkan context per test process (lavapipe here, any GPU
// elsewhere; GAZECAST_TEST_DEVICE picks one). No Vulkan device is a failure, never a skip.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

#include "gazecast/common/image.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::renderer::testing {

inline VulkanContext* shared_context() {
  static std::unique_ptr<VulkanContext> ctx;
  static std::string failure;
  if (!ctx && failure.empty()) {
    ContextOptions o;
    if (const char* d = std::getenv("GAZECAST_TEST_DEVICE")) o.device = d;
    auto c = VulkanContext::create(o);
    if (c) {
      ctx = std::make_unique<VulkanContext>(std::move(c).value());
    } else {
      failure = c.error().message;
    }
  }
  if (!ctx) ADD_FAILURE() << "no Vulkan device for the GPU tests: " << failure;
  return ctx.get();
}

// Where failing image tests leave actual / expected / diff images.
inline std::filesystem::path failure_dir() {
  return std::filesystem::path(GAZECAST_BIN_DIR).parent_path() / "test-output" / "renderer";
}

inline void save_failure_images(const std::string& name, const ImageRGBA8& actual, const ImageRGBA8& expected) {
  auto dir = failure_dir();
  ImageRGBA8 diff(actual.width, actual.height);
  for (std::size_t i = 0; i < diff.pixels.size(); i += 4) {
    int m = 0;
    for (int c = 0; c < 4; ++c) m = std::max(m, std::abs(int(actual.pixels[i + c]) - int(expected.pixels[i + c])));
    std::uint8_t v = static_cast<std::uint8_t>(std::min(255, m * 16));
    diff.pixels[i] = diff.pixels[i + 1] = diff.pixels[i + 2] = v;
    diff.pixels[i + 3] = 255;
  }
  (void)write_png(dir / (name + "-actual.png"), actual);
  (void)write_png(dir / (name + "-expected.png"), expected);
  (void)write_png(dir / (name + "-diff.png"), diff);
  std::fprintf(stderr, "images written to %s/%s-{actual,expected,diff}.png\n", dir.c_str(), name.c_str());
}

}  // namespace gazecast::renderer::testing

#define GAZECAST_REQUIRE_GPU(ctx)       \
  auto* ctx = shared_context();         \
  ASSERT_NE(ctx, nullptr);
