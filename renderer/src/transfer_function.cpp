#include "gazecast/renderer/transfer_function.hpp"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "gazecast/common/files.hpp"

namespace gazecast::renderer {

std::array<float, 4> TransferFunction::evaluate(float x) const {
  if (points.empty()) return {0, 0, 0, 0};
  if (x <= points.front().x) return points.front().rgba;
  if (x >= points.back().x) return points.back().rgba;
  for (std::size_t i = 1; i < points.size(); ++i) {
    const auto& a = points[i - 1];
    const auto& b = points[i];
    if (x <= b.x) {
      float f = b.x > a.x ? (x - a.x) / (b.x - a.x) : 1.0f;
      std::array<float, 4> out{};
      for (int c = 0; c < 4; ++c) out[c] = a.rgba[c] + f * (b.rgba[c] - a.rgba[c]);
      return out;
    }
  }
  return points.back().rgba;
}

std::vector<std::array<float, 4>> TransferFunction::table() const {
  std::vector<std::array<float, 4>> t(kTableSize);
  for (int i = 0; i < kTableSize; ++i) t[i] = evaluate(static_cast<float>(i) / (kTableSize - 1));
  return t;
}

Status TransferFunction::validate() const {
  if (points.empty()) return Error{"transfer function has no control points"};
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& p = points[i];
    if (!(p.x >= 0 && p.x <= 1)) return Error{"control point " + std::to_string(i + 1) + ": x must be in [0, 1]"};
    for (float c : p.rgba) {
      if (!(c >= 0 && c <= 1)) return Error{"control point " + std::to_string(i + 1) + ": r, g, b, a must be in [0, 1]"};
    }
    if (i > 0 && p.x < points[i - 1].x) {
      return Error{"control point " + std::to_string(i + 1) + ": x values must not decrease"};
    }
  }
  return ok_status();
}

