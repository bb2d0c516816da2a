#include "gazecast/renderer/volume.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <thread>

#include "compression.hpp"
#include "gazecast/common/files.hpp"

namespace gazecast::renderer {
namespace fs = std::filesystem;

const char* to_string(VoxelFormat f) {
  switch (f) {
    case VoxelFormat::u8: return "uint8";
    case VoxelFormat::u16: return "uint16";
    case VoxelFormat::f32: return "float32";
  }
  return "?";
}

std::size_t voxel_bytes(VoxelFormat f) {
  switch (f) {
    case VoxelFormat::u8: return 1;
    case VoxelFormat::u16: return 2;
    case VoxelFormat::f32: return 4;
  }
  return 1;
}

double Volume::value(int x, int y, int z) const {
  std::size_t i = (static_cast<std::size_t>(z) * dims[1] + y) * dims[0] + x;
  switch (format) {
    case VoxelFormat::u8: return static_cast<double>(std::to_integer<std::uint8_t>(data[i]));
    case VoxelFormat::u16: {
      std::uint16_t v;
      std::memcpy(&v, data.data() + i * 2, 2);
      return v;
    }
    case VoxelFormat::f32: {
      float v;
      std::memcpy(&v, data.data() + i * 4, 4);
      return v;
    }
  }
  return 0;
}

double Volume::normalized(int x, int y, int z) const {
  double t = (value(x, y, z) - value_min) / (value_max - value_min);
  return std::clamp(t, 0.0, 1.0);
}

std::array<double, 3> Volume::half_extent() const {
  std::array<double, 3> size{};
  double longest = 0;
  for (int a = 0; a < 3; ++a) {
    size[a] = dims[a] * spacing[a];
    longest = std::max(longest, size[a]);
  }
  for (int a = 0; a < 3; ++a) size[a] = 0.5 * size[a] / longest;
  return size;
}

double Volume::min_voxel_world() const {
  auto h = half_extent();
  double m = std::numeric_limits<double>::max();
  for (int a = 0; a < 3; ++a) m = std::min(m, 2 * h[a] / dims[a]);
  return m;
}

Status Volume::validate() const {
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0) return Error{"volume dimensions must be positive, got " + std::to_string(dims[a])};
    if (!(spacing[a] > 0) || !std::isfinite(spacing[a])) return Error{"voxel spacing must be positive and finite"};
  }
  if (data.size() != voxel_count() * voxel_bytes(format)) {
    return Error{"volume data holds " + std::to_string(data.size()) + " bytes, dimensions ask for " +
                 std::to_string(voxel_count() * voxel_bytes(format))};
  }
  if (!(value_max > value_min)) return Error{"volume value range is empty"};
  return ok_status();
}

void compute_value_range(Volume& v) {
  double lo = std::numeric_limits<double>::max(), hi = std::numeric_limits<double>::lowest();
  std::size_t n = v.voxel_count();
  for (std::size_t i = 0; i < n; ++i) {
    double x;
    if (v.format == VoxelFormat::u8) {
      x = std::to_integer<std::uint8_t>(v.data[i]);
    } else if (v.format == VoxelFormat::u16) {
      std::uint16_t s;
      std::memcpy(&s, v.data.data() + i * 2, 2);
      x = s;
    } else {
      float f;
      std::memcpy(&f, v.data.data() + i * 4, 4);
      if (!std::isfinite(f)) continue;
      x = f;
    }
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  if (lo > hi) lo = hi = 0;
  if (!(hi > lo)) hi = lo + 1;
  v.value_min = lo;
  v.value_max = hi;
}

namespace {

std::string trim(std::string_view s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return std::string(s.substr(a, b - a));
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// "Key<sep>value" lines; keys compared case-insensitively.
struct KeyValues {
  std::vector<std::pair<std::string, std::string>> entries;
  const std::string* find(std::string_view key) const {
    for (const auto& [k, v] : entries)
      if (lower(k) == lower(std::string(key))) return &v;
    return nullptr;
  }
};

template <class T>
bool parse_numbers(const std::string& text, std::size_t count, std::vector<T>& out) {
  std::istringstream in(text);
  out.clear();
  T v;
  while (in >> v) out.push_back(v);
  if (!in.eof()) return false;  // a token that is not a number
  return out.size() == count;
}

void byteswap_in_place(std::vector<std::byte>& data, std::size_t width) {
  if (width <= 1) return;
  for (std::size_t i = 0; i + width <= data.size(); i += width) std::reverse(data.begin() + i, data.begin() + i + width);
}

constexpr bool kHostLittle = std::endian::native == std::endian::little;

Status check_dims(const std::string& where, const std::array<int, 3>& dims) {
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0 || dims[a] > 16384) {
      return Error{where + ": dimension " + std::to_string(dims[a]) + " is outside 1..16384"};
    }
  }
  return ok_status();
}

// Reads exactly `expected` bytes of voxel data from `path` starting at `offset`.
Result<std::vector<std::byte>> read_voxels(const fs::path& path, std::size_t offset, std::size_t expected,
                                           const std::string& header_name) {
  auto bytes = read_file(path);
  if (!bytes) return bytes.error().wrap(header_name);
  if (bytes->size() < offset || bytes->size() - offset != expected) {
    std::size_t have = bytes->size() >= offset ? bytes->size() - offset : 0;
    return Error{header_name + ": size mismatch: " + path.string() + " holds " + std::to_string(have) +
                 " bytes of voxel data, the header asks for " + std::to_string(expected)};
  }
  std::vector<std::byte> out(expected);
  std::memcpy(out.data(), bytes->data() + offset, expected);
  return out;
}

// Converts a typed buffer into float32 voxels (signed or wide types we do not upload natively).
template <class T>
std::vector<std::byte> to_float_bytes(const std::byte* src, std::size_t n, double slope = 1, double inter = 0) {
  std::vector<std::byte> out(n * 4);
  for (std::size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, src + i * sizeof(T), sizeof(T));
    float f = static_cast<float>(static_cast<double>(v) * slope + inter);
    std::memcpy(out.data() + i * 4, &f, 4);
  }
  return out;
}

}  // namespace

