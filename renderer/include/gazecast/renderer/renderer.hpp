#pragma once
// The Vulkan compute raycaster.
//
// One compute shader casts a *list of rays*. A ray is a continuous pixel position (x, y) in a
// width x height viewport (pixel (i, j)'s centre is (i + 0.5, j + 0.5)) and a step factor that
// scales the base step (half the smallest voxel side; foveation::step_factor gives it per ray).
// The dense frame is the special case "every pixel, factor 1": its rays are generated in the
// shader from the invocation index (8x8 tiles) and written straight into the output image.
// A sparse list (issue 8's compacted foveated rays) comes in storage buffers and its colours go
// out per ray, in list order, to a storage buffer; a later pass (reconstruction) reads them.
//
// Frames are recorded into one command buffer. render()/render_rays() own and submit it and
// wait; record_dense()/record_rays() record into the caller's buffer so a foveated frame can put
// mask shift, compaction, raycast and reconstruction into one submission. Nothing is read back
// unless RenderOptions::readback asks for it.
//
// Each record call takes the next of kRecordSlots parameter slots (uniforms, descriptor set,
// timestamp queries), so up to kRecordSlots raycasts may be recorded - in one command buffer
// (say a dense reference and a foveated pass) or in frames in flight - before the oldest must
// have completed. read_timings() reports the latest record call.
#include <vulkan/vulkan.h>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/gpu_resources.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"

namespace gazecast::renderer {

struct PhongParams {
  float ambient = 0.35f;
  float diffuse = 0.65f;
  float specular = 0.25f;
  float shininess = 24.0f;
};

struct RenderOptions {
  bool early_termination = true;
  float termination_alpha = 0.99f;  // a ray stops once its accumulated alpha exceeds this
  // Rays of a list with step factors above 1 (coarser than the base step: the foveated frame's
  // rays beyond the fovea's edge) stop once their alpha exceeds this instead; negative: every
  // ray uses termination_alpha. Rays with factor 1, and so every dense frame, are untouched.
  // Off here; FoveatedOptions::coarse_termination_alpha sets it for foveated frames
  // (docs/FOVEATED.md, "Session 11: the rays").
  float coarse_termination_alpha = -1.0f;
  // Rays a list marks (a negative step value: see GpuRays::step_factors; the foveated frame's
  // factor-1 rays from FoveatedOptions::mid_termination_from_deg to the fovea's edge) stop once
  // their alpha exceeds this instead; negative: marked rays follow their factor's rule above.
  // Unmarked rays, and so every dense frame, are untouched. Off here; FoveatedOptions::
  // mid_termination_alpha sets it for foveated frames (docs/FOVEATED.md, "Session 12: the rays").
  float mid_termination_alpha = -1.0f;
  bool empty_space_skipping = true; // skip 16^3 blocks the transfer function makes transparent
  bool shading = true;              // Phong from the per-voxel gradients of the volume texture (headlight)
  PhongParams phong;
  float step_scale = 1.0f;          // multiplies the base step for every ray
  std::array<float, 3> background{0, 0, 0};
  bool readback = false;            // copy the image / ray colours to the host
  bool timestamps = true;           // per-pass GPU timestamps (when the queue supports them)
  bool count_samples = false;       // also write each ray's volume sample count (sample_counts())
};

// Per-pass GPU times from timestamps (negative when the queue cannot time), and the host's
// wall time from submit to fence.
struct FrameStats {
  double raycast_gpu_ms = -1;
  double readback_gpu_ms = -1;
  double frame_gpu_ms = -1;
  double cpu_ms = -1;
  std::uint32_t rays = 0;
  double samples_per_ray = -1;  // count_samples: mean volume samples over the rays cast
};

// Mean of per-ray sample counts (0 for none).
double mean_samples(const std::vector<std::uint32_t>& counts);

struct Frame {
  FrameStats stats;
  ImageRGBA8 image;                       // dense + readback: colour over the background, A = opacity
  std::vector<std::uint32_t> ray_colours; // rays + readback: RGBA8 per ray (R in the low byte)
};

// A ray list on the host, structure of arrays; step_factor empty means 1 for every ray. A
// negative step_factor -f marks a ray of factor f (RenderOptions::mid_termination_alpha).
struct RayList {
  std::vector<float> x, y;
  std::vector<float> step_factor;
  std::size_t size() const { return x.size(); }
  // Every pixel centre of a width x height viewport in row-major order, factor 1.
  static RayList dense(int width, int height);
};

// A ray list on the GPU in buffers the caller owns (std430 layouts):
//   positions:    vec2 per ray (pixel coordinates, 8 bytes each)
//   step_factors: float per ray (f > 0; -f: factor f, the ray marked for
//                 RenderOptions::mid_termination_alpha), or VK_NULL_HANDLE for factor 1
//   colours:      uint per ray, written (packUnorm4x8: R in the low byte, A = opacity)
//   count_buffer: optional. When set, the dispatch is indirect: it holds a
//                 VkDispatchIndirectCommand (groups of kRaysPerGroup rays, y = z = 1) at offset
//                 0 followed by the uint ray count at offset 12, as a compaction pass writes it;
//                 `count` is then only an upper bound (the capacity).
struct GpuRays {
  VkBuffer positions = VK_NULL_HANDLE;
  VkBuffer step_factors = VK_NULL_HANDLE;
  VkBuffer colours = VK_NULL_HANDLE;
  std::uint32_t count = 0;
  VkBuffer count_buffer = VK_NULL_HANDLE;
  bool write_image = false;  // also store each ray's colour at its pixel of output_image()
  // Optional: ray i's colour goes to colours[colour_index[i]] instead of colours[i] (the foveated
  // renderer's mask order, so no pass moves the colours there), and a colour equal to the
  // foveated not-cast sentinel 0x00ff00ff is stored with its red channel's lowest bit flipped.
  VkBuffer colour_index = VK_NULL_HANDLE;
};
inline constexpr std::uint32_t kRaysPerGroup = 64;
inline constexpr std::uint32_t kRecordSlots = 4;

class Renderer {
 public:
  static Result<Renderer> create(const VulkanContext& ctx, const Volume& volume, const TransferFunction& tf);
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  ~Renderer();

