#include "gazecast/renderer/camera_path.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "gazecast/common/files.hpp"
#include "gazecast/renderer/transfer_function.hpp"

namespace gazecast::renderer {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr const char* kMagic = "gazecast-sequence";
constexpr int kVersion = 1;

double length(const Vec3f& v) { return std::sqrt(double(v[0]) * v[0] + double(v[1]) * v[1] + double(v[2]) * v[2]); }
Vec3f sub(const Vec3f& a, const Vec3f& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3f lerp(const Vec3f& a, const Vec3f& b, float f) {
  return {a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])};
}
Vec3f cross(const Vec3f& a, const Vec3f& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

// A token for a message: at most 32 characters, non-printable bytes as '?'.
std::string printable(std::string_view tok) {
  std::string out;
  for (char c : tok.substr(0, 32)) out += (c >= 32 && c < 127) ? c : '?';
  if (tok.size() > 32) out += "...";
  return out;
}

struct Token {
  std::string_view text;
  std::size_t end = 0;  // offset just past the token in its line
};

std::vector<Token> tokenize(std::string_view line) {
  std::vector<Token> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) out.push_back({line.substr(start, i - start), i});
  }
  return out;
}

bool parse_double(std::string_view tok, double& out) {
  std::string s(tok);
  char* end = nullptr;
  errno = 0;
  out = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && errno == 0 && std::isfinite(out);
}

std::string trim(std::string_view s) {
  std::size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string_view::npos) return {};
  std::size_t b = s.find_last_not_of(" \t\r");
  return std::string(s.substr(a, b - a + 1));
}

bool is_preset(std::string_view spec) {
  auto names = preset_names();
  return std::find(names.begin(), names.end(), spec) != names.end();
}

// Checks one key on its own (times are checked against the neighbours by the caller).
Status validate_key(const CameraKey& k) {
  if (!std::isfinite(k.time_s) || k.time_s < 0) return Error{"time must be a finite number >= 0"};
  for (const Vec3f* v : {&k.eye, &k.target, &k.up}) {
    for (float c : *v) {
      if (!std::isfinite(c)) return Error{"eye, target and up must be finite"};
    }
  }
  Vec3f view = sub(k.target, k.eye);
  double dist = length(view);
  if (dist < 1e-6) return Error{"eye and target are the same point"};
  double up_len = length(k.up);
  if (up_len < 1e-6) return Error{"up is the zero vector"};
  if (length(cross(view, k.up)) < 1e-3 * dist * up_len) return Error{"up points along the view direction"};
  if (!(k.fov_y_deg > 1.0f && k.fov_y_deg < 170.0f)) return Error{"field of view must be in (1, 170) degrees"};
  return ok_status();
}

}  // namespace

Camera camera_from_look_at(const Vec3f& eye, const Vec3f& target, const Vec3f& up, float fov_y_deg) {
  Camera c;
  c.target = target;
  Vec3f d = sub(eye, target);
  double dist = std::max(length(d), 1e-9);
  c.distance = static_cast<float>(dist);
  c.elevation_deg = static_cast<float>(std::asin(std::clamp(d[1] / dist, -1.0, 1.0)) * 180.0 / kPi);
  c.azimuth_deg = static_cast<float>(std::atan2(double(d[0]), double(d[2])) * 180.0 / kPi);
  c.fov_y_deg = fov_y_deg;
  c.up = up;
  return c;
}

CameraKey key_from_camera(double time_s, const Camera& camera) {
  CameraKey k;
  k.time_s = time_s;
  k.eye = camera.eye();
  k.target = camera.target;
  k.up = camera.up;
  k.fov_y_deg = camera.fov_y_deg;
  return k;
}

Camera CameraPath::camera_at(double t) const {
  if (keys.empty()) return Camera{};
  if (t <= keys.front().time_s || keys.size() == 1) {
    const auto& k = keys.front();
    return camera_from_look_at(k.eye, k.target, k.up, k.fov_y_deg);
  }
  if (t >= keys.back().time_s) {
    const auto& k = keys.back();
    return camera_from_look_at(k.eye, k.target, k.up, k.fov_y_deg);
  }
  auto it = std::upper_bound(keys.begin(), keys.end(), t,
                             [](double v, const CameraKey& k) { return v < k.time_s; });
  const CameraKey& b = *it;
  const CameraKey& a = *(it - 1);
  float f = static_cast<float>((t - a.time_s) / (b.time_s - a.time_s));
  Camera ca = camera_from_look_at(a.eye, a.target, a.up, a.fov_y_deg);
  Camera cb = camera_from_look_at(b.eye, b.target, b.up, b.fov_y_deg);
  Camera c;
  c.target = lerp(ca.target, cb.target, f);
  c.distance = ca.distance + f * (cb.distance - ca.distance);
  float daz = cb.azimuth_deg - ca.azimuth_deg;
  while (daz > 180.0f) daz -= 360.0f;  // the shorter way round
  while (daz < -180.0f) daz += 360.0f;
  c.azimuth_deg = ca.azimuth_deg + f * daz;
  c.elevation_deg = ca.elevation_deg + f * (cb.elevation_deg - ca.elevation_deg);
  c.fov_y_deg = ca.fov_y_deg + f * (cb.fov_y_deg - ca.fov_y_deg);
  Vec3f up = lerp(ca.up, cb.up, f);
  // Opposite ups would cancel half-way: keep the earlier one then (validate forbids nothing here).
  c.up = length(up) > 1e-3 ? up : ca.up;
  return c;
}

int CameraPath::transfer_function_key_at(double t) const {
  int found = -1;
  for (std::size_t i = 0; i < keys.size() && keys[i].time_s <= t; ++i) {
    if (!keys[i].transfer_function.empty()) found = static_cast<int>(i);
  }
  return found;
}