namespace {

// A token for an error message: at most 24 characters, bytes outside printable ASCII as '?'
// (a binary file given as a transfer function must not put raw bytes on the terminal).
std::string printable(const std::string& tok) {
  std::string out;
  for (char c : tok.substr(0, 24)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  if (tok.size() > 24) out += "...";
  return out;
}

}  // namespace

Result<TransferFunction> parse_transfer_function(std::string_view text, bool json) {
  TransferFunction tf;
  if (json) {
    nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
    if (j.is_discarded()) return Error{"transfer function: not valid JSON"};
    const nlohmann::json* list = &j;
    if (j.is_object()) {
      if (!j.contains("points")) return Error{"transfer function: JSON object needs a \"points\" array"};
      list = &j["points"];
      if (j.contains("name") && j["name"].is_string()) tf.name = j["name"].get<std::string>();
    }
    if (!list->is_array()) return Error{"transfer function: \"points\" must be an array"};
    for (const auto& p : *list) {
      ControlPoint cp;
      if (p.is_array() && p.size() == 5 && std::all_of(p.begin(), p.end(), [](const auto& e) { return e.is_number(); })) {
        cp.x = p[0].get<float>();
        for (int c = 0; c < 4; ++c) cp.rgba[c] = p[c + 1].get<float>();
      } else if (p.is_object() && p.contains("x") && p["x"].is_number() && p.contains("rgba") && p["rgba"].is_array() &&
                 p["rgba"].size() == 4 &&
                 std::all_of(p["rgba"].begin(), p["rgba"].end(), [](const auto& e) { return e.is_number(); })) {
        cp.x = p["x"].get<float>();
        for (int c = 0; c < 4; ++c) cp.rgba[c] = p["rgba"][c].get<float>();
      } else {
        return Error{"transfer function: point " + std::to_string(tf.points.size() + 1) +
                     " must be [x, r, g, b, a] or {\"x\": x, \"rgba\": [r, g, b, a]}"};
      }
      tf.points.push_back(cp);
    }
  } else {
    std::istringstream in{std::string(text)};
    int line_no = 0;
    for (std::string line; std::getline(in, line);) {
      ++line_no;
      if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
      std::istringstream ls(line);
      std::vector<float> v;
      std::string tok;
      while (ls >> tok) {
        try {
          std::size_t used = 0;
          v.push_back(std::stof(tok, &used));
          if (used != tok.size()) throw std::invalid_argument(tok);
        } catch (const std::exception&) {
          return Error{"transfer function line " + std::to_string(line_no) + ": '" + printable(tok) + "' is not a number"};
        }
      }
      if (v.empty()) continue;
      if (v.size() != 5) {
        return Error{"transfer function line " + std::to_string(line_no) + ": expected 5 numbers (x r g b a), got " +
                     std::to_string(v.size())};
      }
      tf.points.push_back({v[0], {v[1], v[2], v[3], v[4]}});
    }
  }
  if (auto s = tf.validate(); !s) return s.error().wrap("transfer function");
  return tf;
}

Result<TransferFunction> load_transfer_function(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return text.error();
  auto tf = parse_transfer_function(*text, path.extension() == ".json");
  if (!tf) return tf.error().wrap(path.string());
  if (tf->name.empty()) tf->name = path.stem().string();
  return tf;
}

std::string to_text(const TransferFunction& tf) {
  std::ostringstream out;
  out << "# x r g b a  (gazecast transfer function" << (tf.name.empty() ? "" : ": " + tf.name) << ")\n";
  for (const auto& p : tf.points) {
    out << p.x << ' ' << p.rgba[0] << ' ' << p.rgba[1] << ' ' << p.rgba[2] << ' ' << p.rgba[3] << '\n';
  }
  return out.str();
}

std::vector<std::string> preset_names() { return {"default", "bone", "tissue", "grayscale", "rainbow", "constant"}; }

Result<TransferFunction> preset(std::string_view name) {
  TransferFunction tf;
  tf.name = std::string(name);
  if (name == "default") {
    // Transparent background, warm low values, bright dense values: structure at every level.
    tf.points = {{0.00f, {0.0f, 0.0f, 0.0f, 0.0f}},  {0.10f, {0.0f, 0.0f, 0.0f, 0.0f}},
                 {0.25f, {0.55f, 0.15f, 0.05f, 0.01f}}, {0.50f, {0.95f, 0.55f, 0.15f, 0.05f}},
                 {0.75f, {1.0f, 0.85f, 0.55f, 0.15f}}, {1.00f, {1.0f, 1.0f, 0.95f, 0.4f}}};
  } else if (name == "bone") {
    tf.points = {{0.00f, {0, 0, 0, 0}}, {0.40f, {0, 0, 0, 0}}, {0.55f, {0.9f, 0.85f, 0.75f, 0.2f}},
                 {1.00f, {1.0f, 1.0f, 0.95f, 0.6f}}};
  } else if (name == "tissue") {
    tf.points = {{0.00f, {0, 0, 0, 0}}, {0.08f, {0, 0, 0, 0}}, {0.20f, {0.8f, 0.3f, 0.25f, 0.004f}},
                 {0.45f, {0.95f, 0.6f, 0.5f, 0.02f}}, {0.70f, {1.0f, 0.95f, 0.85f, 0.2f}},
                 {1.00f, {1.0f, 1.0f, 1.0f, 0.5f}}};
  } else if (name == "grayscale") {
    tf.points = {{0.00f, {0, 0, 0, 0}}, {0.05f, {0.05f, 0.05f, 0.05f, 0.0f}}, {1.00f, {1, 1, 1, 0.1f}}};
  } else if (name == "rainbow") {
    tf.points = {{0.00f, {0, 0, 0, 0}},         {0.10f, {0.2f, 0.0f, 0.8f, 0.0f}},
                 {0.30f, {0.0f, 0.4f, 1.0f, 0.02f}}, {0.50f, {0.0f, 0.9f, 0.3f, 0.05f}},
                 {0.70f, {1.0f, 0.9f, 0.0f, 0.1f}},  {1.00f, {1.0f, 0.1f, 0.0f, 0.3f}}};
  } else if (name == "constant") {
    tf.points = {{0.0f, {1, 1, 1, 0.02f}}, {1.0f, {1, 1, 1, 0.02f}}};
  } else {
    std::string all;
    for (const auto& n : preset_names()) all += (all.empty() ? "" : ", ") + n;
    return Error{"unknown transfer-function preset '" + std::string(name) + "' (presets: " + all + ")"};
  }
  return tf;
}

Result<TransferFunction> transfer_function_from_spec(std::string_view spec) {
  for (const auto& n : preset_names()) {
    if (spec == n) return preset(spec);
  }
  if (std::filesystem::exists(std::filesystem::path(std::string(spec)))) {
    return load_transfer_function(std::string(spec));
  }
  std::string all;
  for (const auto& n : preset_names()) all += (all.empty() ? "" : ", ") + n;
  return Error{"transfer function '" + std::string(spec) + "' is neither a preset (" + all + ") nor a file"};
}

TransferFunction constant_transfer_function(std::array<float, 4> rgba) {
  TransferFunction tf;
  tf.name = "constant";
  tf.points = {{0.0f, rgba}, {1.0f, rgba}};
  return tf;
}

}  // namespace gazecast::renderer
