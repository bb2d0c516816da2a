#include "gazecast/encoder/layout.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include <nlohmann/json.hpp>

#include "gazecast/common/files.hpp"

namespace gazecast::encoder {

WallLayout WallLayout::thesis() { return grid(10800, 4096, 6.0, 2.25, 9, 1); }

WallLayout WallLayout::grid(int width_px, int height_px, double width_m, double height_m, int columns, int rows) {
  WallLayout l;
  l.width_px = width_px;
  l.height_px = height_px;
  l.width_m = width_m;
  l.height_m = height_m;
  if (columns <= 0 || rows <= 0) return l;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      // Even boundaries so every region keeps 4:2:0 chroma whole.
      // 64-bit products: a large wall times a column index does not fit an int.
      const std::int64_t w = width_px, h = height_px;
      int x0 = static_cast<int>((w * c / columns) & ~1LL);
      int x1 = c + 1 == columns ? width_px : static_cast<int>((w * (c + 1) / columns) & ~1LL);
      int y0 = static_cast<int>((h * r / rows) & ~1LL);
      int y1 = r + 1 == rows ? height_px : static_cast<int>((h * (r + 1) / rows) & ~1LL);
      l.nodes.push_back({"node" + std::to_string(l.nodes.size()), x0, y0, x1 - x0, y1 - y0});
    }
  }
  return l;
}

Status validate(const WallLayout& l) {
  if (l.width_px <= 0 || l.height_px <= 0) {
    return Error{"wall size must be positive, got " + std::to_string(l.width_px) + "x" + std::to_string(l.height_px)};
  }
  if (!(l.width_m > 0) || !(l.height_m > 0) || !std::isfinite(l.width_m) || !std::isfinite(l.height_m)) {
    return Error{"wall physical size (width_m, height_m) must be positive"};
  }
  if (l.nodes.empty()) return Error{"wall layout has no nodes"};
  for (std::size_t i = 0; i < l.nodes.size(); ++i) {
    const NodeRegion& n = l.nodes[i];
    std::string who = "node " + std::to_string(i) + (n.name.empty() ? "" : " ('" + n.name + "')");
    if (n.width <= 0 || n.height <= 0) return Error{who + ": size must be positive"};
    if (n.width % 2 != 0 || n.height % 2 != 0) {
      return Error{who + ": width and height must be even (YUV 4:2:0), got " + std::to_string(n.width) + "x" +
                   std::to_string(n.height)};
    }
    if (n.x < 0 || n.y < 0 || n.x + n.width > l.width_px || n.y + n.height > l.height_px) {
      return Error{who + ": region [" + std::to_string(n.x) + "," + std::to_string(n.y) + " " +
                   std::to_string(n.width) + "x" + std::to_string(n.height) + "] leaves the " +
                   std::to_string(l.width_px) + "x" + std::to_string(l.height_px) + " wall"};
    }
    for (std::size_t j = 0; j < i; ++j) {
      const NodeRegion& o = l.nodes[j];
      bool overlap = n.x < o.x + o.width && o.x < n.x + n.width && n.y < o.y + o.height && o.y < n.y + n.height;
      if (overlap) return Error{who + " overlaps node " + std::to_string(j)};
    }
  }
  return ok_status();
}

namespace {

Result<int> get_int(const nlohmann::json& j, const char* key, const std::string& where) {
  auto it = j.find(key);
  if (it == j.end()) return Error{where + ": missing \"" + key + "\""};
  if (!it->is_number_integer()) return Error{where + ": \"" + key + "\" must be an integer"};
  // Pixel sizes and counts; kept well inside int so that x + width cannot overflow.
  constexpr std::int64_t kLimit = 1 << 30;
  const bool in_range = it->is_number_unsigned() ? it->get<std::uint64_t>() <= static_cast<std::uint64_t>(kLimit)
                                                 : std::abs(it->get<std::int64_t>()) <= kLimit;
  if (!in_range) return Error{where + ": \"" + key + "\" is out of range (" + it->dump() + ")"};
  return static_cast<int>(it->get<std::int64_t>());
}
Result<double> get_number(const nlohmann::json& j, const char* key, const std::string& where) {
  auto it = j.find(key);
  if (it == j.end()) return Error{where + ": missing \"" + key + "\""};
  if (!it->is_number()) return Error{where + ": \"" + key + "\" must be a number"};
  return it->get<double>();
}

}  // namespace