Result<std::array<int, 3>> parse_dims(std::string_view text) {
  std::string t(text);
  for (char& c : t)
    if (c == 'x' || c == 'X' || c == ',') c = ' ';
  std::vector<int> v;
  if (!parse_numbers(t, 3, v)) return Error{"dimensions '" + std::string(text) + "': expected WxHxD, e.g. 256x256x128"};
  std::array<int, 3> d{v[0], v[1], v[2]};
  if (auto s = check_dims("dimensions '" + std::string(text) + "'", d); !s) return s.error();
  return d;
}

Result<VoxelFormat> parse_voxel_format(std::string_view text) {
  std::string t = lower(trim(text));
  if (t == "uchar" || t == "u8" || t == "uint8" || t == "met_uchar") return VoxelFormat::u8;
  if (t == "ushort" || t == "u16" || t == "uint16" || t == "met_ushort") return VoxelFormat::u16;
  if (t == "float" || t == "f32" || t == "float32" || t == "met_float") return VoxelFormat::f32;
  return Error{"unsupported voxel format '" + std::string(text) + "' (supported: UCHAR, USHORT, FLOAT)"};
}

Result<Volume> load_raw(const fs::path& path, const RawDesc& desc) {
  const std::string where = path.string();
  if (auto s = check_dims(where, desc.dims); !s) return s.error();
  Volume v;
  v.dims = desc.dims;
  v.spacing = desc.spacing;
  v.format = desc.format;
  v.name = path.stem().string();
  auto data = read_voxels(path, 0, v.voxel_count() * voxel_bytes(v.format), where);
  if (!data) return data.error();
  v.data = std::move(data).value();
  bool file_little = desc.endianness == Endianness::little;
  if (file_little != kHostLittle) byteswap_in_place(v.data, voxel_bytes(v.format));
  compute_value_range(v);
  if (auto s = v.validate(); !s) return s.error().wrap(where);
  return v;
}

