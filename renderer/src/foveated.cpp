#include "gazecast/renderer/foveated.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <span>
#include <string>

#include "gazecast/common/log.hpp"
#include "gazecast/foveation/acuity.hpp"
#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast_shaders/compact.spv.h"
#include "gazecast_shaders/coarse.spv.h"
#include "gazecast_shaders/compact_count.spv.h"
#include "gazecast_shaders/reconstruct.spv.h"
#include "gazecast_shaders/temporal.spv.h"
#include "gazecast_shaders/upsample.spv.h"

namespace gazecast::renderer {
namespace {

// Keep in step with shaders/fov_common.glsl.
struct FoveatedPush {
  std::int32_t screen[4];
  std::int32_t mask[4];
  std::uint32_t bits[4];
  float geom[4];
  float geom2[4];
  float background[4];
  std::int32_t box[4];     // exact region origin (x, y), coarse grid width, height
  std::uint32_t frame[4];  // frame serial, coarse grid step, exact region end (x, y)
};
static_assert(sizeof(FoveatedPush) <= 128, "push constants must fit the guaranteed 128 bytes");

constexpr std::uint32_t kFlagStepFactors = 1;
constexpr std::uint32_t kFlagSparse = 2;
constexpr std::uint32_t kFlagTemporal = 8;
constexpr std::uint32_t kScanBlock = 256;  // mask rays per compaction invocation (shaders' kBlock)
constexpr int kStepTableSize = 1024;
// The step table's last entry when no ray is marked (beyond any eccentricity; compact.comp).
constexpr float kNoMarkedRays = 1e30f;

// Where the compaction starts marking factor-1 rays for the mid termination (negative: it marks
// none, the option being off).
double mid_termination_from(const FoveatedOptions& o) {
  return o.mid_termination_alpha >= 0 && o.mid_termination_from_deg >= 0 ? o.mid_termination_from_deg : -1.0;
}

// The coarse periphery starts where the mask's rays lie about 1.4 grid steps of 4 pixels apart;
// the grid step itself is FoveatedOptions::coarse_step (4 or 8). Buffers are sized for 4.
constexpr int kCoarseStartSpacing = 4;
constexpr int kFinestCoarseStep = 4;
bool valid_coarse_step(int step) { return step == 4 || step == 8; }

enum Binding : std::uint32_t {
  kMaskPos = 0,
  kGroupCounts = 1,
  kOutPos = 2,
  kOutStep = 3,
  kCastIndex = 4,  // per cast ray its mask ray (compact.comp; the raycaster's colour_index)
  kCount = 5,
  kStepTable = 6,
  kNeighbours = 7,
  kColours = 8,
  kImage = 9,
  kRing = 10,
  kSums = 11,
  // 12 held the reconstruction for a separate temporal pass; temporal.comp reconstructs itself
  // since session 5, so no shader uses it and the set has no binding 12 (kUnused).
  kUnused = 12,
  kFullColours = 13,
  kFullColourTexels = 14,
  kNeighboursFar = 15,
  kCoarseImage = 16,
  kTileHistory = 17,
  kExactRows = 18,
  // The temporal history read back through texel buffers (views of kRing, kSums, kTileHistory):
  // llvmpipe loads a storage buffer lane by lane, a texel buffer with a vector gather.
  kRingTexels = 19,
  kSumsTexels = 20,
  kTileHistoryTexels = 21,
  kBlockColours = 22,  // upsample.comp: per 8x8 block the one colour its pixels hold, if any
  kBindings = 23,
};

// The reconstruction reads its per-pixel words and the ray colours through texel buffers, not
// storage buffers: llvmpipe (lavapipe) loads a storage buffer lane by lane with a bounds branch
// per component, a texel buffer with vector gathers (the pass took about 40% less time).
VkDescriptorType descriptor_type(std::uint32_t binding) {
  switch (binding) {
    case kImage:
    case kCoarseImage: return VK_DESCRIPTOR_TYPE_STORAGE_IMAGE;
    case kNeighbours:
    case kNeighboursFar:
    case kFullColourTexels:
    case kExactRows:
    case kRingTexels:
    case kSumsTexels:
    case kTileHistoryTexels: return VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
    default: return VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
  }
}

enum Query : std::uint32_t { kQStart, kQCompact, kQRaycast, kQCoarse, kQUpsample, kQRecon, kQTemporal, kQueries };

bool same_camera(const Camera& a, const Camera& b) {
  return a.target == b.target && a.distance == b.distance && a.azimuth_deg == b.azimuth_deg &&
         a.elevation_deg == b.elevation_deg && a.fov_y_deg == b.fov_y_deg;
}

void compute_barrier(VkCommandBuffer c, VkAccessFlags dst_access, VkPipelineStageFlags dst_stage) {
  VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
  b.dstAccessMask = dst_access;
  vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, dst_stage, 0, 1, &b, 0, nullptr, 0, nullptr);
}

// Where the coarse periphery may start: beyond the last half-degree ring (eccentricity from the
// mask centre, the gaze at the viewport centre) in which the mask has more than one ray per
// 2 * kCoarseStartSpacing^2 pixels - beyond it its rays lie about 1.4 grid steps apart or more, so the
// interpolant changes little within a grid cell - and never within 1.5 degrees of the fovea's
// edge. (One ray per (2 * kCoarseStartSpacing)^2 pixels, two grid steps, made the exact region 21%
// larger for 0.0003 more peripheral SSIM: docs/FOVEATED.md.) Measured on the mask itself, not its acuity model: a mask denser than its model (one
// ray per pixel) gets no coarse periphery. Infinity when it has none.
double coarse_eccentricity(const stippling::SamplingMask& mask) {
  const foveation::View& v = mask.view;
  const double gx = 0.5 * mask.screen_width, gy = 0.5 * mask.screen_height;
  auto ecc = [&](double mx, double my) {
    return v.eccentricity_deg(mx - mask.screen_width + gx, my - mask.screen_height + gy, gx, gy);
  };
  constexpr double kRing = 0.5;
  std::vector<double> rays_in, pixels_in;
  auto ring = [&](double e) {
    auto i = static_cast<std::size_t>(std::max(0.0, e) / kRing);
    if (i >= rays_in.size()) {
      rays_in.resize(i + 1, 0.0);
      pixels_in.resize(i + 1, 0.0);
    }
    return i;
  };
  for (std::size_t i = 0; i < mask.ray_count(); ++i) {
    std::size_t at = ring(ecc(mask.ray_x[i], mask.ray_y[i]));
    rays_in[at] += 1;
  }
  constexpr int kEvery = 2;  // pixel areas from every other pixel in each axis
  for (int y = 0; y < mask.mask_height; y += kEvery) {
    for (int x = 0; x < mask.mask_width; x += kEvery) {
      std::size_t at = ring(ecc(x + 0.5, y + 0.5));
      pixels_in[at] += kEvery * kEvery;
    }
  }
  const double sparse = 1.0 / (2.0 * kCoarseStartSpacing * kCoarseStartSpacing);
  double from = mask.acuity.fovea_radius_deg + 1.5;
  for (std::size_t i = 0; i < rays_in.size(); ++i) {
    // Rings at the mask's corners hold few pixels; one ray more or less there says nothing.
    if (pixels_in[i] < 1024) continue;
    if (rays_in[i] > sparse * pixels_in[i]) from = std::max(from, (static_cast<double>(i) + 1) * kRing);
  }
  // Dense out to the mask's last rings (within a degree of its farthest pixel): no coarse part.
  if (from + 1.0 >= static_cast<double>(rays_in.size()) * kRing) return std::numeric_limits<double>::infinity();
  return from;
}

}  // namespace

struct FoveatedRenderer::Impl {
  const VulkanContext* ctx = nullptr;
  Renderer* renderer = nullptr;
  int width = 0, height = 0;
  int mask_width = 0, mask_height = 0;
  std::uint32_t rays = 0;
  int used_slots = 0;  // natural neighbours a pixel keeps (1..8)
  int index_bits = 0;
  foveation::View view;
  foveation::AcuityParams acuity;
  float table_per_deg = 1;
  double table_start_deg = -1;  // step_start_deg the step table holds
  double table_periphery_deg = -1;  // and its step_periphery_start_deg
  double table_mid_from_deg = -1;   // and where its marked rays start (negative: none)