std::optional<std::string> CameraPath::transfer_function_at(double t) const {
  int i = transfer_function_key_at(t);
  if (i < 0) return std::nullopt;
  return keys[static_cast<std::size_t>(i)].transfer_function;
}

Status CameraPath::validate() const {
  if (keys.empty()) return Error{"camera path has no key frames"};
  for (std::size_t i = 0; i < keys.size(); ++i) {
    if (auto s = validate_key(keys[i]); !s) return s.error().wrap("key " + std::to_string(i + 1));
    if (i > 0 && !(keys[i].time_s > keys[i - 1].time_s)) {
      return Error{"key " + std::to_string(i + 1) + ": times must increase strictly"};
    }
  }
  return ok_status();
}

Result<CameraPath> parse_camera_path(std::string_view text, const std::string& origin,
                                     const std::filesystem::path& base_dir) {
  CameraPath path;
  bool have_header = false;
  int line_no = 0;
  std::size_t pos = 0;
  auto fail = [&](const std::string& what) { return Error{origin + ":" + std::to_string(line_no) + ": " + what}; };
  while (pos <= text.size()) {
    std::size_t nl = text.find('\n', pos);
    std::string_view line = text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() + 1 : nl + 1;
    ++line_no;
    if (auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    auto toks = tokenize(line);
    if (toks.empty()) continue;
    std::string_view word = toks[0].text;
    if (!have_header) {
      if (word != kMagic) {
        return fail("expected the header '" + std::string(kMagic) + " " + std::to_string(kVersion) + "', got '" +
                    printable(word) + "' (not a camera path file?)");
      }
      if (toks.size() != 2 || toks[1].text != std::to_string(kVersion)) {
        return fail("unsupported version (this reader knows '" + std::string(kMagic) + " " +
                    std::to_string(kVersion) + "')");
      }
      have_header = true;
      continue;
    }
    if (word == "volume") {
      if (toks.size() < 2) return fail("'volume' needs a data set (file or synthetic:<kind>[:<size>])");
      path.volume = trim(line.substr(toks[0].end));
      continue;
    }
    if (word != "key") return fail("unknown line '" + printable(word) + "' (expected 'key' or 'volume')");
    // key t  ex ey ez  tx ty tz  ux uy uz  fov  [transfer function]
    constexpr std::size_t kNumbers = 11;
    if (toks.size() < 1 + kNumbers) {
      return fail("a key needs 11 numbers (time, eye xyz, target xyz, up xyz, fov), got " +
                  std::to_string(toks.size() - 1));
    }
    double v[kNumbers];
    for (std::size_t i = 0; i < kNumbers; ++i) {
      if (!parse_double(toks[1 + i].text, v[i])) {
        return fail("'" + printable(toks[1 + i].text) + "' is not a number (field " + std::to_string(i + 1) + ")");
      }
    }
    CameraKey k;
    k.time_s = v[0];
    for (int c = 0; c < 3; ++c) {
      k.eye[c] = static_cast<float>(v[1 + c]);
      k.target[c] = static_cast<float>(v[4 + c]);
      k.up[c] = static_cast<float>(v[7 + c]);
    }
    k.fov_y_deg = static_cast<float>(v[10]);
    if (auto s = validate_key(k); !s) return fail(s.error().message);
    if (!path.keys.empty() && !(k.time_s > path.keys.back().time_s)) {
      return fail("time " + printable(toks[1].text) + " is not after the previous key's");
    }
    if (toks.size() > 1 + kNumbers) {
      std::string spec = trim(line.substr(toks[kNumbers].end));
      if (!is_preset(spec)) {
        std::filesystem::path p(spec);
        if (p.is_relative() && !base_dir.empty()) p = base_dir / p;
        spec = p.string();
      }
      // Read it now: a bad function is this line's error, not a failure mid-replay.
      if (auto tf = transfer_function_from_spec(spec); !tf) return fail(tf.error().message);
      k.transfer_function = spec;
    }
    path.keys.push_back(std::move(k));
  }
  if (!have_header) return Error{origin + ": empty file (expected the header '" + std::string(kMagic) + " 1')"};
  if (path.keys.empty()) return Error{origin + ": no key frames"};
  return path;
}

Result<CameraPath> load_camera_path(const std::filesystem::path& path) {
  auto text = read_text_file(path);
  if (!text) return text.error();
  return parse_camera_path(*text, path.string(), path.parent_path());
}

std::string to_text(const CameraPath& path) {
  std::ostringstream out;
  out << kMagic << ' ' << kVersion << '\n';
  out << "# key  time_s  eye_x eye_y eye_z  target_x target_y target_z  up_x up_y up_z  fov_y_deg  "
         "[transfer function: preset or file]\n";
  if (!path.volume.empty()) out << "volume " << path.volume << '\n';
  char buf[512];
  for (const auto& k : path.keys) {
    std::snprintf(buf, sizeof buf, "key %.6f  %.7g %.7g %.7g  %.7g %.7g %.7g  %.7g %.7g %.7g  %.7g", k.time_s,
                  k.eye[0], k.eye[1], k.eye[2], k.target[0], k.target[1], k.target[2], k.up[0], k.up[1], k.up[2],
                  k.fov_y_deg);
    out << buf;
    if (!k.transfer_function.empty()) out << "  " << k.transfer_function;
    out << '\n';
  }
  return out.str();
}

Status save_camera_path(const std::filesystem::path& path, const CameraPath& camera_path) {
  if (auto s = camera_path.validate(); !s) return s.error().wrap(path.string());
  return write_text_atomic(path, to_text(camera_path));
}

}  // namespace gazecast::renderer
