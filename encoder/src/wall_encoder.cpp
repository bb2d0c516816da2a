#include "gazecast/encoder/wall_encoder.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <numeric>
#include <queue>
#include <cstring>
#include <string>

#include "ffmpeg_util.hpp"

namespace gazecast::encoder {

const char* to_string(Mode m) {
  switch (m) {
    case Mode::low: return "low";
    case Mode::medium: return "medium";
    case Mode::high: return "high";
    case Mode::foveated: return "foveated";
    case Mode::budgeted: return "budgeted";
  }
  return "?";
}

bool parse_mode(std::string_view text, Mode& out) {
  for (Mode m : kAllModes) {
    if (text == to_string(m)) {
      out = m;
      return true;
    }
  }
  return false;
}

int fixed_qp(Mode m) {
  switch (m) {
    case Mode::low: return 51;
    case Mode::medium: return 31;
    case Mode::high: return 11;
    case Mode::foveated:
    case Mode::budgeted: return 51;
  }
  return 51;
}

const char* to_string(Regions r) { return r == Regions::acuity ? "acuity" : "thesis"; }

bool parse_regions(std::string_view text, Regions& out) {
  for (Regions r : {Regions::thesis, Regions::acuity}) {
    if (text == to_string(r)) {
      out = r;
      return true;
    }
  }
  return false;
}

Status validate(const SessionConfig& c) {
  if (c.fps <= 0 || c.fps > 1000) return Error{"session: fps must be in 1..1000"};
  if (c.fixed_qp_override < -1 || c.fixed_qp_override > 51)
    return Error{"session: the fixed QP must be in 0..51, got " + std::to_string(c.fixed_qp_override)};
  const auto& f = c.fovea;
  if (f.best_qp < 0 || f.best_qp > 51 || f.worst_qp < 0 || f.worst_qp > 51 || f.best_qp > f.worst_qp) {
    return Error{"session: foveal QPs must satisfy 0 <= best <= worst <= 51, got best " + std::to_string(f.best_qp) +
                 ", worst " + std::to_string(f.worst_qp)};
  }
  if (!(f.falloff > 0) || f.core_radius < 0 || f.core_radius >= 1) {
    return Error{"session: foveal fall-off must be > 0 and the core radius in [0, 1)"};
  }
  if (c.regions == Regions::acuity) {
    const auto& a = c.acuity;
    if (a.best_qp < 0 || a.worst_qp > 51 || a.best_qp > a.worst_qp)
      return Error{"session: acuity QP bounds must satisfy 0 <= best <= worst <= 51"};
    if (!a.relation.valid())
      return Error{"session: the QP-detail relation needs ascending QPs in 0..51 with positive, non-decreasing detail"};
    const auto& p = c.prefilter;
    if (p.enabled && (p.max_level < 0 || p.max_level > 12 || !std::isfinite(p.level_offset) || !(p.fovea_deg >= 0)))
      return Error{"session: prefilter needs max_level in 0..12, a finite level offset and fovea_deg >= 0"};
  }
  if (c.refine.enabled) {
    if (c.refine.target_qp < 0 || c.refine.target_qp > 51) return Error{"session: refine target QP must be in 0..51"};
    if (c.refine.step < 1 || c.refine.step > 51) return Error{"session: refine step must be in 1..51 QP per frame"};
  }
  if (c.mode == Mode::budgeted) {
    const auto& b = c.budget;
    if (!(b.cap_mbps > 0)) return Error{"session: budget cap must be positive Mb/s"};
    if (b.tile_qps.empty()) return Error{"session: budget needs at least one tile QP choice"};
    for (int q : b.tile_qps) {
      if (q < 0 || q > 51) return Error{"session: budget tile QPs must be in 0..51"};
    }
    if (b.tile_px < 16 || b.tile_px % 16) return Error{"session: budget tile size must be a positive multiple of 16"};
    if (!(b.safety > 0) || b.safety > 1) return Error{"session: budget safety must be in (0, 1]"};
  }
  return ok_status();
}

namespace {

double qstep(int qp) { return 0.625 * std::pow(2.0, qp / 6.0); }
double rate_factor(int qp) { return std::pow(2.0, (31 - qp) / 6.0); }

struct NodeState {
  H264Encoder encoder;
  detail::SwsPtr sws;
  Yuv420Image yuv;
  std::vector<float> activity;  // per MB: 1 + mean |gradient| of luma
  std::vector<float> variance;  // per MB: luma variance
  double k_p = 0.5;             // bits per activity unit at QP 31, P frames (refitted)
  double k_i = 1.5;             // same, IDR frames
  bool fitted_p = false;
  std::int64_t frames = 0;
  bool idr_pending = true;      // the first frame is IDR
  std::vector<std::uint8_t> last_source;  // refinement: the previous frame's RGBA, tightly packed
  int still = 0;                // refinement: frames the source has not changed
};

// Copies `v` into `last` (tightly packed) and says whether it equals what `last` held.
bool same_as_last(const RgbaView& v, std::vector<std::uint8_t>& last) {
  const std::size_t row = static_cast<std::size_t>(v.width) * 4;
  const std::size_t size = row * static_cast<std::size_t>(v.height);
  bool same = last.size() == size;
  if (!same) last.assign(size, 0);
  for (int y = 0; y < v.height; ++y) {
    const std::uint8_t* src = v.data + static_cast<std::ptrdiff_t>(y) * v.stride;
    std::uint8_t* dst = last.data() + static_cast<std::size_t>(y) * row;
    if (same && std::memcmp(src, dst, row) != 0) same = false;
    if (!same) std::memcpy(dst, src, row);
  }
  return same;
}

}  // namespace

struct WallEncoder::Impl {
  WallLayout layout;
  SessionConfig config;
  std::vector<NodeState> nodes;
  std::deque<double> window;  // bits of the last fps-1 frames (all nodes)