  Buffer mask_pos, group_counts, out_pos, out_step, cast_index, count, step_table, neighbours, neighbours_far, colours, ring, sums, full_colours;
  Buffer tile_history;  // per 8x8 tile, two alternating (frame serial, frames of history) entries
  Buffer exact_rows;    // per row of 8x8 tiles, the exact region's pixels [x0, x1) (exact_rows_for)
  // Per block of the 8-pixel upsample, the one colour its pixels kept from the last frame, if any
  // (upsample.comp). Valid only while every frame since it was cleared wrote `out` through that
  // pipeline and the exact region's passes; any other frame clears it before the next.
  Buffer block_colours;
  bool block_colours_valid = false;
  Buffer image_readback, count_readback;
  UniqueBufferView neighbour_view, neighbour_far_view, full_colour_view, exact_rows_view;
  UniqueBufferView ring_view, sums_view, tile_history_view;
  Image out;
  // The far periphery's reconstruction, upsampled onto `out`: coarse_w x coarse_h for the finest
  // step; a coarser step uses its top-left grid_size(step).
  Image coarse;
  int coarse_w = 0, coarse_h = 0;
  std::array<int, 2> grid_size(int step) const { return {(width + step - 1) / step, (height + step - 1) / step}; }
  double coarse_from_deg = 0;  // beyond this eccentricity the coarse grid is shown
  // Screen pixels at least this far from every edge have a cast kept neighbour whatever the gaze:
  // there the passes run their variant without the far-word fallback (kFarWords false), which
  // llvmpipe would otherwise evaluate for every pixel (lanes in lockstep).
  int edge_margin = 0;
  // The grid is exactly one point per step x step pixels: upsample.comp writes blocks of that
  // size (kBlockStep), else one pixel per invocation.
  bool upsample_blocks(int step) const { return width % step == 0 && height % step == 0; }
  VkPipeline upsample_pipeline(int step) const {
    if (!upsample_blocks(step)) return p_upsample.get();
    return step == 8 ? p_upsample8.get() : p_upsample4.get();
  }
  bool coarse_supported = false;  // RGBA8 storage images (the grid is loaded by upsample.comp)
  UniqueDescriptorSetLayout set_layout;
  UniqueDescriptorPool pool;
  VkDescriptorSet set = VK_NULL_HANDLE;
  UniquePipelineLayout layout;
  UniquePipeline p_count, p_compact, p_coarse, p_reconstruct, p_temporal, p_upsample;
  UniquePipeline p_upsample4, p_upsample8;  // kBlockStep 4, 8 (p_upsample: per pixel)
  UniquePipeline p_reconstruct_near, p_temporal_near;  // kFarWords = false
  UniqueQueryPool queries;
  bool timestamps_ok = false;
  UniqueFence fence;
  VkCommandBuffer cmd = VK_NULL_HANDLE;

  // Temporal state.
  int history = 0;      // frames in the ring before this one (0: restart)
  int ring_slot = 0;    // slot the next frame writes
  int coarse_history = 0;  // frames in the coarse grid's ring before this one
  int coarse_step = kFinestCoarseStep;  // the grid step those frames used
  std::uint32_t frame = 0;  // serial number of the frame being recorded
  std::optional<Camera> last_camera;
  std::vector<std::array<float, 4>> last_tf;

  // What the latest record() did.
  bool last_timed = false;
  bool last_temporal = false;
  bool last_readback = false;
  bool last_count = false;
  bool last_samples = false;
  bool last_coarse = false;
  std::size_t last_exact_pixels = 0;
  int last_averaged = 1;
  std::array<int, 2> last_gaze{0, 0};

  ~Impl() {
    if (cmd && ctx) vkFreeCommandBuffers(ctx->device(), ctx->command_pool(), 1, &cmd);
  }

  Status create(const stippling::SamplingMask& mask, int max_slots);
  Status create_pipelines();
  FoveatedPush push(const GazeInput& g, std::uint32_t flags) const;
  // The remote session's host copies (created on first use): the cast colours read back, and
  // the received colours in mask order uploaded.
  Buffer samples_readback, samples_upload;

  // What one frame records, decided before any command: the pushes, the exact region, whether
  // the coarse grid and the temporal pass run.
  struct FramePlan {
    FoveatedPush pc{}, pc_coarse{};
    std::array<int, 4> box{};
    std::vector<std::array<std::int32_t, 2>> rows;  // exact_rows_for(gaze, box)
    bool coarse = false;
    int step = kFinestCoarseStep;  // coarse grid: pixels per point, points across and down
    std::array<int, 2> grid{};
    bool temporal = false;
  };
  // After last_gaze is set and frame advanced: the history restarts when `restart` (camera or
  // transfer function changed, saccade) or when temporal smoothing is off.
  FramePlan plan_frame(bool restart, const FoveatedOptions& options);
  // The earlier-readers barrier, the first timestamp and our descriptor set and pushes bound.
  void record_begin(VkCommandBuffer c, const FramePlan& plan);
  // Compaction and the raycast of the compacted list. mask_order: the raycaster writes each colour
  // to its mask ray's slot of full_colours (what the reconstruction reads; no scatter pass),
  // else in cast order to `colours` (cast_samples reads them back as the remote path's payload).
  Status record_cast(VkCommandBuffer c, const Camera& camera, const FramePlan& plan, const FoveatedOptions& options,
                     bool mask_order);
  // From full_colours (mask order) to the output image: coarse grid and its upsampling, the exact
  // region's reconstruction and temporal smoothing (one pass), readback copies.
  void record_reconstruction(VkCommandBuffer c, const FramePlan& plan, const FoveatedOptions& options);
  // Dispatches `pipe` in 8x8 work groups over rect {x0, y0, x1, y1} (nothing when it is empty),
  // with pc's box.xy = the rect's origin.
  void dispatch_rect(VkCommandBuffer c, FoveatedPush pc, VkPipeline pipe, const std::array<int, 4>& rect) const;
  // Dispatches 8x8 work groups over rect {x0, y0, x1, y1} (x0, y0 and every inner edge multiples
  // of 8, so no pixel runs twice): the part inside `interior` with `near`, the strips around it
  // with `full`; each dispatch gets pc with box.xy = its origin.
  void dispatch_split(VkCommandBuffer c, FoveatedPush pc, const std::array<int, 4>& rect,
                      const std::array<int, 4>& interior, VkPipeline full, VkPipeline near) const;
  Status submit_and_wait(const std::function<Status(VkCommandBuffer)>& record_fn, double* cpu_ms);

  // Step factor against eccentricity, the steps starting to grow at `start_deg`; beyond the
  // fovea's edge at least what a start at `periphery_deg` gives (negative: no floor). One more
  // entry after the kStepTableSize factors: the eccentricity from which the compaction marks the
  // factor-1 rays for RenderOptions::mid_termination_alpha (`mid_from_deg`; negative: none).
  std::vector<float> step_table_for(double start_deg, double periphery_deg, double mid_from_deg) const {
    std::vector<float> t(kStepTableSize + 1);
    for (int i = 0; i < kStepTableSize; ++i)
      t[static_cast<std::size_t>(i)] = static_cast<float>(
          foveated_step_factor(acuity, i / static_cast<double>(table_per_deg), start_deg, periphery_deg));
    t[kStepTableSize] = mid_from_deg >= 0 ? static_cast<float>(mid_from_deg) : kNoMarkedRays;
    return t;
  }
  // The exact region for the gaze: every pixel within coarse_from_deg of it, as whole 8x8 tiles
  // ({x0, y0, x1, y1}, pixels, x1/y1 exclusive and clamped to the screen).
  std::array<int, 4> exact_box(int gx, int gy) const;
  // The exact region tile by tile: per row of 8x8 tiles the pixels [x0, x1) of the tiles in `box`
  // that may hold a pixel within coarse_from_deg of the gaze (x0 == x1: none). The region is a
  // convex conic section, so each row's tiles are contiguous; the box's corners beyond it are
  // coarse (about a fifth of the box).
  std::vector<std::array<std::int32_t, 2>> exact_rows_for(int gx, int gy, const std::array<int, 4>& box) const;
};

std::vector<std::array<std::int32_t, 2>> FoveatedRenderer::Impl::exact_rows_for(int gx, int gy,
                                                                                const std::array<int, 4>& box) const {
  const int tiles_y = (height + 7) / 8;
  std::vector<std::array<std::int32_t, 2>> rows(static_cast<std::size_t>(tiles_y), {0, 0});
  const bool whole = box[0] == 0 && box[1] == 0 && box[2] == width && box[3] == height;
  for (int ty = box[1] / 8; ty * 8 < box[3]; ++ty) {
    auto& row = rows[static_cast<std::size_t>(ty)];
    if (whole || !std::isfinite(coarse_from_deg)) {
      row = {box[0], box[2]};
      continue;
    }
    // The tile's pixel centre nearest to the gaze; on this flat screen its eccentricity exceeds
    // the tile's least by at most a few percent (the angle per pixel changes slowly across the
    // viewport), which the 5% margin covers.
    const double cy = std::clamp(gy + 0.0, ty * 8 + 0.5, std::min(ty * 8 + 8, height) - 0.5);
    int first = -1, last = -1;
    for (int x0 = box[0]; x0 < box[2]; x0 += 8) {
      const double cx = std::clamp(gx + 0.0, x0 + 0.5, std::min(x0 + 8, width) - 0.5);
      if (view.eccentricity_deg(cx, cy, gx, gy) < coarse_from_deg * 1.05) {
        if (first < 0) first = x0;
        last = x0;
      }
    }
    if (first >= 0) row = {first, std::min(last + 8, box[2])};
  }
  return rows;
}

std::array<int, 4> FoveatedRenderer::Impl::exact_box(int gx, int gy) const {
  if (!std::isfinite(coarse_from_deg)) return {0, 0, width, height};
  // The pixels within an angle of the gaze form a convex conic section around it; search its
  // boundary along 32 directions and keep the farthest, with a margin for the directions between.
  const double limit = std::hypot(width, height);
  double reach = 0;
  for (int k = 0; k < 32; ++k) {
    double a = k * (2.0 * 3.14159265358979323846 / 32.0);
    double dx = std::cos(a), dy = std::sin(a);
    double lo = 0, hi = limit;
    if (view.eccentricity_deg(gx + hi * dx, gy + hi * dy, gx, gy) < coarse_from_deg) {
      reach = limit;
      break;
    }
    for (int i = 0; i < 24; ++i) {
      double mid = 0.5 * (lo + hi);
      if (view.eccentricity_deg(gx + mid * dx, gy + mid * dy, gx, gy) < coarse_from_deg) lo = mid;
      else hi = mid;
    }
    reach = std::max(reach, hi);
  }
  int r = static_cast<int>(std::ceil(reach * 1.02)) + 2;
  int x0 = std::max(0, (gx - r) / 8 * 8), y0 = std::max(0, (gy - r) / 8 * 8);
  int x1 = std::min(width, (gx + r + 8) / 8 * 8), y1 = std::min(height, (gy + r + 8) / 8 * 8);
  return {x0, y0, x1, y1};
}

