#pragma once
// The wall layout: which display node shows which pixel rectangle of the wall frame.
// Loaded from a small JSON file; the server encodes one stream per node region.
//
//   {
//     "width": 2400, "height": 1024,          // wall frame, pixels
//     "width_m": 6.0, "height_m": 2.25,        // physical size (foveal regions need it)
//     "nodes": [ {"name": "n0", "x": 0, "y": 0, "width": 1200, "height": 1024}, ... ]
//   }
//
// Alternatively a regular grid: {"width":..., "height":..., "width_m":..., "height_m":...,
// "columns": 9, "rows": 1} splits the wall into equal node regions.
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "gazecast/common/result.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/foveation/wall.hpp"

namespace gazecast::encoder {

// One display node's part of the wall frame, in wall pixels, [x, x+width) x [y, y+height).
// Width and height must be even (YUV 4:2:0).
struct NodeRegion {
  std::string name;
  int x = 0;
  int y = 0;
  int width = 0;
  int height = 0;
};

struct WallLayout {
  int width_px = 0;
  int height_px = 0;
  double width_m = 0;
  double height_m = 0;
  std::vector<NodeRegion> nodes;  // node k streams node k's region

  // The thesis' wall: 10800x4096 pixels over 9 nodes of 1200x4096, about 6 m x 2.25 m.
  static WallLayout thesis();
  // A columns x rows grid of equal node regions over a width x height wall.
  static WallLayout grid(int width_px, int height_px, double width_m, double height_m, int columns, int rows);

  foveation::Wall wall() const { return {width_px, height_px, width_m, height_m}; }
};

// Checks the layout: positive even node sizes, nodes inside the wall, no two nodes overlapping,
// at least one node, positive physical size. The message names the offending node.
Status validate(const WallLayout& layout);

Result<WallLayout> parse_layout(std::string_view json_text);   // parses and validates
Result<WallLayout> load_layout(const std::filesystem::path& path);  // errors name the file
nlohmann::json to_json(const WallLayout& layout);

// A wall-pixel rectangle in the node's own pixel coordinates (not clipped).
foveation::PixelRect to_node(const NodeRegion& node, const foveation::PixelRect& wall_rect);
// True when the wall-pixel rectangle overlaps the node region.
bool intersects(const NodeRegion& node, const foveation::PixelRect& wall_rect);

}  // namespace gazecast::encoder