  Status set_volume(const Volume& volume);
  // Re-derives which 16^3 blocks are empty under the new transfer function.
  Status set_transfer_function(const TransferFunction& tf);
  const TransferFunction& transfer_function() const;
  const Volume& volume_info() const;  // dims, spacing, range (data released after upload)
  VkFormat volume_format() const;     // the 3D texture format in use (RGBA8 or RGBA16: scalar + gradient)
  double base_step() const;           // half the smallest voxel side, world units
  double empty_block_fraction() const;

  // Dense frame: submit, wait, and read back if asked.
  Result<Frame> render(const Camera& camera, int width, int height, const RenderOptions& options);
  // A host ray list: uploaded, cast, colours read back if asked.
  Result<Frame> render_rays(const Camera& camera, int width, int height, const RayList& rays,
                            const RenderOptions& options);

  // Recording into the caller's command buffer. The output image (RGBA8, storage + transfer
  // source + sampled) stays in VK_IMAGE_LAYOUT_GENERAL; a barrier after the dispatch makes it
  // (or the ray colours) visible to later compute and transfer commands.
  Status resize(int width, int height);
  Status record_dense(VkCommandBuffer cmd, const Camera& camera, const RenderOptions& options);
  Status record_rays(VkCommandBuffer cmd, const Camera& camera, int width, int height, const GpuRays& rays,
                     const RenderOptions& options);
  // After the latest record call's submission completed: its pass timings (gpu fields only).
  FrameStats read_timings() const;
  // After the latest count_samples record's submission completed: the volume samples (transfer-
  // function lookups; empty-space jumps take none) of its first `rays` rays, in ray order
  // (dense: row-major pixels). Counting rays write host-visible memory: for measurements, not
  // for every frame.
  std::vector<std::uint32_t> sample_counts(std::size_t rays) const;
  const Image& output_image() const;
  int width() const;
  int height() const;

 private:
  struct Impl;
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gazecast::renderer