Status FoveatedRenderer::Impl::create(const stippling::SamplingMask& mask, int max_slots) {
  if (mask.screen_width <= 0 || mask.screen_height <= 0 || mask.mask_width != 2 * mask.screen_width ||
      mask.mask_height != 2 * mask.screen_height) {
    return Error{"foveated: the mask is not twice its screen in each axis (" + std::to_string(mask.mask_width) + "x" +
                 std::to_string(mask.mask_height) + " for " + std::to_string(mask.screen_width) + "x" +
                 std::to_string(mask.screen_height) + ")"};
  }
  if (mask.ray_count() == 0 || mask.slots <= 0 ||
      mask.neighbours.size() != static_cast<std::size_t>(mask.mask_width) * mask.mask_height * mask.slots) {
    return Error{"foveated: the mask has no rays or its neighbour words do not cover the mask"};
  }
  width = mask.screen_width;
  height = mask.screen_height;
  mask_width = mask.mask_width;
  mask_height = mask.mask_height;
  rays = static_cast<std::uint32_t>(mask.ray_count());
  index_bits = mask.index_bits;
  view = mask.view;
  acuity = mask.acuity;

  const VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  std::vector<float> pos(2 * static_cast<std::size_t>(rays));
  for (std::uint32_t i = 0; i < rays; ++i) {
    pos[2 * i] = mask.ray_x[i];
    pos[2 * i + 1] = mask.ray_y[i];
  }
  auto up = [&](Buffer& b, std::span<const std::byte> bytes) -> Status {
    auto r = upload_buffer(*ctx, bytes, storage);
    if (!r) return r.error().wrap("foveated: uploading the mask");
    b = std::move(r).value();
    return ok_status();
  };
  if (auto s = up(mask_pos, std::as_bytes(std::span<const float>(pos))); !s) return s;
  // Two quads of neighbour words per mask pixel, each pixel's used slots first (the mask stores
  // the largest weight first): `near` holds the slots a pixel keeps (at most 4), `far` the
  // slots after them, up to 8 in all. The shader reads `far` when a pixel keeps more than 4
  // slots, and as a fallback when none of the kept neighbours was cast (a pixel at the screen's
  // edge whose largest neighbours lie off screen). Two buffers, not one of 8 words per pixel:
  // the common case reads 16 densely packed bytes per pixel.
  used_slots = std::clamp(max_slots, 1, std::min(mask.slots, 8));
  const int in_near = std::min(used_slots, 4);
  const std::size_t pixels_on_mask = mask.neighbours.size() / static_cast<std::size_t>(mask.slots);
  std::vector<std::uint32_t> near(pixels_on_mask * 4, 0u), far(pixels_on_mask * 4, 0u);
  // How far (pixels, in x or y) a mask pixel's nearest kept neighbour can lie: a screen pixel at
  // least that far from every edge always has a kept neighbour on screen (cast), so it never
  // needs the far fallback (see edge_margin).
  const std::uint32_t imask = index_bits >= 32 ? 0xffffffffu : ((1u << index_bits) - 1u);
  long reach = 0;
  for (std::size_t p = 0; p < pixels_on_mask; ++p) {
    const std::uint32_t* in = mask.neighbours.data() + p * static_cast<std::size_t>(mask.slots);
    const long px = static_cast<long>(p % static_cast<std::size_t>(mask.mask_width));
    const long py = static_cast<long>(p / static_cast<std::size_t>(mask.mask_width));
    long nearest = std::numeric_limits<long>::max();
    int k = 0;
    for (int j = 0; j < mask.slots && k < in_near + 4; ++j) {
      if ((in[j] >> index_bits) == 0) continue;
      if (k < in_near) {
        near[p * 4 + static_cast<std::size_t>(k)] = in[j];
        const std::size_t ray = in[j] & imask;
        if (ray < mask.ray_count()) {
          const long rx = static_cast<long>(std::floor(mask.ray_x[ray])), ry = static_cast<long>(std::floor(mask.ray_y[ray]));
          nearest = std::min(nearest, std::max(std::labs(rx - px), std::labs(ry - py)));
        }
      } else {
        far[p * 4 + static_cast<std::size_t>(k - in_near)] = in[j];
      }
      ++k;
    }
    if (nearest != std::numeric_limits<long>::max()) reach = std::max(reach, nearest);
  }
  edge_margin = used_slots > 4 ? std::numeric_limits<int>::max() / 4 : static_cast<int>(reach);
  log::debug("foveated: ", width, "x", height, " screen, kept neighbours within ", reach,
             " px of every mask pixel: no far-word fallback beyond ", edge_margin, " px from the edges");
  for (auto [buffer, words, what] : {std::tuple{&neighbours, &near, "near"}, std::tuple{&neighbours_far, &far, "far"}}) {
    auto r = upload_buffer(*ctx, std::as_bytes(std::span<const std::uint32_t>(*words)),
                           VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT);
    if (!r) return r.error().wrap(std::string("foveated: uploading the ") + what + " neighbour weights");
    *buffer = std::move(r).value();
  }

  // Step factor against eccentricity, from the foveation library, up to the largest
  // eccentricity a ray can have (screen corner to opposite screen corner).
  double max_ecc = view.eccentricity_deg(0, 0, width, height) + 1.0;
  table_per_deg = static_cast<float>((kStepTableSize - 1) / max_ecc);
  table_start_deg = acuity.step_start_deg;
  table_periphery_deg = -1;
  table_mid_from_deg = -1;
  std::vector<float> table = step_table_for(table_start_deg, table_periphery_deg, table_mid_from_deg);
  if (auto s = up(step_table, std::as_bytes(std::span<const float>(table))); !s) return s;

  std::uint32_t blocks = (rays + kScanBlock - 1) / kScanBlock;
  auto make = [&](Buffer& b, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use) -> Status {
    auto r = Buffer::create(*ctx, size, usage, use);
    if (!r) return r.error().wrap("foveated");
    b = std::move(r).value();
    return ok_status();
  };
  std::size_t pixels = static_cast<std::size_t>(width) * height;
  if (auto s = make(group_counts, blocks * 4ull, storage, MemoryUse::device); !s) return s;
  if (auto s = make(out_pos, rays * 8ull, storage, MemoryUse::device); !s) return s;
  if (auto s = make(out_step, rays * 4ull, storage, MemoryUse::device); !s) return s;
  if (auto s = make(cast_index, rays * 4ull, storage, MemoryUse::device); !s) return s;
  if (auto s = make(count, 16, storage | VK_BUFFER_USAGE_INDIRECT_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                    MemoryUse::device); !s) return s;
  if (auto s = make(colours, rays * 4ull, storage, MemoryUse::device); !s) return s;
  // The coarse grid of the far periphery, sized for the finest step (4 x 4 pixels per point). Its
  // ring and sums follow the full-resolution ones in the same buffers.
  coarse_w = grid_size(kFinestCoarseStep)[0];
  coarse_h = grid_size(kFinestCoarseStep)[1];
  const std::size_t coarse_points = static_cast<std::size_t>(coarse_w) * coarse_h;
  coarse_from_deg = coarse_eccentricity(mask);
  const std::size_t tiles = static_cast<std::size_t>((width + 7) / 8) * static_cast<std::size_t>((height + 7) / 8);
  const VkBufferUsageFlags history_usage =
      storage | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
  if (auto s = make(ring, (pixels + coarse_points) * 4ull * kTemporalFrames, history_usage, MemoryUse::device); !s)
    return s;
  if (auto s = make(sums, (pixels + coarse_points) * 8ull, history_usage, MemoryUse::device); !s) return s;
  if (auto s = make(tile_history, tiles * 2 * 8ull, history_usage, MemoryUse::device);
      !s)
    return s;
  if (auto s = make(block_colours, static_cast<std::size_t>(width / 8 + 1) * static_cast<std::size_t>(height / 8 + 1) * 8ull,
                    storage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::device);
      !s)
    return s;
  if (auto s = make(exact_rows, static_cast<std::size_t>((height + 7) / 8) * 8ull,
                    VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::device);
      !s)
    return s;
  if (auto s = make(full_colours, rays * 4ull,
                    storage | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                    MemoryUse::device); !s)
    return s;
  if (auto s = make(image_readback, pixels * 4ull, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback); !s) return s;
  if (auto s = make(count_readback, 16, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback); !s) return s;

  Image::Desc d;
  d.type = VK_IMAGE_TYPE_2D;
  d.format = VK_FORMAT_R8G8B8A8_UNORM;
  d.extent = {static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height), 1};
  d.usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT |
            VK_IMAGE_USAGE_SAMPLED_BIT;
  auto img = Image::create(*ctx, d);
  if (!img) return img.error().wrap("foveated: output image");
  out = std::move(img).value();
  d.extent = {static_cast<std::uint32_t>(coarse_w), static_cast<std::uint32_t>(coarse_h), 1};
  d.usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
  auto cimg = Image::create(*ctx, d);
  if (!cimg) return cimg.error().wrap("foveated: coarse periphery image");
  coarse = std::move(cimg).value();
  VkImage raw = out.get(), raw_coarse = coarse.get();
  VkBuffer history_buffer = tile_history.get(), ring_buffer = ring.get(), sums_buffer = sums.get();
  if (auto s = ctx->submit_and_wait([&](VkCommandBuffer c) {
        // The history written once here, so that its memory is resident before the first frame:
        // lavapipe's device memory is host memory that the kernel maps on first touch, and the
        // exact region writes a ring slot and the sums where it has never been before at every
        // frame of a new gaze (at 2048^2 a page fault per 1024 pixels of ring and 512 of sums,
        // half the fused pass's time; docs/FOVEATED.md, session 11). The values do not matter:
        // a pixel's history is read only after it was written (the tile entries say how much).
        vkCmdFillBuffer(c, ring_buffer, 0, VK_WHOLE_SIZE, 0u);
        vkCmdFillBuffer(c, sums_buffer, 0, VK_WHOLE_SIZE, 0u);
        transition_image(c, raw, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                         VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
        transition_image(c, raw_coarse, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                         VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
        vkCmdFillBuffer(c, history_buffer, 0, VK_WHOLE_SIZE, 0u);  // frame serial 0: no history
      });
      !s) {
    return s;
  }
  if (auto s = create_pipelines(); !s) return s;
  VkFormatProperties fp{};
  vkGetPhysicalDeviceFormatProperties(ctx->physical_device(), VK_FORMAT_R8G8B8A8_UNORM, &fp);
  const VkFormatFeatureFlags need = VK_FORMAT_FEATURE_STORAGE_IMAGE_BIT;  // upsample.comp loads the grid
  coarse_supported = (fp.optimalTilingFeatures & need) == need;

  VkDevice dev = ctx->device();
  VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence f = VK_NULL_HANDLE;
  VkResult r = vkCreateFence(dev, &fi, nullptr, &f);
  if (r != VK_SUCCESS) return vk_error("foveated: vkCreateFence", r);
  fence = UniqueFence(dev, f);
  VkCommandBufferAllocateInfo ca{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ca.commandPool = ctx->command_pool();
  ca.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ca.commandBufferCount = 1;
  r = vkAllocateCommandBuffers(dev, &ca, &cmd);
  if (r != VK_SUCCESS) return vk_error("foveated: vkAllocateCommandBuffers", r);
  return ok_status();
}

Status FoveatedRenderer::Impl::create_pipelines() {
  VkDevice dev = ctx->device();
  // Every binding number below kBindings but kUnused (Vulkan allows gaps in a set's numbers).
  std::vector<std::uint32_t> used;
  for (std::uint32_t i = 0; i < kBindings; ++i)
    if (i != kUnused) used.push_back(i);
  const auto nused = static_cast<std::uint32_t>(used.size());
  std::vector<VkDescriptorSetLayoutBinding> b(nused);
  for (std::uint32_t k = 0; k < nused; ++k) {
    b[k].binding = used[k];
    b[k].descriptorType = descriptor_type(used[k]);
    b[k].descriptorCount = 1;
    b[k].stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
  }
  VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  li.bindingCount = nused;
  li.pBindings = b.data();
  VkDescriptorSetLayout sl = VK_NULL_HANDLE;
  VkResult r = vkCreateDescriptorSetLayout(dev, &li, nullptr, &sl);
  if (r != VK_SUCCESS) return vk_error("foveated: vkCreateDescriptorSetLayout", r);
  set_layout = UniqueDescriptorSetLayout(dev, sl);

  VkDescriptorPoolSize sizes[] = {{VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 0},
                                  {VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 0},
                                  {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, 0}};
  for (std::uint32_t i : used)
    for (auto& size : sizes)
      if (size.type == descriptor_type(i)) ++size.descriptorCount;
  VkDescriptorPoolCreateInfo pi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  pi.maxSets = 1;
  pi.poolSizeCount = static_cast<std::uint32_t>(std::size(sizes));
  pi.pPoolSizes = sizes;
  VkDescriptorPool p = VK_NULL_HANDLE;
  r = vkCreateDescriptorPool(dev, &pi, nullptr, &p);
  if (r != VK_SUCCESS) return vk_error("foveated: vkCreateDescriptorPool", r);
  pool = UniqueDescriptorPool(dev, p);
  VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  ai.descriptorPool = p;
  ai.descriptorSetCount = 1;
  ai.pSetLayouts = &sl;
  r = vkAllocateDescriptorSets(dev, &ai, &set);
  if (r != VK_SUCCESS) return vk_error("foveated: vkAllocateDescriptorSets", r);

  const Buffer* bufs[kBindings] = {&mask_pos, &group_counts, &out_pos, &out_step, &cast_index, &count,
                                   &step_table, &neighbours, &colours, nullptr, &ring, &sums, nullptr, &full_colours,
                                   &full_colours, &neighbours_far, nullptr, &tile_history, &exact_rows,
                                   &ring, &sums, &tile_history, &block_colours};
  auto make_view = [&](const Buffer& buf, VkFormat format, UniqueBufferView& view) -> Status {
    VkBufferViewCreateInfo vi{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
    vi.buffer = buf.get();
    vi.format = format;
    vi.range = VK_WHOLE_SIZE;
    VkBufferView v = VK_NULL_HANDLE;
    VkResult rv = vkCreateBufferView(dev, &vi, nullptr, &v);
    if (rv != VK_SUCCESS) return vk_error("foveated: vkCreateBufferView", rv);
    view = UniqueBufferView(dev, v);
    return ok_status();
  };
  if (auto s = make_view(neighbours, VK_FORMAT_R32G32B32A32_UINT, neighbour_view); !s) return s;
  if (auto s = make_view(neighbours_far, VK_FORMAT_R32G32B32A32_UINT, neighbour_far_view); !s) return s;
  if (auto s = make_view(full_colours, VK_FORMAT_R32_UINT, full_colour_view); !s) return s;
  if (auto s = make_view(exact_rows, VK_FORMAT_R32G32_SINT, exact_rows_view); !s) return s;
  VkPhysicalDeviceProperties props{};
  vkGetPhysicalDeviceProperties(ctx->physical_device(), &props);
  const VkDeviceSize ring_texels = ring.size() / 4;
  if (ring_texels > props.limits.maxTexelBufferElements)
    return Error{"foveated: the temporal ring of a " + std::to_string(width) + "x" + std::to_string(height) +
                 " screen has " + std::to_string(ring_texels) + " texels, more than the device's maxTexelBufferElements (" +
                 std::to_string(props.limits.maxTexelBufferElements) + ")"};
  if (auto s = make_view(ring, VK_FORMAT_R32_UINT, ring_view); !s) return s;
  if (auto s = make_view(sums, VK_FORMAT_R32G32_UINT, sums_view); !s) return s;
  if (auto s = make_view(tile_history, VK_FORMAT_R32G32_UINT, tile_history_view); !s) return s;
  std::vector<VkBufferView> texel_views(kBindings, VK_NULL_HANDLE);
  texel_views[kNeighbours] = neighbour_view.get();
  texel_views[kNeighboursFar] = neighbour_far_view.get();
  texel_views[kFullColourTexels] = full_colour_view.get();
  texel_views[kExactRows] = exact_rows_view.get();
  texel_views[kRingTexels] = ring_view.get();
  texel_views[kSumsTexels] = sums_view.get();
  texel_views[kTileHistoryTexels] = tile_history_view.get();
  std::vector<VkDescriptorBufferInfo> infos(kBindings);
  VkDescriptorImageInfo image_info{VK_NULL_HANDLE, out.view(), VK_IMAGE_LAYOUT_GENERAL};
  VkDescriptorImageInfo coarse_info{VK_NULL_HANDLE, coarse.view(), VK_IMAGE_LAYOUT_GENERAL};
  std::vector<VkWriteDescriptorSet> writes(nused, VkWriteDescriptorSet{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET});
  for (std::uint32_t k = 0; k < nused; ++k) {
    const std::uint32_t i = used[k];
    auto& w = writes[k];
    w.dstSet = set;
    w.dstBinding = i;
    w.descriptorCount = 1;
    w.descriptorType = b[k].descriptorType;
    if (i == kImage) {
      w.pImageInfo = &image_info;
    } else if (i == kCoarseImage) {
      w.pImageInfo = &coarse_info;
    } else if (texel_views[i] != VK_NULL_HANDLE) {
      w.pTexelBufferView = &texel_views[i];
    } else {
      infos[i] = {bufs[i]->get(), 0, VK_WHOLE_SIZE};
      w.pBufferInfo = &infos[i];
    }
  }
  vkUpdateDescriptorSets(dev, nused, writes.data(), 0, nullptr);

  VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(FoveatedPush)};
  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &sl;
  pli.pushConstantRangeCount = 1;
  pli.pPushConstantRanges = &range;
  VkPipelineLayout pl = VK_NULL_HANDLE;
  r = vkCreatePipelineLayout(dev, &pli, nullptr, &pl);
  if (r != VK_SUCCESS) return vk_error("foveated: vkCreatePipelineLayout", r);
  layout = UniquePipelineLayout(dev, pl);

  auto pipeline = [&](std::span<const std::uint32_t> spv, const char* name, UniquePipeline& outp,
                      std::uint32_t constant = 1) -> Status {
    auto module = create_shader_module(*ctx, spv);
    if (!module) return module.error();
    VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
    ci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
    ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
    ci.stage.module = module->get();
    ci.stage.pName = "main";
    // fov_reconstruct.glsl's kFarWords (a 32-bit bool) or upsample.comp's kBlockStep (an int),
    // constant_id 0.
    const std::uint32_t value = constant;
    const VkSpecializationMapEntry entry{0, 0, sizeof(std::uint32_t)};
    const VkSpecializationInfo spec{1, &entry, sizeof(value), &value};
    ci.stage.pSpecializationInfo = &spec;
    ci.layout = pl;
    VkPipeline pipe = VK_NULL_HANDLE;
    VkResult rr = vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &ci, nullptr, &pipe);
    if (rr != VK_SUCCESS) return vk_error(std::string("foveated: vkCreateComputePipelines (") + name + ")", rr);
    outp = UniquePipeline(dev, pipe);
    return ok_status();
  };
  if (auto s = pipeline({compact_count_spv, std::size(compact_count_spv)}, "compact_count", p_count); !s) return s;
  if (auto s = pipeline({compact_spv, std::size(compact_spv)}, "compact", p_compact); !s) return s;
  if (auto s = pipeline({coarse_spv, std::size(coarse_spv)}, "coarse", p_coarse); !s) return s;
  if (auto s = pipeline({reconstruct_spv, std::size(reconstruct_spv)}, "reconstruct", p_reconstruct); !s) return s;
  if (auto s = pipeline({temporal_spv, std::size(temporal_spv)}, "temporal", p_temporal); !s) return s;
  // upsample.comp's kBlockStep (constant_id 0): step x step pixels per invocation when the grid is
  // exactly one point per step x step pixels, else (0) one pixel per invocation
  // (record_reconstruction dispatches to match).
  if (auto s = pipeline({upsample_spv, std::size(upsample_spv)}, "upsample", p_upsample, 0); !s) return s;
  if (auto s = pipeline({upsample_spv, std::size(upsample_spv)}, "upsample", p_upsample4, 4); !s) return s;
  if (auto s = pipeline({upsample_spv, std::size(upsample_spv)}, "upsample", p_upsample8, 8); !s) return s;
  if (auto s = pipeline({reconstruct_spv, std::size(reconstruct_spv)}, "reconstruct", p_reconstruct_near, 0); !s)
    return s;
  if (auto s = pipeline({temporal_spv, std::size(temporal_spv)}, "temporal", p_temporal_near, 0); !s) return s;

  timestamps_ok = ctx->timestamp_valid_bits() > 0;
  if (timestamps_ok) {
    VkQueryPoolCreateInfo qi{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
    qi.queryCount = kQueries;
    VkQueryPool q = VK_NULL_HANDLE;
    r = vkCreateQueryPool(dev, &qi, nullptr, &q);
    if (r != VK_SUCCESS) return vk_error("foveated: vkCreateQueryPool", r);
    queries = UniqueQueryPool(dev, q);
  }
  return ok_status();
}

FoveatedPush FoveatedRenderer::Impl::push(const GazeInput& g, std::uint32_t flags) const {
  (void)g;
  FoveatedPush p{};
  p.screen[0] = width;
  p.screen[1] = height;
  p.screen[2] = last_gaze[0];
  p.screen[3] = last_gaze[1];
  p.mask[0] = mask_width;
  p.mask[1] = mask_height;
  p.mask[2] = static_cast<std::int32_t>(rays);
  p.mask[3] = used_slots;
  p.bits[0] = static_cast<std::uint32_t>(index_bits);
  p.bits[1] = flags;
  p.bits[2] = static_cast<std::uint32_t>(history);
  p.bits[3] = static_cast<std::uint32_t>(ring_slot);
  p.geom[0] = static_cast<float>(view.origin_x_px - 0.5 * view.display.width_px);
  p.geom[1] = static_cast<float>(view.origin_y_px - 0.5 * view.display.height_px);
  p.geom[2] = static_cast<float>(view.display.pitch_x_m());
  p.geom[3] = static_cast<float>(view.display.pitch_y_m());
  p.geom2[0] = static_cast<float>(view.display.distance_m);
  p.geom2[1] = static_cast<float>(acuity.fovea_radius_deg);
  p.geom2[2] = table_per_deg;
  p.geom2[3] = static_cast<float>(kStepTableSize);
  p.box[2] = coarse_w;
  p.box[3] = coarse_h;
  p.frame[0] = frame;
  p.frame[1] = static_cast<std::uint32_t>(kFinestCoarseStep);
  return p;
}

FoveatedRenderer::FoveatedRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FoveatedRenderer::FoveatedRenderer(FoveatedRenderer&&) noexcept = default;
FoveatedRenderer& FoveatedRenderer::operator=(FoveatedRenderer&&) noexcept = default;
FoveatedRenderer::~FoveatedRenderer() = default;

Result<FoveatedRenderer> FoveatedRenderer::create(const VulkanContext& ctx, Renderer& renderer,
                                                  const stippling::SamplingMask& mask, int reconstruction_slots) {
  auto impl = std::make_unique<Impl>();
  impl->ctx = &ctx;
  impl->renderer = &renderer;
  if (auto s = impl->create(mask, reconstruction_slots); !s) return s.error();
  return FoveatedRenderer(std::move(impl));
}

int FoveatedRenderer::width() const { return impl_->width; }
int FoveatedRenderer::height() const { return impl_->height; }
std::size_t FoveatedRenderer::mask_rays() const { return impl_->rays; }
int FoveatedRenderer::reconstruction_slots() const { return impl_->used_slots; }
const Image& FoveatedRenderer::output_image() const { return impl_->out; }
void FoveatedRenderer::reset_history() { impl_->history = 0; }
double FoveatedRenderer::coarse_from_deg() const { return impl_->coarse_from_deg; }
std::array<int, 4> FoveatedRenderer::exact_region(double x_px, double y_px) const {
  stippling::SamplingMask geometry;
  geometry.screen_width = impl_->width;
  geometry.screen_height = impl_->height;
  auto g = mask_gaze(geometry, x_px, y_px);
  return impl_->exact_box(g[0], g[1]);
}
std::vector<std::array<int, 2>> FoveatedRenderer::exact_rows(double x_px, double y_px) const {
  stippling::SamplingMask geometry;
  geometry.screen_width = impl_->width;
  geometry.screen_height = impl_->height;
  auto g = mask_gaze(geometry, x_px, y_px);
  auto rows = impl_->exact_rows_for(g[0], g[1], impl_->exact_box(g[0], g[1]));
  return {rows.begin(), rows.end()};
}

std::array<int, 2> mask_gaze(const stippling::SamplingMask& mask, double x, double y) {
  auto clampi = [](double v, int hi) {
    if (!std::isfinite(v)) return hi / 2;
    return static_cast<int>(std::clamp(std::lround(v), 0L, static_cast<long>(hi)));
  };
  return {clampi(x, mask.screen_width), clampi(y, mask.screen_height)};
}

FoveatedRenderer::Impl::FramePlan FoveatedRenderer::Impl::plan_frame(bool restart, const FoveatedOptions& options) {
  Impl& m = *this;
  FramePlan plan;
  bool temporal = options.temporal && !options.sparse_only;
  if (restart || !temporal) {
    m.history = 0;
    m.coarse_history = 0;
  }

  // The exact region around the gaze; beyond it the coarse grid (unless it would cover nothing).
  std::array<int, 4> box{0, 0, m.width, m.height};
  if (options.coarse_periphery && m.coarse_supported && !options.sparse_only) box = m.exact_box(m.last_gaze[0], m.last_gaze[1]);
  const bool coarse = box[0] > 0 || box[1] > 0 || box[2] < m.width || box[3] < m.height;
  // Its ring holds nothing usable: no grid last frame, or one of another step.
  if (!coarse || !m.last_coarse || options.coarse_step != m.coarse_step) m.coarse_history = 0;
  m.last_coarse = coarse;
  m.coarse_step = options.coarse_step;
  plan.step = options.coarse_step;
  plan.grid = m.grid_size(plan.step);
  plan.rows = m.exact_rows_for(m.last_gaze[0], m.last_gaze[1], box);

  std::uint32_t flags = (options.step_factors ? kFlagStepFactors : 0u) | (options.sparse_only ? kFlagSparse : 0u) |
                        (temporal ? kFlagTemporal : 0u);
  FoveatedPush pc = m.push(GazeInput{}, flags);
  for (int i = 0; i < 3; ++i) pc.background[i] = options.render.background[static_cast<std::size_t>(i)];
  pc.background[3] = 0.0f;
  pc.box[0] = box[0];
  pc.box[1] = box[1];
  pc.frame[2] = static_cast<std::uint32_t>(box[2]);
  pc.frame[3] = static_cast<std::uint32_t>(box[3]);
  pc.box[2] = plan.grid[0];
  pc.box[3] = plan.grid[1];
  pc.frame[1] = static_cast<std::uint32_t>(plan.step);
  FoveatedPush pc_coarse = pc;
  pc_coarse.bits[2] = static_cast<std::uint32_t>(m.coarse_history);
  m.last_timed = m.timestamps_ok && options.timestamps;
  plan.pc = pc;
  plan.pc_coarse = pc_coarse;
  plan.box = box;
  plan.coarse = coarse;
  plan.temporal = temporal;
  return plan;
}

void FoveatedRenderer::Impl::record_begin(VkCommandBuffer c, const FramePlan& plan) {
  Impl& m = *this;
  VkQueryPool q = m.queries.get();
  // Earlier readers of our buffers and images (the previous frame's passes, blits, copies).
  VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  before.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
  before.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                         VK_ACCESS_TRANSFER_WRITE_BIT;
  vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &before, 0,
                       nullptr, 0, nullptr);
  if (m.last_timed) {
    vkCmdResetQueryPool(c, q, 0, kQueries);
    vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, q, kQStart);
  }
  VkPipelineLayout pl = m.layout.get();
  vkCmdBindDescriptorSets(c, VK_PIPELINE_BIND_POINT_COMPUTE, pl, 0, 1, &m.set, 0, nullptr);
  vkCmdPushConstants(c, pl, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(plan.pc), &plan.pc);
}