Result<Volume> load_dat(const fs::path& path) {
  const std::string where = path.string();
  auto text = read_text_file(path);
  if (!text) return text.error();
  KeyValues kv;
  std::istringstream in(*text);
  int line_no = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_no;
    std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    auto colon = t.find(':');
    if (colon == std::string::npos) {
      return Error{where + ":" + std::to_string(line_no) + ": malformed line '" + t + "' (expected 'Key: value')"};
    }
    kv.entries.emplace_back(trim(t.substr(0, colon)), trim(t.substr(colon + 1)));
  }
  const std::string* object = kv.find("ObjectFileName");
  const std::string* resolution = kv.find("Resolution");
  const std::string* format = kv.find("Format");
  if (!object || object->empty()) return Error{where + ": missing ObjectFileName"};
  if (!resolution) return Error{where + ": missing Resolution"};
  if (!format) return Error{where + ": missing Format"};
  std::vector<int> dims;
  if (!parse_numbers(*resolution, 3, dims)) {
    return Error{where + ": Resolution '" + *resolution + "' must be three integers"};
  }
  RawDesc desc;
  desc.dims = {dims[0], dims[1], dims[2]};
  if (const std::string* st = kv.find("SliceThickness")) {
    std::vector<double> sp;
    if (!parse_numbers(*st, 3, sp) || !(sp[0] > 0 && sp[1] > 0 && sp[2] > 0)) {
      return Error{where + ": SliceThickness '" + *st + "' must be three positive numbers"};
    }
    desc.spacing = {sp[0], sp[1], sp[2]};
  }
  auto f = parse_voxel_format(*format);
  if (!f) return f.error().wrap(where);
  desc.format = *f;
  if (const std::string* e = kv.find("Endianness")) {
    std::string le = lower(*e);
    if (le == "little" || le == "littleendian") {
      desc.endianness = Endianness::little;
    } else if (le == "big" || le == "bigendian") {
      desc.endianness = Endianness::big;
    } else {
      return Error{where + ": Endianness '" + *e + "' must be LITTLE or BIG"};
    }
  }
  fs::path raw = fs::path(*object).is_absolute() ? fs::path(*object) : path.parent_path() / *object;
  auto v = load_raw(raw, desc);
  if (!v) return v.error().wrap(where);
  v->name = path.stem().string();
  return v;
}

Result<Volume> load_metaimage(const fs::path& path) {
  const std::string where = path.string();
  auto bytes = read_file(path);
  if (!bytes) return bytes.error();
  // Header lines up to and including ElementDataFile (always the last key).
  KeyValues kv;
  std::size_t pos = 0;
  std::size_t data_offset = 0;
  bool have_data_key = false;
  int line_no = 0;
  while (pos < bytes->size()) {
    std::size_t end = pos;
    while (end < bytes->size() && (*bytes)[end] != '\n') ++end;
    std::string line(reinterpret_cast<const char*>(bytes->data()) + pos, end - pos);
    pos = end < bytes->size() ? end + 1 : end;
    ++line_no;
    std::string t = trim(line);
    if (t.empty()) continue;
    auto eq = t.find('=');
    if (eq == std::string::npos) {
      return Error{where + ":" + std::to_string(line_no) + ": malformed header line (expected 'Key = value')"};
    }
    kv.entries.emplace_back(trim(t.substr(0, eq)), trim(t.substr(eq + 1)));
    if (lower(kv.entries.back().first) == "elementdatafile") {
      have_data_key = true;
      data_offset = pos;
      break;
    }
    if (line_no > 200) break;
  }
  if (!have_data_key) return Error{where + ": malformed MetaImage header: no ElementDataFile"};
  const std::string* ndims = kv.find("NDims");
  if (!ndims || trim(*ndims) != "3") return Error{where + ": only 3D MetaImages are supported (NDims = 3)"};
  const std::string* dimsize = kv.find("DimSize");
  std::vector<int> dims;
  if (!dimsize || !parse_numbers(*dimsize, 3, dims)) return Error{where + ": DimSize must be three integers"};
  std::array<int, 3> d{dims[0], dims[1], dims[2]};
  if (auto s = check_dims(where, d); !s) return s.error();
  if (const std::string* ch = kv.find("ElementNumberOfChannels"); ch && trim(*ch) != "1") {
    return Error{where + ": unsupported ElementNumberOfChannels " + *ch + " (only scalar volumes)"};
  }
  const std::string* type = kv.find("ElementType");
  if (!type) return Error{where + ": missing ElementType"};
  std::string ty = lower(trim(*type));
  std::size_t width = 0;
  if (ty == "met_uchar" || ty == "met_char") width = 1;
  else if (ty == "met_ushort" || ty == "met_short") width = 2;
  else if (ty == "met_float") width = 4;
  else return Error{where + ": unsupported ElementType " + *type + " (supported: MET_UCHAR, MET_CHAR, MET_USHORT, MET_SHORT, MET_FLOAT)"};
  Volume v;
  v.dims = d;
  v.name = path.stem().string();
  const std::string* sp = kv.find("ElementSpacing");
  if (!sp) sp = kv.find("ElementSize");
  if (sp) {
    std::vector<double> s;
    if (!parse_numbers(*sp, 3, s) || !(s[0] > 0 && s[1] > 0 && s[2] > 0)) {
      return Error{where + ": ElementSpacing '" + *sp + "' must be three positive numbers"};
    }
    v.spacing = {s[0], s[1], s[2]};
  }
  bool msb = false;
  for (const char* key : {"ElementByteOrderMSB", "BinaryDataByteOrderMSB"}) {
    if (const std::string* m = kv.find(key)) msb = lower(trim(*m)) == "true";
  }
  bool compressed = false;
  if (const std::string* c = kv.find("CompressedData")) compressed = lower(trim(*c)) == "true";
  std::size_t expected = v.voxel_count() * width;
  std::string data_file = trim(*kv.find("ElementDataFile"));
  std::vector<std::byte> raw;
  std::vector<std::uint8_t> stored;
  if (lower(data_file) == "local") {
    stored.assign(bytes->begin() + static_cast<std::ptrdiff_t>(data_offset), bytes->end());
  } else {
    auto other = read_file(path.parent_path() / data_file);
    if (!other) return other.error().wrap(where);
    stored = std::move(other).value();
  }
  if (compressed) {
    auto inflated = inflate_zlib(stored, expected);
    if (!inflated) return inflated.error().wrap(where);
    stored = std::move(inflated).value();
  }
  if (stored.size() != expected) {
    return Error{where + ": size mismatch: " + std::to_string(stored.size()) + " bytes of voxel data, DimSize x " +
                 *type + " asks for " + std::to_string(expected)};
  }
  raw.resize(expected);
  std::memcpy(raw.data(), stored.data(), expected);
  if (msb == kHostLittle) byteswap_in_place(raw, width);
  if (ty == "met_uchar") {
    v.format = VoxelFormat::u8;
    v.data = std::move(raw);
  } else if (ty == "met_ushort") {
    v.format = VoxelFormat::u16;
    v.data = std::move(raw);
  } else if (ty == "met_float") {
    v.format = VoxelFormat::f32;
    v.data = std::move(raw);
  } else if (ty == "met_char") {
    v.format = VoxelFormat::f32;
    v.data = to_float_bytes<std::int8_t>(raw.data(), v.voxel_count());
  } else {
    v.format = VoxelFormat::f32;
    v.data = to_float_bytes<std::int16_t>(raw.data(), v.voxel_count());
  }
  compute_value_range(v);
  if (auto s = v.validate(); !s) return s.error().wrap(where);
  return v;
}

