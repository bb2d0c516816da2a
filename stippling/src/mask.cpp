// The sampling mask file: a fixed little-endian header with its own CRC-32, then the payload
// (ray pixels, packed neighbour words) with a second CRC-32. Layout in docs/FORMATS.md.
#include "gazecast/stippling/mask.hpp"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>

#include "gazecast/common/files.hpp"

namespace gazecast::stippling {
namespace {

constexpr char kMagic[8] = {'G', 'Z', 'S', 'T', 'M', 'A', 'S', 'K'};
constexpr int kMaxSlots = 64;
constexpr int kMinWeightBits = 8;

static_assert(std::endian::native == std::endian::little, "the mask format is little-endian; add byte swaps");

std::uint32_t crc32_of(std::span<const std::uint8_t> bytes, std::uint32_t crc = 0) {
  uLong c = crc;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const auto n = static_cast<uInt>(std::min<std::size_t>(bytes.size() - done, 1u << 30));
    c = ::crc32(c, bytes.data() + done, n);
    done += n;
  }
  return static_cast<std::uint32_t>(c);
}

class Writer {
 public:
  template <class T>
  void put(T v) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    bytes.insert(bytes.end(), p, p + sizeof(T));
  }
  std::vector<std::uint8_t> bytes;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : bytes_(b) {}
  template <class T>
  T get() {
    T v{};
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::size_t pos() const { return pos_; }

 private:
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
};

struct Header {
  std::uint32_t version = kMaskFormatVersion;
  std::uint32_t header_bytes = 0;
  SamplingMask meta;  // geometry fields only
  std::uint32_t ray_count = 0;
  std::uint64_t payload_bytes = 0;
  std::uint32_t payload_crc = 0;
};

// Everything before the header CRC, in file order.
std::vector<std::uint8_t> header_body(const SamplingMask& m, std::uint32_t header_bytes, std::uint64_t payload_bytes,
                                      std::uint32_t payload_crc) {
  Writer w;
  for (char c : kMagic) w.put(static_cast<std::uint8_t>(c));
  w.put<std::uint32_t>(kMaskFormatVersion);
  w.put<std::uint32_t>(header_bytes);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.screen_width));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.screen_height));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.mask_width));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.mask_height));
  const auto& d = m.view.display;
  w.put<std::int32_t>(d.width_px);
  w.put<std::int32_t>(d.height_px);
  w.put<double>(d.width_m);
  w.put<double>(d.height_m);
  w.put<double>(d.distance_m);
  w.put<double>(m.view.origin_x_px);
  w.put<double>(m.view.origin_y_px);
  const auto& a = m.acuity;
  w.put<std::uint32_t>(static_cast<std::uint32_t>(a.model));
  for (double v : {a.user_scale, a.mar_w0_deg, a.mar_slope, a.gp_alpha, a.gp_e2_deg, a.gp_ct0, a.fovea_radius_deg,
                   a.gaussian_sigma_deg, a.density_floor, a.max_step_factor})
    w.put<double>(v);
  w.put<std::uint64_t>(m.seed);
  w.put<double>(m.ray_area);
  w.put<std::uint32_t>(m.iterations);
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.ray_count()));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.slots));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.index_bits));
  w.put<std::uint32_t>(static_cast<std::uint32_t>(m.weight_bits));
  w.put<std::uint32_t>(0);  // reserved
  w.put<std::uint64_t>(payload_bytes);
  w.put<std::uint32_t>(payload_crc);
  return std::move(w.bytes);
}

const std::size_t kHeaderBytes = header_body(SamplingMask{}, 0, 0, 0).size() + sizeof(std::uint32_t);

std::vector<std::uint8_t> ray_bytes(const SamplingMask& m) {
  Writer w;
  w.bytes.reserve(m.ray_count() * 8);
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    w.put<std::uint32_t>(static_cast<std::uint32_t>(std::floor(m.ray_x[i])));
    w.put<std::uint32_t>(static_cast<std::uint32_t>(std::floor(m.ray_y[i])));
  }
  return std::move(w.bytes);
}

std::span<const std::uint8_t> word_bytes(const SamplingMask& m) {
  return {reinterpret_cast<const std::uint8_t*>(m.neighbours.data()), m.neighbours.size() * sizeof(std::uint32_t)};
}