Status FoveatedRenderer::Impl::record_cast(VkCommandBuffer c, const Camera& camera, const FramePlan& plan,
                                           const FoveatedOptions& options, bool mask_order) {
  Impl& m = *this;
  (void)plan;
  VkQueryPool q = m.queries.get();
  const double mid_from = mid_termination_from(options);
  if (options.step_start_deg != m.table_start_deg || options.step_periphery_start_deg != m.table_periphery_deg ||
      mid_from != m.table_mid_from_deg) {
    // 4 KiB, within vkCmdUpdateBuffer's 64 KiB; the previous frame's compaction read it.
    m.table_start_deg = options.step_start_deg;
    m.table_periphery_deg = options.step_periphery_start_deg;
    m.table_mid_from_deg = mid_from;
    std::vector<float> table = m.step_table_for(m.table_start_deg, m.table_periphery_deg, m.table_mid_from_deg);
    vkCmdUpdateBuffer(c, m.step_table.get(), 0, table.size() * sizeof(float), table.data());
    VkMemoryBarrier tb{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    tb.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    tb.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
    vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &tb, 0, nullptr,
                         0, nullptr);
  }

  // 1. Compaction.
  std::uint32_t blocks = (m.rays + kScanBlock - 1) / kScanBlock;
  std::uint32_t groups = (blocks + 63) / 64;  // 64 invocations per group, one block each
  vkCmdBindPipeline(c, VK_PIPELINE_BIND_POINT_COMPUTE, m.p_count.get());
  vkCmdDispatch(c, groups, 1, 1);
  compute_barrier(c, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
  vkCmdBindPipeline(c, VK_PIPELINE_BIND_POINT_COMPUTE, m.p_compact.get());
  vkCmdDispatch(c, groups, 1, 1);
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQCompact);
  compute_barrier(c, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_INDIRECT_COMMAND_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT,
                  VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT);

  // 2. Raycast of the compacted list (indirect).
  GpuRays gr;
  gr.positions = m.out_pos.get();
  gr.step_factors = options.step_factors ? m.out_step.get() : VK_NULL_HANDLE;
  gr.colours = mask_order ? m.full_colours.get() : m.colours.get();
  gr.colour_index = mask_order ? m.cast_index.get() : VK_NULL_HANDLE;
  gr.count = m.rays;
  gr.count_buffer = m.count.get();
  RenderOptions ro = options.render;
  ro.readback = false;
  ro.timestamps = options.timestamps;
  ro.coarse_termination_alpha = options.coarse_termination_alpha;
  ro.mid_termination_alpha = options.mid_termination_alpha;
  if (auto s = m.renderer->record_rays(c, camera, m.width, m.height, gr, ro); !s) return s;
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQRaycast);
  return ok_status();
}