  foveation::QpMap fovea_map(std::size_t k, const Gaze& gaze, const foveation::QpMapParams& p) const {
    const NodeRegion& n = layout.nodes[k];
    if (config.regions == Regions::acuity) {
      foveation::AcuityQpParams a = config.acuity;
      // Budgeted under a tight cap raises the best QP; the acuity map's bound follows.
      a.best_qp = std::min(a.worst_qp, a.best_qp + std::max(0, p.best_qp - config.fovea.best_qp));
      return foveation::acuity_qp_map(layout.wall(), n.x, n.y, n.width, n.height, gaze.viewers, a);
    }
    std::vector<foveation::PixelRect> local;
    for (const auto& r : gaze.regions) {
      if (intersects(n, r)) local.push_back(to_node(n, r));  // translated, not clipped: centres stay
    }
    return foveation::qp_map(n.width, n.height, local, p);
  }
  Result<WallFrame> encode_budgeted(const std::vector<RgbaView>& views, const Gaze& gaze);

  bool prefiltering() const {
    return config.regions == Regions::acuity && config.prefilter.enabled &&
           (config.mode == Mode::foveated || config.mode == Mode::budgeted);
  }
  std::optional<BlurMap> blur_map_of(std::size_t k, const Gaze& gaze) const {
    if (!prefiltering()) return std::nullopt;
    const NodeRegion& n = layout.nodes[k];
    return blur_map(foveation::acuity_detail_map(layout.wall(), n.x, n.y, n.width, n.height, gaze.viewers,
                                                 config.acuity.acuity, config.prefilter.fovea_deg),
                    config.prefilter);
  }
};

WallEncoder::WallEncoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
WallEncoder::WallEncoder(WallEncoder&&) noexcept = default;
WallEncoder& WallEncoder::operator=(WallEncoder&&) noexcept = default;
WallEncoder::~WallEncoder() = default;
const WallLayout& WallEncoder::layout() const { return impl_->layout; }
const SessionConfig& WallEncoder::config() const { return impl_->config; }

void WallEncoder::request_keyframe(std::size_t node) {
  if (node < impl_->nodes.size()) {
    impl_->nodes[node].encoder.request_keyframe();
    impl_->nodes[node].idr_pending = true;
  }
}
void WallEncoder::request_keyframe_all() {
  for (std::size_t k = 0; k < impl_->nodes.size(); ++k) request_keyframe(k);
}

foveation::QpMap WallEncoder::foveal_qp_map(std::size_t node, const std::vector<foveation::PixelRect>& regions) const {
  return impl_->fovea_map(node, Gaze{regions, {}}, impl_->config.fovea);
}
foveation::QpMap WallEncoder::foveal_qp_map(std::size_t node, const Gaze& gaze) const {
  return impl_->fovea_map(node, gaze, impl_->config.fovea);
}
std::optional<BlurMap> WallEncoder::prefilter_map(std::size_t node, const Gaze& gaze) const {
  return impl_->blur_map_of(node, gaze);
}

Result<WallEncoder> WallEncoder::create(const WallLayout& layout, const SessionConfig& config) {
  auto st = validate(layout);
  if (!st) return st.error().wrap("wall layout");
  st = validate(config);
  if (!st) return st.error();
  auto impl = std::make_unique<Impl>();
  impl->layout = layout;
  impl->config = config;
  for (std::size_t k = 0; k < layout.nodes.size(); ++k) {
    EncoderConfig ec = config.encoder;
    ec.width = layout.nodes[k].width;
    ec.height = layout.nodes[k].height;
    ec.fps = config.fps;
    ec.base_qp = config.fixed_qp_override >= 0 ? config.fixed_qp_override : fixed_qp(config.mode);
    if (config.mode == Mode::foveated || config.mode == Mode::budgeted) ec.base_qp = config.fovea.worst_qp;
    auto enc = H264Encoder::create(ec);
    if (!enc) return enc.error().wrap("node " + std::to_string(k) + " ('" + layout.nodes[k].name + "')");
    impl->nodes.push_back(NodeState{std::move(enc).value(), nullptr, {}, {}, {}});
  }
  return WallEncoder(std::move(impl));
}

Result<WallFrame> WallEncoder::encode(const RgbaView& wall_frame, const std::vector<foveation::PixelRect>& regions) {
  return encode(wall_frame, Gaze{regions, {}});
}

namespace {
// Refinement step `still` of a foveated map: every macroblock `step` QP per still frame below its
// foveated QP, not below the target (nor above its foveated QP).
void refine_map(foveation::QpMap& map, const RefineParams& r, int still) {
  for (auto& q : map.qp) {
    const int lowered = std::max(r.target_qp, static_cast<int>(q) - r.step * still);
    q = static_cast<std::int8_t>(std::min<int>(q, lowered));
  }
}
}  // namespace

Result<WallFrame> WallEncoder::encode(const RgbaView& wall_frame, const Gaze& gaze) {
  Impl& s = *impl_;
  auto views = split_frame(wall_frame, s.layout);
  if (!views) return views.error();
  if (s.config.mode == Mode::budgeted) return s.encode_budgeted(*views, gaze);
  WallFrame out;
  out.fovea_best_qp = s.config.mode == Mode::foveated ? s.config.fovea.best_qp : fixed_qp(s.config.mode);
  for (std::size_t k = 0; k < s.nodes.size(); ++k) {
    Result<EncodedFrame> f = Error{""};
    if (s.config.mode == Mode::foveated) {
      foveation::QpMap map = s.fovea_map(k, gaze, s.config.fovea);
      std::optional<BlurMap> blur = s.blur_map_of(k, gaze);
      if (s.config.refine.enabled) {
        NodeState& n = s.nodes[k];
        n.still = same_as_last((*views)[k], n.last_source) ? n.still + 1 : 0;
        if (n.still > 0) {
          refine_map(map, s.config.refine, n.still);
          if (blur) {
            // No prefilter while refining: refinement aims at the whole wall at the target QP's
            // quality, and detail brought back into a P frame (a level per frame was tried, and
            // all at once) stays in x264's dead zone: a macroblock whose residual quantises to
            // zero is skipped, the blur stays (0.3-0.6 dB short of the target for good). So the
            // first still frame is coded afresh, the later ones refine it as without the filter.
            if (n.still == 1) s.nodes[k].encoder.request_keyframe();
            blur.reset();
          }
        }
        out.refine_steps.push_back(n.still);
      }
      f = s.nodes[k].encoder.encode((*views)[k], &map, blur ? &*blur : nullptr);
    } else {
      f = s.nodes[k].encoder.encode((*views)[k]);
    }
    if (!f) return f.error().wrap("node " + std::to_string(k));
    out.total_bits += f->bits();
    out.nodes.push_back(std::move(f).value());
  }
  return out;
}

Result<WallFrame> WallEncoder::Impl::encode_budgeted(const std::vector<RgbaView>& views, const Gaze& gaze) {
  auto t0 = std::chrono::steady_clock::now();
  const BudgetParams& bp = config.budget;
  const int tmb = bp.tile_px / 16;  // tile edge in macroblocks
  WallFrame out;

  // 1. Colour conversion and per-macroblock activity / variance of the source luma.
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    NodeState& n = nodes[k];
    const RgbaView& v = views[k];
    if (!n.sws) {
      n.sws.reset(sws_getContext(v.width, v.height, AV_PIX_FMT_RGBA, v.width, v.height, AV_PIX_FMT_YUV420P,
                                 SWS_BILINEAR, nullptr, nullptr, nullptr));
      if (!n.sws) return Error{"budgeted: libswscale has no RGBA -> YUV420P conversion"};
      n.yuv = Yuv420Image(v.width, v.height);
    }
    const std::uint8_t* src[1] = {v.data};
    int src_stride[1] = {static_cast<int>(v.stride)};
    std::uint8_t* dst[3] = {n.yuv.y.data(), n.yuv.u.data(), n.yuv.v.data()};
    int dst_stride[3] = {n.yuv.width, n.yuv.chroma_width(), n.yuv.chroma_width()};
    sws_scale(n.sws.get(), src, src_stride, 0, v.height, dst, dst_stride);
    const int mbw = n.encoder.mb_width(), mbh = n.encoder.mb_height();
    n.activity.assign(static_cast<std::size_t>(mbw) * mbh, 1.0f);
    n.variance.assign(static_cast<std::size_t>(mbw) * mbh, 0.0f);
    const int w = n.yuv.width, h = n.yuv.height;
    for (int my = 0; my < mbh; ++my) {
      for (int mx = 0; mx < mbw; ++mx) {
        double grad = 0, sum = 0, sum2 = 0;
        int count = 0;
        for (int y = my * 16; y < std::min(h, my * 16 + 16); ++y) {
          const std::uint8_t* row = n.yuv.y.data() + static_cast<std::size_t>(y) * w;
          const std::uint8_t* below = y + 1 < h ? row + w : row;
          for (int x = mx * 16; x < std::min(w, mx * 16 + 16); ++x) {
            int p = row[x];
            int right = x + 1 < w ? row[x + 1] : p;
            grad += std::abs(right - p) + std::abs(below[x] - p);
            sum += p;
            sum2 += static_cast<double>(p) * p;
            ++count;
          }
        }
        std::size_t i = static_cast<std::size_t>(my) * mbw + mx;
        n.activity[i] = static_cast<float>(1.0 + grad / count);
        double mean = sum / count;
        n.variance[i] = static_cast<float>(std::max(0.0, sum2 / count - mean * mean));
      }
    }
  }