std::vector<std::uint8_t> full_header(const SamplingMask& m, std::span<const std::uint8_t> rays,
                                      std::span<const std::uint8_t> words) {
  const std::uint32_t pcrc = crc32_of(words, crc32_of(rays));
  auto h = header_body(m, static_cast<std::uint32_t>(kHeaderBytes), rays.size() + words.size(), pcrc);
  const std::uint32_t hcrc = crc32_of(h);
  Writer w;
  w.bytes = std::move(h);
  w.put<std::uint32_t>(hcrc);
  return std::move(w.bytes);
}

}  // namespace

std::uint32_t morton_code(std::uint32_t x, std::uint32_t y) {
  auto spread = [](std::uint32_t v) {
    v &= 0xffffu;
    v = (v | (v << 8)) & 0x00ff00ffu;
    v = (v | (v << 4)) & 0x0f0f0f0fu;
    v = (v | (v << 2)) & 0x33333333u;
    v = (v | (v << 1)) & 0x55555555u;
    return v;
  };
  return spread(x) | (spread(y) << 1);
}

int index_bits_for(std::size_t rays) {
  int bits = 1;
  while (bits < 32 && (std::size_t{1} << bits) < rays) ++bits;
  return bits;
}

std::vector<std::uint32_t> rays_on_screen(const SamplingMask& m, int gaze_x, int gaze_y) {
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    const int sx = static_cast<int>(m.ray_x[i]) + gaze_x - m.screen_width;
    const int sy = static_cast<int>(m.ray_y[i]) + gaze_y - m.screen_height;
    if (sx >= 0 && sy >= 0 && sx < m.screen_width && sy < m.screen_height) out.push_back(static_cast<std::uint32_t>(i));
  }
  return out;
}

std::vector<std::uint32_t> rays_read_by_screen(const SamplingMask& m, int gaze_x, int gaze_y) {
  std::vector<std::uint8_t> used(m.ray_count(), 0);
  for (std::uint32_t i : rays_on_screen(m, gaze_x, gaze_y)) used[i] = 1;
  for (int sy = 0; sy < m.screen_height; ++sy) {
    const int my = sy - gaze_y + m.screen_height;
    if (my < 0 || my >= m.mask_height) continue;
    for (int sx = 0; sx < m.screen_width; ++sx) {
      const int mx = sx - gaze_x + m.screen_width;
      if (mx < 0 || mx >= m.mask_width) continue;
      for (int s = 0; s < m.slots; ++s) {
        const auto nw = m.neighbour(mx, my, s);
        if (nw.weight > 0) used[nw.index] = 1;
      }
    }
  }
  std::vector<std::uint32_t> out;
  for (std::size_t i = 0; i < used.size(); ++i)
    if (used[i]) out.push_back(static_cast<std::uint32_t>(i));
  return out;
}

Status validate_sampling_mask(const SamplingMask& m) {
  auto fail = [](const std::string& what) { return Status(Error{"invalid sampling mask: " + what}); };
  if (m.screen_width <= 0 || m.screen_height <= 0) return fail("screen size must be positive");
  if (m.mask_width != 2 * m.screen_width || m.mask_height != 2 * m.screen_height)
    return fail("mask " + std::to_string(m.mask_width) + "x" + std::to_string(m.mask_height) + " is not twice the screen " +
                std::to_string(m.screen_width) + "x" + std::to_string(m.screen_height));
  if (m.mask_width > 65535 || m.mask_height > 65535) return fail("mask larger than 65535 pixels (Morton codes use 16 bits)");
  if (m.ray_x.size() != m.ray_y.size()) return fail("ray x and y arrays differ in length");
  if (m.ray_count() == 0) return fail("no rays");
  if (m.slots < 1 || m.slots > kMaxSlots) return fail("slots " + std::to_string(m.slots) + " outside 1.." + std::to_string(kMaxSlots));
  if (m.index_bits != index_bits_for(m.ray_count()) || m.index_bits + m.weight_bits != 32 || m.weight_bits < kMinWeightBits)
    return fail("index/weight bits " + std::to_string(m.index_bits) + "/" + std::to_string(m.weight_bits) + " do not fit " +
                std::to_string(m.ray_count()) + " rays in 32-bit words");
  const std::size_t npix = static_cast<std::size_t>(m.mask_width) * m.mask_height;
  if (m.neighbours.size() != npix * static_cast<std::size_t>(m.slots)) return fail("neighbour array has the wrong size");
  std::uint64_t prev = 0;
  for (std::size_t i = 0; i < m.ray_count(); ++i) {
    const float fx = m.ray_x[i], fy = m.ray_y[i];
    if (!(fx > 0 && fy > 0 && fx < static_cast<float>(m.mask_width) && fy < static_cast<float>(m.mask_height)) ||
        fx - std::floor(fx) != 0.5f || fy - std::floor(fy) != 0.5f)
      return fail("ray " + std::to_string(i) + " is not at a mask pixel centre");
    const std::uint64_t code = morton_code(static_cast<std::uint32_t>(fx), static_cast<std::uint32_t>(fy));
    if (i > 0 && code <= prev)
      return fail("rays " + std::to_string(i - 1) + " and " + std::to_string(i) + " break Morton order or share a pixel");
    prev = code;
  }
  const std::uint32_t imask = m.index_mask();
  const std::uint64_t wmax = (std::uint64_t{1} << m.weight_bits) - 1;
  const auto rays = static_cast<std::uint32_t>(m.ray_count());
  for (std::size_t p = 0; p < npix; ++p) {
    std::uint64_t sum = 0;
    for (int s = 0; s < m.slots; ++s) {
      const std::uint32_t wd = m.neighbours[p * m.slots + s];
      if ((wd & imask) >= rays)
        return fail("pixel " + std::to_string(p) + " names ray " + std::to_string(wd & imask) + " of " + std::to_string(rays));
      sum += wd >> m.index_bits;
    }
    if (sum != wmax) return fail("weights of pixel " + std::to_string(p) + " do not sum to one");
  }
  return ok_status();
}