Status FoveatedRenderer::record(VkCommandBuffer c, const Camera& camera, const GazeInput& gaze,
                                const FoveatedOptions& options) {
  Impl& m = *impl_;
  if (!m.renderer) return Error{"foveated: a reconstruction-only renderer cannot cast rays"};
  if (!valid_coarse_step(options.coarse_step))
    return Error{"foveated: coarse_step " + std::to_string(options.coarse_step) + " (must be 4 or 8)"};
  stippling::SamplingMask geometry;
  geometry.screen_width = m.width;
  geometry.screen_height = m.height;
  m.last_gaze = mask_gaze(geometry, gaze.x_px, gaze.y_px);
  ++m.frame;

  // Temporal history: restart on a camera or transfer-function change, a saccade, or when off.
  auto tf = m.renderer->transfer_function().table();
  bool changed = !m.last_camera || !same_camera(*m.last_camera, camera) || tf != m.last_tf;
  m.last_camera = camera;
  m.last_tf = std::move(tf);
  const Impl::FramePlan plan = m.plan_frame(changed || gaze.saccade, options);

  m.record_begin(c, plan);
  // The colours land in mask order (compaction marks the rays not cast, the raycaster writes
  // the others): no scatter pass (it cost about 1.1 ms per 1024^2 frame on lavapipe).
  if (auto s = m.record_cast(c, camera, plan, options, true); !s) return s;
  compute_barrier(c, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);

  // 3. Reconstruction (the renderer bound its own pipeline and set: bind ours again): the coarse
  // grid of the far periphery (with its own history), upsampled onto the pixels outside the
  // exact region; then every pixel of the exact region from its natural neighbours (and its
  // temporal mean).
  VkPipelineLayout pl = m.layout.get();
  vkCmdBindDescriptorSets(c, VK_PIPELINE_BIND_POINT_COMPUTE, pl, 0, 1, &m.set, 0, nullptr);
  vkCmdPushConstants(c, pl, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(plan.pc_coarse), &plan.pc_coarse);
  m.record_reconstruction(c, plan, options);
  return ok_status();
}