Result<Volume> load_volume(const fs::path& path) {
  std::string s = path.string();
  if (s.rfind("synthetic:", 0) == 0) return make_synthetic_from_name(s);
  std::string l = lower(s);
  if (ends_with(l, ".dat")) return load_dat(path);
  if (ends_with(l, ".mhd") || ends_with(l, ".mha")) return load_metaimage(path);
  if (ends_with(l, ".nii") || ends_with(l, ".nii.gz")) return load_nifti(path);
  if (ends_with(l, ".raw")) {
    return Error{s + ": a headerless .raw volume needs its dimensions and format (--raw-dims, --raw-format)"};
  }
  return Error{s + ": unknown volume format (supported: .dat + .raw, .mhd, .mha, .nii, .nii.gz, "
                   "headerless raw with --raw-dims, synthetic:<kind>:<size>)"};
}

// ---- Synthetic volumes ----

const char* to_string(SyntheticKind k) {
  switch (k) {
    case SyntheticKind::uniform: return "uniform";
    case SyntheticKind::gradient: return "gradient";
    case SyntheticKind::high_frequency: return "highfreq";
    case SyntheticKind::mandelbulb: return "mandelbulb";
    case SyntheticKind::sphere: return "sphere";
  }
  return "?";
}

Result<SyntheticKind> parse_synthetic_kind(std::string_view text) {
  for (auto k : {SyntheticKind::uniform, SyntheticKind::gradient, SyntheticKind::high_frequency,
                 SyntheticKind::mandelbulb, SyntheticKind::sphere}) {
    if (text == to_string(k)) return k;
  }
  return Error{"unknown synthetic volume '" + std::string(text) +
               "' (uniform, gradient, highfreq, mandelbulb, sphere)"};
}