  // 2. The frame's budget: never let the 1-s window that ends with this frame pass the cap.
  const double cap_bits = bp.cap_mbps * 1e6;
  const double window_prev = std::accumulate(window.begin(), window.end(), 0.0);
  const double budget = bp.safety * std::max(0.0, std::min(cap_bits / config.fps, cap_bits - window_prev));
  out.budget_bits = budget;

  // 3. Per tile and choice: predicted bits and distortion, with the foveal QPs on top.
  struct Tile {
    std::size_t node;
    int tx, ty;
    std::vector<double> bits, dist;
    std::size_t choice = 0;
  };
  std::vector<int> choices = bp.tile_qps;
  std::sort(choices.begin(), choices.end(), std::greater<>());  // worst first
  choices.erase(std::unique(choices.begin(), choices.end()), choices.end());

  std::vector<foveation::QpMap> fmaps(nodes.size());
  std::vector<Tile> tiles;
  double base_bits = 0;
  int fovea_best = config.fovea.best_qp;
  for (;;) {
    foveation::QpMapParams fp = config.fovea;
    fp.best_qp = fovea_best;
    tiles.clear();
    base_bits = 0;
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      NodeState& n = nodes[k];
      fmaps[k] = fovea_map(k, gaze, fp);
      const double kk = n.idr_pending ? n.k_i : n.k_p;
      const int mbw = n.encoder.mb_width(), mbh = n.encoder.mb_height();
      const int tiles_x = (mbw + tmb - 1) / tmb, tiles_y = (mbh + tmb - 1) / tmb;
      for (int ty = 0; ty < tiles_y; ++ty) {
        for (int tx = 0; tx < tiles_x; ++tx) {
          Tile t{k, tx, ty, std::vector<double>(choices.size(), 0.0), std::vector<double>(choices.size(), 0.0)};
          for (int my = ty * tmb; my < std::min(mbh, ty * tmb + tmb); ++my) {
            for (int mx = tx * tmb; mx < std::min(mbw, tx * tmb + tmb); ++mx) {
              std::size_t i = static_cast<std::size_t>(my) * mbw + mx;
              int fq = fmaps[k].qp[i];
              for (std::size_t c = 0; c < choices.size(); ++c) {
                int q = std::min(choices[c], fq);
                t.bits[c] += kk * n.activity[i] * rate_factor(q);
                t.dist[c] += 256.0 * std::min(qstep(q) * qstep(q) / 12.0, static_cast<double>(n.variance[i]) + 1.0);
              }
            }
          }
          base_bits += t.bits[0];
          tiles.push_back(std::move(t));
        }
      }
    }
    if (base_bits <= budget || fovea_best >= config.fovea.worst_qp) break;
    fovea_best = std::min(config.fovea.worst_qp, fovea_best + 4);
  }
  out.fovea_best_qp = fovea_best;

  // 4. Greedy multiple-choice knapsack: best distortion drop per extra bit first.
  double planned = base_bits;
  using Item = std::pair<double, std::size_t>;  // (gain per bit, tile)
  std::priority_queue<Item> heap;
  auto push_next = [&](std::size_t ti) {
    const Tile& t = tiles[ti];
    std::size_t c = t.choice;
    if (c + 1 >= choices.size()) return;
    double db = t.bits[c + 1] - t.bits[c];
    double dd = t.dist[c] - t.dist[c + 1];
    heap.push({db > 1e-9 ? dd / db : 1e300, ti});
  };
  for (std::size_t ti = 0; ti < tiles.size(); ++ti) push_next(ti);
  while (!heap.empty()) {
    auto [gain, ti] = heap.top();
    heap.pop();
    Tile& t = tiles[ti];
    double db = t.bits[t.choice + 1] - t.bits[t.choice];
    if (gain <= 0) continue;
    if (planned + db > budget) continue;  // this tile stays; cheaper upgrades elsewhere may still fit
    planned += db;
    ++t.choice;
    push_next(ti);
  }
  out.predicted_bits = planned;

  // 5. Per node QP map = min(tile QP, foveal QP); encode; refit the rate model.
  out.tile_qps.assign(nodes.size(), {});
  std::vector<foveation::QpMap> maps = fmaps;
  for (const Tile& t : tiles) {
    NodeState& n = nodes[t.node];
    const int mbw = n.encoder.mb_width(), mbh = n.encoder.mb_height();
    for (int my = t.ty * tmb; my < std::min(mbh, t.ty * tmb + tmb); ++my) {
      for (int mx = t.tx * tmb; mx < std::min(mbw, t.tx * tmb + tmb); ++mx) {
        auto& cell = maps[t.node].qp[static_cast<std::size_t>(my) * mbw + mx];
        cell = static_cast<std::int8_t>(std::min<int>(cell, choices[t.choice]));
      }
    }
    out.tile_qps[t.node].push_back(choices[t.choice]);
  }
  out.plan_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    NodeState& n = nodes[k];
    const std::optional<BlurMap> blur = blur_map_of(k, gaze);
    auto f = n.encoder.encode(n.yuv.view(), &maps[k], blur ? &*blur : nullptr);
    if (!f) return f.error().wrap("node " + std::to_string(k));
    double unit = 0;
    for (std::size_t i = 0; i < n.activity.size(); ++i) unit += n.activity[i] * rate_factor(maps[k].qp[i]);
    double k_new = unit > 0 ? static_cast<double>(f->bits()) / unit : 0;
    if (f->idr) {
      n.k_i = k_new;
      if (!n.fitted_p) n.k_p = 0.5 * k_new;  // until a P frame was seen: a guess below the IDR's
    } else {
      // Grow at once (staying under the cap matters more), shrink slowly.
      n.k_p = k_new > n.k_p ? k_new : 0.7 * n.k_p + 0.3 * k_new;
      n.fitted_p = true;
    }
    n.idr_pending = false;
    ++n.frames;
    f->encode_ms += out.plan_ms / static_cast<double>(nodes.size());
    out.total_bits += f->bits();
    out.nodes.push_back(std::move(f).value());
  }
  window.push_back(static_cast<double>(out.total_bits));
  while (window.size() > static_cast<std::size_t>(std::max(0, config.fps - 1))) window.pop_front();
  return out;
}

}  // namespace gazecast::encoder