void FoveatedRenderer::Impl::dispatch_rect(VkCommandBuffer c, FoveatedPush pc, VkPipeline pipe,
                                           const std::array<int, 4>& rect) const {
  const auto [x0, y0, x1, y1] = rect;
  if (x1 <= x0 || y1 <= y0) return;
  vkCmdBindPipeline(c, VK_PIPELINE_BIND_POINT_COMPUTE, pipe);
  pc.box[0] = x0;
  pc.box[1] = y0;
  vkCmdPushConstants(c, layout.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(pc), &pc);
  vkCmdDispatch(c, static_cast<std::uint32_t>(x1 - x0 + 7) / 8, static_cast<std::uint32_t>(y1 - y0 + 7) / 8, 1);
}

void FoveatedRenderer::Impl::dispatch_split(VkCommandBuffer c, FoveatedPush pc, const std::array<int, 4>& rect,
                                            const std::array<int, 4>& interior, VkPipeline full, VkPipeline near) const {
  auto run = [&](VkPipeline pipe, int x0, int y0, int x1, int y1) { dispatch_rect(c, pc, pipe, {x0, y0, x1, y1}); };
  const int ix0 = std::max(rect[0], interior[0]), iy0 = std::max(rect[1], interior[1]);
  const int ix1 = std::min(rect[2], interior[2]), iy1 = std::min(rect[3], interior[3]);
  if (ix1 <= ix0 || iy1 <= iy0) {
    run(full, rect[0], rect[1], rect[2], rect[3]);
    return;
  }
  run(full, rect[0], rect[1], rect[2], iy0);  // top
  run(full, rect[0], iy1, rect[2], rect[3]);  // bottom
  run(full, rect[0], iy0, ix0, iy1);          // left
  run(full, ix1, iy0, rect[2], iy1);          // right
  run(near, ix0, iy0, ix1, iy1);
}