std::vector<std::uint8_t> serialise_sampling_mask(const SamplingMask& m) {
  const auto rays = ray_bytes(m);
  const auto words = word_bytes(m);
  auto out = full_header(m, rays, words);
  out.insert(out.end(), rays.begin(), rays.end());
  out.insert(out.end(), words.begin(), words.end());
  return out;
}

Status save_sampling_mask(const std::filesystem::path& path, const SamplingMask& m) {
  if (auto s = validate_sampling_mask(m); !s) return s.error().wrap(path.string());
  const auto rays = ray_bytes(m);
  const auto words = word_bytes(m);
  const auto header = full_header(m, rays, words);
  auto writer = AtomicFileWriter::open(path);
  if (!writer) return writer.error();
  for (auto part : {std::span<const std::uint8_t>(header), std::span<const std::uint8_t>(rays), words})
    if (auto s = writer->write(part); !s) return s;
  return writer->commit();
}

Result<SamplingMask> parse_sampling_mask(std::span<const std::uint8_t> bytes, const MaskExpectation& expect) {
  const std::size_t size = bytes.size();
  if (size < sizeof(kMagic) + 8) return Error{"truncated: " + std::to_string(size) + " bytes is not even a mask header"};
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) return Error{"not a gazecast sampling mask (bad magic)"};
  Reader r(bytes);
  for (std::size_t i = 0; i < sizeof(kMagic); ++i) (void)r.get<std::uint8_t>();
  const auto version = r.get<std::uint32_t>();
  if (version != kMaskFormatVersion)
    return Error{"mask format version " + std::to_string(version) + ", this build reads version " +
                 std::to_string(kMaskFormatVersion) + " (rebuild the mask with this gazecast-stipple)"};
  const auto header_bytes = r.get<std::uint32_t>();
  if (header_bytes != kHeaderBytes)
    return Error{"corrupted header: header size " + std::to_string(header_bytes) + ", version 1 has " +
                 std::to_string(kHeaderBytes)};
  if (size < kHeaderBytes)
    return Error{"truncated: " + std::to_string(size) + " bytes, the header alone has " + std::to_string(kHeaderBytes)};
  {
    std::uint32_t stored = 0;
    std::memcpy(&stored, bytes.data() + kHeaderBytes - 4, 4);
    if (crc32_of(bytes.subspan(0, kHeaderBytes - 4)) != stored) return Error{"corrupted header (CRC-32 mismatch)"};
  }
  SamplingMask m;
  m.screen_width = static_cast<int>(r.get<std::uint32_t>());
  m.screen_height = static_cast<int>(r.get<std::uint32_t>());
  m.mask_width = static_cast<int>(r.get<std::uint32_t>());
  m.mask_height = static_cast<int>(r.get<std::uint32_t>());
  auto& d = m.view.display;
  d.width_px = r.get<std::int32_t>();
  d.height_px = r.get<std::int32_t>();
  d.width_m = r.get<double>();
  d.height_m = r.get<double>();
  d.distance_m = r.get<double>();
  m.view.origin_x_px = r.get<double>();
  m.view.origin_y_px = r.get<double>();
  m.view.width_px = m.screen_width;
  m.view.height_px = m.screen_height;
  const auto model = r.get<std::uint32_t>();
  if (model > static_cast<std::uint32_t>(foveation::AcuityModel::gaussian))
    return Error{"unknown acuity model " + std::to_string(model)};
  auto& a = m.acuity;
  a.model = static_cast<foveation::AcuityModel>(model);
  for (double* v : {&a.user_scale, &a.mar_w0_deg, &a.mar_slope, &a.gp_alpha, &a.gp_e2_deg, &a.gp_ct0, &a.fovea_radius_deg,
                    &a.gaussian_sigma_deg, &a.density_floor, &a.max_step_factor})
    *v = r.get<double>();
  m.seed = r.get<std::uint64_t>();
  m.ray_area = r.get<double>();
  m.iterations = r.get<std::uint32_t>();
  const auto ray_count = r.get<std::uint32_t>();
  m.slots = static_cast<int>(r.get<std::uint32_t>());
  m.index_bits = static_cast<int>(r.get<std::uint32_t>());
  m.weight_bits = static_cast<int>(r.get<std::uint32_t>());
  (void)r.get<std::uint32_t>();
  const auto payload_bytes = r.get<std::uint64_t>();
  const auto payload_crc = r.get<std::uint32_t>();

  if (m.mask_width != 2LL * m.screen_width || m.mask_height != 2LL * m.screen_height || m.mask_width <= 0 ||
      m.mask_height <= 0 || m.mask_width > 65535 || m.mask_height > 65535 || m.slots < 1 || m.slots > kMaxSlots ||
      ray_count == 0)
    return Error{"corrupted header: inconsistent sizes"};
  if (expect.screen_width && (expect.screen_width != m.screen_width || expect.screen_height != m.screen_height))
    return Error{"mask is for a " + std::to_string(m.screen_width) + "x" + std::to_string(m.screen_height) +
                 " screen, expected " + std::to_string(expect.screen_width) + "x" + std::to_string(expect.screen_height)};
  const std::uint64_t npix = static_cast<std::uint64_t>(m.mask_width) * m.mask_height;
  const std::uint64_t expected_payload = std::uint64_t{ray_count} * 8 + npix * static_cast<std::uint64_t>(m.slots) * 4;
  if (payload_bytes != expected_payload) return Error{"corrupted header: payload size does not match the mask sizes"};
  if (size < kHeaderBytes + expected_payload)
    return Error{"truncated: " + std::to_string(size) + " bytes, expected " + std::to_string(kHeaderBytes + expected_payload)};
  if (size > kHeaderBytes + expected_payload)
    return Error{"unexpected " + std::to_string(size - kHeaderBytes - expected_payload) + " trailing bytes"};
  const auto payload = bytes.subspan(kHeaderBytes);
  if (crc32_of(payload) != payload_crc) return Error{"corrupted payload (CRC-32 mismatch)"};

  Reader pr(payload);
  m.ray_x.resize(ray_count);
  m.ray_y.resize(ray_count);
  for (std::uint32_t i = 0; i < ray_count; ++i) {
    const auto px = pr.get<std::uint32_t>(), py = pr.get<std::uint32_t>();
    if (px >= static_cast<std::uint32_t>(m.mask_width) || py >= static_cast<std::uint32_t>(m.mask_height))
      return Error{"ray " + std::to_string(i) + " lies outside the mask"};
    m.ray_x[i] = static_cast<float>(px) + 0.5f;
    m.ray_y[i] = static_cast<float>(py) + 0.5f;
  }
  m.neighbours.resize(npix * static_cast<std::size_t>(m.slots));
  std::memcpy(m.neighbours.data(), payload.data() + pr.pos(), m.neighbours.size() * 4);
  if (auto s = validate_sampling_mask(m); !s) return s.error();
  return m;
}

Result<SamplingMask> load_sampling_mask(const std::filesystem::path& path, const MaskExpectation& expect) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return Error{path.string() + ": cannot open"};
  const auto size = static_cast<std::size_t>(in.tellg());
  std::vector<std::uint8_t> bytes(size);
  in.seekg(0);
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size)))
    return Error{path.string() + ": read error"};
  auto m = parse_sampling_mask(bytes, expect);
  if (!m) return m.error().wrap(path.string());
  return m;
}

}  // namespace gazecast::stippling
