#pragma once
// 1D RGBA transfer functions: piecewise-linear control points over the normalized value domain
// [0, 1], sampled into a table of kTableSize entries that the shader interpolates linearly
// (post-classification: the scalar is interpolated first, then classified).
//
// Alpha is opacity per base step (half a voxel); the raycaster corrects it for the real step:
// alpha' = 1 - (1 - alpha)^(step / base_step).
#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/common/result.hpp"

namespace gazecast::renderer {

inline constexpr int kTableSize = 256;

struct ControlPoint {
  float x = 0;  // normalized value in [0, 1]
  std::array<float, 4> rgba{0, 0, 0, 0};
};

struct TransferFunction {
  std::string name;
  std::vector<ControlPoint> points;  // sorted by x; at least one

  // RGBA at a normalized value: linear between points, clamped outside them.
  std::array<float, 4> evaluate(float x) const;
  // kTableSize entries, entry i at x = i / (kTableSize - 1).
  std::vector<std::array<float, 4>> table() const;
  Status validate() const;
};

// Text: one "x r g b a" line per control point (values in [0, 1]); '#' starts a comment.
// JSON: {"points": [{"x": 0.2, "rgba": [1, 0.5, 0, 0.01]}, ...]} or [[x, r, g, b, a], ...].
Result<TransferFunction> parse_transfer_function(std::string_view text, bool json);
// By extension: .json is JSON, anything else the text form.
Result<TransferFunction> load_transfer_function(const std::filesystem::path& path);
std::string to_text(const TransferFunction& tf);

// Built-in presets: "default" (a warm ramp that shows structure in most data), "bone",
// "tissue", "grayscale", "rainbow", "constant" (alpha 0.02 everywhere, white: for tests).
std::vector<std::string> preset_names();
Result<TransferFunction> preset(std::string_view name);
// A preset name, or a file path.
Result<TransferFunction> transfer_function_from_spec(std::string_view spec);
// One constant RGBA everywhere (analytic tests).
TransferFunction constant_transfer_function(std::array<float, 4> rgba);

}  // namespace gazecast::renderer