void FoveatedRenderer::Impl::record_reconstruction(VkCommandBuffer c, const FramePlan& plan,
                                                   const FoveatedOptions& options) {
  Impl& m = *this;
  VkQueryPool q = m.queries.get();
  VkPipelineLayout pl = m.layout.get();
  const auto& box = plan.box;
  const bool coarse = plan.coarse;
  const bool temporal = plan.temporal;
  // The exact region's rows for upsample, reconstruct and temporal (read after the coarse pass).
  vkCmdUpdateBuffer(c, m.exact_rows.get(), 0, plan.rows.size() * sizeof(plan.rows[0]), plan.rows.data());
  VkMemoryBarrier rows_written{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  rows_written.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
  rows_written.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
  vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &rows_written, 0,
                       nullptr, 0, nullptr);
  // Away from the screen's edges the passes run without the far-word fallback (edge_margin).
  auto down8 = [](int v) { return v / 8 * 8; };
  auto up8 = [](int v) { return (v + 7) / 8 * 8; };
  const int margin = std::min(m.edge_margin, std::max(m.width, m.height));
  const std::array<int, 4> interior{up8(margin), up8(margin), down8(m.width - margin), down8(m.height - margin)};
  if (coarse) {
    // The whole grid in one dispatch of the pipeline with the far-word fallback, whose loop skips
    // the far words in the SIMD rows that do not need them: on lavapipe each dispatch has a fixed
    // cost (about 35 us: the thread pool woken and joined) and a strip of few work groups leaves a
    // thread idle, so the edge strips' four extra dispatches cost the grid more than the fallback's
    // test does (docs/FOVEATED.md, session 10). The exact region's passes keep the split: there the
    // test costs more than the strips, which are rare (gazes near an edge).
    m.dispatch_rect(c, plan.pc_coarse, m.p_coarse.get(), {0, 0, plan.grid[0], plan.grid[1]});
  }
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQCoarse);
  vkCmdPushConstants(c, pl, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(plan.pc), &plan.pc);
  // The 8-pixel upsample skips the blocks that kept their one colour since the last frame; a frame
  // that writes the image otherwise (no coarse grid, the 4-pixel or per-pixel path) forgets them.
  const bool kept_blocks = coarse && plan.step == 8 && m.upsample_blocks(8);
  if (kept_blocks && !m.block_colours_valid) {
    vkCmdFillBuffer(c, m.block_colours.get(), 0, VK_WHOLE_SIZE, 0u);
    VkMemoryBarrier cleared{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    cleared.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    cleared.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &cleared, 0,
                         nullptr, 0, nullptr);
  }
  m.block_colours_valid = kept_blocks;
  if (coarse) {
    // The grid spread over the pixels outside the exact region (upsample.comp: step x step pixels
    // per invocation between two grid rows and columns, so one more block than grid points).
    compute_barrier(c, VK_ACCESS_SHADER_READ_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
    vkCmdBindPipeline(c, VK_PIPELINE_BIND_POINT_COMPUTE, m.upsample_pipeline(plan.step));
    const bool blocks = m.upsample_blocks(plan.step);
    const auto ux = static_cast<std::uint32_t>(blocks ? plan.grid[0] + 1 : m.width);
    const auto uy = static_cast<std::uint32_t>(blocks ? plan.grid[1] + 1 : m.height);
    vkCmdDispatch(c, (ux + 7) / 8, (uy + 7) / 8, 1);
    // The blocks along the exact region's border write its pixels too (upsample.comp skips the
    // per-pixel region test); the exact region's pass below overwrites them, after this barrier.
    compute_barrier(c, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT);
  }
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQUpsample);
  // 4. The exact region: reconstruction, or with temporal smoothing reconstruction and the mean
  // over the history in one pass (temporal.comp; timed as the temporal pass).
  if (!temporal) m.dispatch_split(c, plan.pc, box, interior, m.p_reconstruct.get(), m.p_reconstruct_near.get());
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQRecon);
  m.last_temporal = temporal;
  if (temporal) {
    m.dispatch_split(c, plan.pc, box, interior, m.p_temporal.get(), m.p_temporal_near.get());
    m.last_averaged = std::min(m.history + 1, kTemporalFrames);
    m.ring_slot = (m.ring_slot + 1) % kTemporalFrames;
    m.history = std::min(m.history + 1, kTemporalFrames);
    m.coarse_history = coarse ? std::min(m.coarse_history + 1, kTemporalFrames) : 0;
  } else {
    m.last_averaged = 1;
  }
  m.last_exact_pixels = 0;
  for (std::size_t tile_row = 0; tile_row < plan.rows.size(); ++tile_row) {
    const auto pixel_rows = static_cast<std::size_t>(std::min<int>(8, m.height - static_cast<int>(tile_row) * 8));
    m.last_exact_pixels += static_cast<std::size_t>(plan.rows[tile_row][1] - plan.rows[tile_row][0]) * pixel_rows;
  }
  if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQTemporal);
  compute_barrier(c, VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT,
                  VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT);

  m.last_readback = options.readback;
  m.last_count = options.count_rays || options.readback || options.render.count_samples;
  m.last_samples = options.render.count_samples;
  if (m.last_readback) {
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {static_cast<std::uint32_t>(m.width), static_cast<std::uint32_t>(m.height), 1};
    vkCmdCopyImageToBuffer(c, m.out.get(), VK_IMAGE_LAYOUT_GENERAL, m.image_readback.get(), 1, &region);
  }
  if (m.last_count) {
    VkBufferCopy bc{0, 0, 16};
    vkCmdCopyBuffer(c, m.count.get(), m.count_readback.get(), 1, &bc);
  }
  if (m.last_readback || m.last_count) {
    VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    host.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
    host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0,
                         nullptr);
  }
}

FoveatedStats FoveatedRenderer::read_stats() const {
  const Impl& m = *impl_;
  FoveatedStats s;
  s.frames_averaged = m.last_averaged;
  s.exact_pixels = m.last_exact_pixels;
  s.gaze_x = m.last_gaze[0];
  s.gaze_y = m.last_gaze[1];
  if (m.last_count) {
    m.count_readback.invalidate();
    std::uint32_t words[4];
    std::memcpy(words, m.count_readback.mapped(), sizeof(words));
    s.rays_cast = words[3];
  }
  if (m.last_samples) s.samples_per_ray = mean_samples(m.renderer->sample_counts(s.rays_cast));
  if (!m.last_timed) return s;
  std::uint64_t ts[kQueries] = {};
  VkResult r = vkGetQueryPoolResults(m.ctx->device(), m.queries.get(), 0, kQueries, sizeof(ts), ts, sizeof(std::uint64_t),
                                     VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT);
  if (r != VK_SUCCESS) return s;
  std::uint32_t bits = m.ctx->timestamp_valid_bits();
  std::uint64_t mask = bits >= 64 ? ~0ull : ((1ull << bits) - 1ull);
  double period = m.ctx->timestamp_period_ns() * 1e-6;
  auto ms = [&](Query a, Query b) { return static_cast<double>((ts[b] - ts[a]) & mask) * period; };
  s.compact_gpu_ms = ms(kQStart, kQCompact);
  s.raycast_gpu_ms = ms(kQCompact, kQRaycast);
  s.reconstruct_gpu_ms = ms(kQRaycast, kQCoarse) + ms(kQUpsample, kQRecon);
  s.upsample_gpu_ms = ms(kQCoarse, kQUpsample);
  s.temporal_gpu_ms = m.last_temporal ? ms(kQRecon, kQTemporal) : 0.0;
  s.frame_gpu_ms = ms(kQStart, kQTemporal);
  return s;
}

Result<FoveatedFrame> FoveatedRenderer::render(const Camera& camera, const GazeInput& gaze, const FoveatedOptions& options) {
  Impl& m = *impl_;
  VkDevice dev = m.ctx->device();
  vkResetCommandBuffer(m.cmd, 0);
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(m.cmd, &bi);
  if (auto s = record(m.cmd, camera, gaze, options); !s) {
    vkEndCommandBuffer(m.cmd);
    return s.error();
  }
  VkResult r = vkEndCommandBuffer(m.cmd);
  if (r != VK_SUCCESS) return vk_error("foveated: vkEndCommandBuffer", r);
  VkFence f = m.fence.get();
  vkResetFences(dev, 1, &f);
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &m.cmd;
  auto t0 = std::chrono::steady_clock::now();
  r = vkQueueSubmit(m.ctx->queue(), 1, &si, f);
  if (r != VK_SUCCESS) return vk_error("foveated: vkQueueSubmit", r);
  r = vkWaitForFences(dev, 1, &f, VK_TRUE, UINT64_MAX);
  if (r != VK_SUCCESS) return vk_error("foveated: vkWaitForFences", r);
  double cpu = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  FoveatedFrame frame;
  frame.stats = read_stats();
  frame.stats.cpu_ms = cpu;
  if (m.last_readback) {
    m.image_readback.invalidate();
    frame.image = ImageRGBA8(m.width, m.height);
    std::memcpy(frame.image.pixels.data(), m.image_readback.mapped(), frame.image.pixels.size());
  }
  return frame;
}

Status FoveatedRenderer::Impl::submit_and_wait(const std::function<Status(VkCommandBuffer)>& record_fn, double* cpu_ms) {
  VkDevice dev = ctx->device();
  vkResetCommandBuffer(cmd, 0);
  VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cmd, &bi);
  if (auto s = record_fn(cmd); !s) {
    vkEndCommandBuffer(cmd);
    return s;
  }
  VkResult r = vkEndCommandBuffer(cmd);
  if (r != VK_SUCCESS) return vk_error("foveated: vkEndCommandBuffer", r);
  VkFence f = fence.get();
  vkResetFences(dev, 1, &f);
  VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  si.commandBufferCount = 1;
  si.pCommandBuffers = &cmd;
  auto t0 = std::chrono::steady_clock::now();
  r = vkQueueSubmit(ctx->queue(), 1, &si, f);
  if (r != VK_SUCCESS) return vk_error("foveated: vkQueueSubmit", r);
  r = vkWaitForFences(dev, 1, &f, VK_TRUE, UINT64_MAX);
  if (r != VK_SUCCESS) return vk_error("foveated: vkWaitForFences", r);
  if (cpu_ms) *cpu_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return ok_status();
}

Result<FoveatedRenderer> FoveatedRenderer::create_reconstructor(const VulkanContext& ctx,
                                                               const stippling::SamplingMask& mask,
                                                               int reconstruction_slots) {
  auto impl = std::make_unique<Impl>();
  impl->ctx = &ctx;
  impl->renderer = nullptr;
  if (auto s = impl->create(mask, reconstruction_slots); !s) return s.error();
  return FoveatedRenderer(std::move(impl));
}