Result<WallLayout> parse_layout(std::string_view text) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Error{"wall layout is not valid JSON"};
  if (!j.is_object()) return Error{"wall layout must be a JSON object"};
  auto w = get_int(j, "width", "wall layout");
  if (!w) return w.error();
  auto h = get_int(j, "height", "wall layout");
  if (!h) return h.error();
  auto wm = get_number(j, "width_m", "wall layout");
  if (!wm) return wm.error();
  auto hm = get_number(j, "height_m", "wall layout");
  if (!hm) return hm.error();
  WallLayout l;
  if (j.contains("nodes")) {
    if (!j["nodes"].is_array()) return Error{"wall layout: \"nodes\" must be an array"};
    l.width_px = *w;
    l.height_px = *h;
    l.width_m = *wm;
    l.height_m = *hm;
    if (j["nodes"].size() > 4096) return Error{"wall layout: at most 4096 nodes"};
    int k = 0;
    for (const auto& n : j["nodes"]) {
      std::string where = "wall layout: nodes[" + std::to_string(k++) + "]";
      if (!n.is_object()) return Error{where + " must be an object"};
      NodeRegion r;
      if (n.contains("name") && !n["name"].is_string()) return Error{where + ": \"name\" must be a string"};
      r.name = n.value("name", "node" + std::to_string(k - 1));
      auto x = get_int(n, "x", where);
      if (!x) return x.error();
      auto y = get_int(n, "y", where);
      if (!y) return y.error();
      auto nw = get_int(n, "width", where);
      if (!nw) return nw.error();
      auto nh = get_int(n, "height", where);
      if (!nh) return nh.error();
      r.x = *x;
      r.y = *y;
      r.width = *nw;
      r.height = *nh;
      l.nodes.push_back(r);
    }
  } else if (j.contains("columns") || j.contains("rows")) {
    auto c = get_int(j, "columns", "wall layout");
    if (!c) return c.error();
    auto r = get_int(j, "rows", "wall layout");
    if (!r) return r.error();
    if (*c <= 0 || *r <= 0) return Error{"wall layout: columns and rows must be positive"};
    // validate() compares every pair of nodes; a wall has tens of nodes, not millions.
    if (static_cast<std::int64_t>(*c) * *r > 4096) return Error{"wall layout: at most 4096 nodes (columns x rows)"};
    l = WallLayout::grid(*w, *h, *wm, *hm, *c, *r);
  } else {
    return Error{"wall layout: needs \"nodes\" or \"columns\"/\"rows\""};
  }
  auto st = validate(l);
  if (!st) return st.error().wrap("wall layout");
  return l;
}

Result<WallLayout> load_layout(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return text.error();
  auto l = parse_layout(*text);
  if (!l) return l.error().wrap(path.string());
  return l;
}

nlohmann::json to_json(const WallLayout& l) {
  nlohmann::json nodes = nlohmann::json::array();
  for (const auto& n : l.nodes) {
    nodes.push_back({{"name", n.name}, {"x", n.x}, {"y", n.y}, {"width", n.width}, {"height", n.height}});
  }
  return {{"width", l.width_px}, {"height", l.height_px}, {"width_m", l.width_m}, {"height_m", l.height_m},
          {"nodes", nodes}};
}

foveation::PixelRect to_node(const NodeRegion& node, const foveation::PixelRect& r) {
  return {r.x0 - node.x, r.y0 - node.y, r.x1 - node.x, r.y1 - node.y};
}

bool intersects(const NodeRegion& node, const foveation::PixelRect& r) {
  if (r.empty()) return false;
  return r.x0 < node.x + node.width && r.x1 > node.x && r.y0 < node.y + node.height && r.y1 > node.y;
}

}  // namespace gazecast::encoder