namespace {

// Smooth escape value of the power-8 Mandelbulb at c: 1 inside, falling towards 0 outside.
double mandelbulb_value(double cx, double cy, double cz) {
  constexpr int kIter = 10;
  constexpr double kPower = 8.0;
  double x = cx, y = cy, z = cz;
  double r = 0;
  int i = 0;
  for (; i < kIter; ++i) {
    r = std::sqrt(x * x + y * y + z * z);
    if (r > 2.0) break;
    double theta = std::acos(r > 0 ? std::clamp(z / r, -1.0, 1.0) : 0.0) * kPower;
    double phi = std::atan2(y, x) * kPower;
    double rp = std::pow(r, kPower);
    x = rp * std::sin(theta) * std::cos(phi) + cx;
    y = rp * std::sin(theta) * std::sin(phi) + cy;
    z = rp * std::cos(theta) + cz;
  }
  if (i == kIter) return 1.0;
  // Fractional escape count for smooth shells; points that escape within the first three
  // iterations are empty space (0), so the fractal sits in air that skipping can pass over.
  double smooth = i + 1 - std::log(std::log(std::max(r, 2.0001))) / std::log(kPower);
  return std::clamp((smooth - 3.0) / (kIter - 3.0), 0.0, 1.0) * 0.85;
}

}  // namespace

Volume make_synthetic(SyntheticKind kind, int size, std::uint8_t uniform_value) {
  Volume v;
  v.dims = {size, size, size};
  v.format = VoxelFormat::u8;
  v.data.resize(v.voxel_count());
  v.value_min = 0;
  v.value_max = 255;
  v.name = std::string("synthetic-") + to_string(kind) + "-" + std::to_string(size);
  auto put = [&](int x, int y, int z, double t) {
    v.data[(static_cast<std::size_t>(z) * size + y) * size + x] =
        static_cast<std::byte>(static_cast<std::uint8_t>(std::lround(std::clamp(t, 0.0, 1.0) * 255.0)));
  };
  auto slab = [&](int z0, int z1) {
    for (int z = z0; z < z1; ++z)
      for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
          double u = (x + 0.5) / size, w = (y + 0.5) / size, s = (z + 0.5) / size;  // (0, 1)
          switch (kind) {
            case SyntheticKind::uniform:
              v.data[(static_cast<std::size_t>(z) * size + y) * size + x] = static_cast<std::byte>(uniform_value);
              break;
            case SyntheticKind::gradient: put(x, y, z, u); break;
            case SyntheticKind::high_frequency: {
              // Period of 8 voxels along every axis.
              double k = 2 * 3.14159265358979323846 * size / 8.0;
              put(x, y, z, 0.5 + 0.5 * std::sin(k * u) * std::sin(k * w) * std::sin(k * s));
              break;
            }
            case SyntheticKind::sphere: {
              double dx = u - 0.5, dy = w - 0.5, dz = s - 0.5;
              double r = std::sqrt(dx * dx + dy * dy + dz * dz);
              put(x, y, z, r < 0.2 ? 1.0 - r : 0.0);
              break;
            }
            case SyntheticKind::mandelbulb:
              put(x, y, z, mandelbulb_value((u - 0.5) * 2.3, (w - 0.5) * 2.3, (s - 0.5) * 2.3));
              break;
          }
        }
  };
  unsigned threads = std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
  if (kind != SyntheticKind::mandelbulb || threads == 1 || size < 32) {
    slab(0, size);
  } else {
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) {
      int z0 = static_cast<int>(size * t / threads), z1 = static_cast<int>(size * (t + 1) / threads);
      pool.emplace_back(slab, z0, z1);
    }
    for (auto& th : pool) th.join();
  }
  return v;
}

Result<Volume> make_synthetic_from_name(std::string_view spec) {
  std::string s(spec);
  if (s.rfind("synthetic:", 0) != 0) return Error{"'" + s + "' is not a synthetic volume name (synthetic:<kind>[:<size>])"};
  std::string rest = s.substr(10);
  std::string kind = rest, size_text;
  if (auto colon = rest.find(':'); colon != std::string::npos) {
    kind = rest.substr(0, colon);
    size_text = rest.substr(colon + 1);
  }
  auto k = parse_synthetic_kind(kind);
  if (!k) return k.error();
  int size = 128;
  if (!size_text.empty()) {
    auto [ptr, ec] = std::from_chars(size_text.data(), size_text.data() + size_text.size(), size);
    if (ec != std::errc() || ptr != size_text.data() + size_text.size() || size < 2 || size > 1024) {
      return Error{"'" + s + "': size must be an integer in 2..1024"};
    }
  }
  return make_synthetic(*k, size);
}

// ---- Block ranges ----