Result<CastSamples> FoveatedRenderer::cast_samples(const Camera& camera, const GazeInput& gaze,
                                                   const FoveatedOptions& options) {
  Impl& m = *impl_;
  if (!m.renderer) return Error{"foveated: a reconstruction-only renderer cannot cast rays"};
  if (!m.samples_readback.get()) {
    auto b = Buffer::create(*m.ctx, m.rays * 4ull, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback);
    if (!b) return b.error().wrap("foveated: samples readback buffer");
    m.samples_readback = std::move(b).value();
  }
  stippling::SamplingMask geometry;
  geometry.screen_width = m.width;
  geometry.screen_height = m.height;
  m.last_gaze = mask_gaze(geometry, gaze.x_px, gaze.y_px);
  ++m.frame;
  auto tf = m.renderer->transfer_function().table();
  const bool changed = !m.last_camera || !same_camera(*m.last_camera, camera) || tf != m.last_tf;
  m.last_camera = camera;
  m.last_tf = std::move(tf);
  const bool temporal = options.temporal && !options.sparse_only;
  CastSamples out;
  out.restart_history = changed || gaze.saccade || !temporal;
  out.gaze_x = m.last_gaze[0];
  out.gaze_y = m.last_gaze[1];
  // The plan's pushes and timestamps only: no reconstruction is recorded, so the history
  // counters this instance keeps mean nothing here.
  const Impl::FramePlan plan = m.plan_frame(out.restart_history, options);
  double cpu = 0;
  auto s = m.submit_and_wait(
      [&](VkCommandBuffer c) -> Status {
        m.record_begin(c, plan);
        // Cast order (the payload's order), not mask order: behaviour as before.
        if (auto st = m.record_cast(c, camera, plan, options, false); !st) return st;
        if (m.last_timed) {
          // No reconstruction passes: their timestamps close at the raycast's end, so the
          // frame's span (kQStart..kQTemporal) is compaction plus raycast. Unwritten, the
          // query results were never available and read_stats gave -1 for every pass.
          VkQueryPool q = m.queries.get();
          for (Query k : {kQCoarse, kQUpsample, kQRecon, kQTemporal})
            vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, k);
        }
        VkMemoryBarrier to_copy{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        to_copy.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
        to_copy.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
        vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &to_copy, 0,
                             nullptr, 0, nullptr);
        VkBufferCopy all{0, 0, m.rays * 4ull};
        vkCmdCopyBuffer(c, m.colours.get(), m.samples_readback.get(), 1, &all);
        VkBufferCopy bc{0, 0, 16};
        vkCmdCopyBuffer(c, m.count.get(), m.count_readback.get(), 1, &bc);
        VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        host.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
        vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0,
                             nullptr);
        m.last_readback = false;
        m.last_count = true;
        m.last_samples = options.render.count_samples;
        m.last_temporal = false;
        return ok_status();
      },
      &cpu);
  if (!s) return s.error();
  m.count_readback.invalidate();
  std::uint32_t words[4];
  std::memcpy(words, m.count_readback.mapped(), sizeof(words));
  const std::uint32_t n = std::min(words[3], m.rays);
  m.samples_readback.invalidate();
  out.colours.resize(n);
  std::memcpy(out.colours.data(), m.samples_readback.mapped(), n * 4ull);
  out.stats = read_stats();
  out.stats.cpu_ms = cpu;
  out.stats.reconstruct_gpu_ms = 0;
  out.stats.upsample_gpu_ms = 0;
  out.stats.temporal_gpu_ms = 0;
  return out;
}

Result<FoveatedFrame> FoveatedRenderer::reconstruct_samples(const ReceivedSamples& in, const FoveatedOptions& options) {
  Impl& m = *impl_;
  if (!valid_coarse_step(options.coarse_step))
    return Error{"foveated: coarse_step " + std::to_string(options.coarse_step) + " (must be 4 or 8)"};
  if (in.mask_colours.size() != m.rays)
    return Error{"foveated: " + std::to_string(in.mask_colours.size()) + " received colours for a mask of " +
                 std::to_string(m.rays) + " rays"};
  if (!m.samples_upload.get()) {
    auto b = Buffer::create(*m.ctx, m.rays * 4ull, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::upload);
    if (!b) return b.error().wrap("foveated: samples upload buffer");
    m.samples_upload = std::move(b).value();
  }
  std::memcpy(m.samples_upload.mapped(), in.mask_colours.data(), m.rays * 4ull);
  stippling::SamplingMask geometry;
  geometry.screen_width = m.width;
  geometry.screen_height = m.height;
  m.last_gaze = mask_gaze(geometry, in.gaze_x, in.gaze_y);
  ++m.frame;
  const Impl::FramePlan plan = m.plan_frame(in.restart_history, options);
  double cpu = 0;
  auto s = m.submit_and_wait(
      [&](VkCommandBuffer c) -> Status {
        m.record_begin(c, plan);
        VkQueryPool q = m.queries.get();
        VkBufferCopy all{0, 0, m.rays * 4ull};
        vkCmdCopyBuffer(c, m.samples_upload.get(), m.full_colours.get(), 1, &all);
        VkMemoryBarrier up{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        up.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        up.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
        vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &up, 0,
                             nullptr, 0, nullptr);
        if (m.last_timed) {  // no compaction, no raycast: their intervals are the upload
          vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQCompact);
          vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, q, kQRaycast);
        }
        VkPipelineLayout pl = m.layout.get();
        vkCmdPushConstants(c, pl, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(plan.pc_coarse), &plan.pc_coarse);
        FoveatedOptions o = options;
        o.count_rays = false;
        o.render.count_samples = false;
        m.record_reconstruction(c, plan, o);
        m.last_count = false;
        return ok_status();
      },
      &cpu);
  if (!s) return s.error();
  FoveatedFrame frame;
  frame.stats = read_stats();
  frame.stats.cpu_ms = cpu;
  std::uint32_t cast = 0;
  for (std::uint32_t c : in.mask_colours) cast += c != kSampleNotCast ? 1u : 0u;
  frame.stats.rays_cast = cast;
  if (m.last_readback) {
    // Straight from the mapped buffer into the picture's storage: one pass over the 4 MiB of a
    // 1024^2 picture, not a zero fill and then a copy (the client's read-back is on its
    // gaze-to-photon path).
    m.image_readback.invalidate();
    const auto* src = static_cast<const std::uint8_t*>(m.image_readback.mapped());
    if (in.reuse) frame.image = std::move(*in.reuse);
    frame.image.width = m.width;
    frame.image.height = m.height;
    frame.image.pixels.assign(src, src + static_cast<std::size_t>(m.width) * m.height * 4);
  }
  return frame;
}

double foveated_step_factor(const foveation::AcuityParams& acuity, double e, double step_start_deg,
                            double step_periphery_start_deg) {
  foveation::AcuityParams a = acuity;
  a.step_start_deg = step_start_deg;
  double f = foveation::step_factor(a, e);
  if (step_periphery_start_deg >= 0 && e > acuity.fovea_radius_deg) {
    a.step_start_deg = step_periphery_start_deg;
    f = std::max(f, foveation::step_factor(a, e));
  }
  return f;
}

float foveated_termination_alpha(const FoveatedOptions& o, double step_factor, double e) {
  if (!o.step_factors) return -1.0f;
  if (step_factor > 1.0) return o.coarse_termination_alpha >= 0 ? o.coarse_termination_alpha : -1.0f;
  const double mid_from = mid_termination_from(o);
  return mid_from >= 0 && e >= mid_from ? o.mid_termination_alpha : -1.0f;
}

std::vector<std::uint32_t> mask_order_samples(const stippling::SamplingMask& mask, int gaze_x, int gaze_y,
                                              std::span<const std::uint32_t> cast, std::span<const std::uint8_t> received,
                                              const ImageRGBA8* previous) {
  std::vector<std::uint32_t> out(mask.ray_count(), kSampleNotCast);
  const auto on = stippling::rays_on_screen(mask, gaze_x, gaze_y);
  const bool have_prev = previous && previous->width == mask.screen_width && previous->height == mask.screen_height;
  for (std::size_t k = 0; k < on.size() && k < cast.size(); ++k) {
    const std::uint32_t i = on[k];
    std::uint32_t col = kSampleNotCast;
    if (received.empty() || received[k]) {
      col = cast[k];
    } else if (have_prev) {
      // The ray's pixel in the previous picture: where the eye saw this part of the screen last.
      const int sx = static_cast<int>(mask.ray_x[i]) + gaze_x - mask.screen_width;
      const int sy = static_cast<int>(mask.ray_y[i]) + gaze_y - mask.screen_height;
      const std::uint8_t* p = previous->at(sx, sy);
      col = p[0] | (p[1] << 8) | (p[2] << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
    } else {
      continue;  // nothing to show there yet: the reconstruction leaves the ray out
    }
    if (col == kSampleNotCast) col ^= 1u;  // as the raycaster does in mask order (raycast.comp, kColourIndex)
    out[i] = col;
  }
  return out;
}

SaccadeDetector::SaccadeDetector(double pixels_per_degree, double threshold_deg_s, std::int64_t window_us)
    : window_us_(window_us) {
  options_.pixels_per_degree = pixels_per_degree;
  options_.velocity_threshold_deg_s = threshold_deg_s;
  options_.min_fixation_us = 0;
  window_.format = "live";
}

void SaccadeDetector::add(const gaze::GazeSample& sample) {
  auto& s = window_.samples;
  if (!s.empty() && sample.t_us < s.back().t_us) s.clear();  // clock restarted
  s.push_back(sample);
  while (s.size() > 2 && s.front().t_us < sample.t_us - window_us_) s.erase(s.begin());
  if (!sample.valid) return;
  auto result = gaze::classify_ivt(window_, options_);
  bool now = !result.labels.empty() && result.labels.back() == gaze::Motion::saccade;
  if (now && !in_saccade_) pending_ = true;
  in_saccade_ = now;
}

bool SaccadeDetector::took_saccade() { return std::exchange(pending_, false); }

}  // namespace gazecast::renderer