BlockRanges compute_block_ranges(const Volume& v, int block_size) {
  BlockRanges br;
  const int bs = std::max(block_size, 1);
  br.block_size = bs;
  for (int a = 0; a < 3; ++a) br.blocks[a] = (v.dims[a] + bs - 1) / bs;
  std::size_t n = static_cast<std::size_t>(br.blocks[0]) * br.blocks[1] * br.blocks[2];
  br.min.assign(n, 1.0f);
  br.max.assign(n, 0.0f);
  // Per-slab-row pass: min/max of each voxel go into every block whose border it touches.
  auto block_span = [bs](int i, int blocks) {
    // Voxel i is inside block i / bs and in the one-voxel border of its neighbours.
    int b = i / bs;
    int lo = (i % bs == 0 && b > 0) ? b - 1 : b;
    int hi = (i % bs == bs - 1 && b + 1 < blocks) ? b + 1 : b;
    if (bs == 1) {  // a one-voxel block's border reaches both neighbours
      lo = std::max(b - 1, 0);
      hi = std::min(b + 1, blocks - 1);
    }
    return std::pair<int, int>{lo, hi};
  };
  double range = v.value_max - v.value_min;
  for (int z = 0; z < v.dims[2]; ++z) {
    auto [bz0, bz1] = block_span(z, br.blocks[2]);
    for (int y = 0; y < v.dims[1]; ++y) {
      auto [by0, by1] = block_span(y, br.blocks[1]);
      for (int x = 0; x < v.dims[0]; ++x) {
        auto [bx0, bx1] = block_span(x, br.blocks[0]);
        double raw = v.value(x, y, z);
        float t = static_cast<float>(std::clamp((raw - v.value_min) / range, 0.0, 1.0));
        if (!std::isfinite(raw)) t = 0;
        for (int bz = bz0; bz <= bz1; ++bz)
          for (int by = by0; by <= by1; ++by)
            for (int bx = bx0; bx <= bx1; ++bx) {
              std::size_t b = (static_cast<std::size_t>(bz) * br.blocks[1] + by) * br.blocks[0] + bx;
              br.min[b] = std::min(br.min[b], t);
              br.max[b] = std::max(br.max[b], t);
            }
      }
    }
  }
  return br;
}

namespace {

// One axis of the separable L-infinity distance transform: out(i) = min_k max(|i - k|, in(k)).
// The search around i stops once |i - k| reaches the best value found.
void chebyshev_pass(std::vector<std::uint32_t>& d, const std::array<int, 3>& blocks, int axis, std::uint32_t cap) {
  const int n = blocks[axis];
  const std::size_t stride = axis == 0 ? 1 : axis == 1 ? static_cast<std::size_t>(blocks[0])
                                                       : static_cast<std::size_t>(blocks[0]) * blocks[1];
  const int o1 = axis == 0 ? 1 : 0, o2 = axis == 2 ? 1 : 2;  // the two other axes
  std::vector<std::uint32_t> line(static_cast<std::size_t>(n)), out(static_cast<std::size_t>(n));
  for (int j = 0; j < blocks[o2]; ++j)
    for (int i = 0; i < blocks[o1]; ++i) {
      std::array<int, 3> c{0, 0, 0};
      c[o1] = i;
      c[o2] = j;
      std::size_t base = (static_cast<std::size_t>(c[2]) * blocks[1] + c[1]) * blocks[0] + c[0];
      for (int k = 0; k < n; ++k) line[k] = d[base + k * stride];
      for (int k = 0; k < n; ++k) {
        std::uint32_t best = line[k];
        for (int r = 1; static_cast<std::uint32_t>(r) < best && (k - r >= 0 || k + r < n); ++r) {
          if (k - r >= 0) best = std::min(best, std::max<std::uint32_t>(r, line[k - r]));
          if (k + r < n) best = std::min(best, std::max<std::uint32_t>(r, line[k + r]));
        }
        out[k] = std::min(best, cap);
      }
      for (int k = 0; k < n; ++k) d[base + k * stride] = out[k];
    }
}

}  // namespace

std::vector<std::uint32_t> chebyshev_block_distance(const std::vector<std::uint8_t>& occupied,
                                                    const std::array<int, 3>& blocks, std::uint32_t cap) {
  std::vector<std::uint32_t> d(occupied.size());
  for (std::size_t i = 0; i < occupied.size(); ++i) d[i] = occupied[i] ? 0u : cap;
  if (d.empty() || d.size() != static_cast<std::size_t>(blocks[0]) * blocks[1] * blocks[2]) return d;
  // min over occupied o of max(|dx|, |dy|, |dz|) nests as three one-axis passes.
  for (int axis = 0; axis < 3; ++axis) chebyshev_pass(d, blocks, axis, cap);
  return d;
}

}  // namespace gazecast::renderer
