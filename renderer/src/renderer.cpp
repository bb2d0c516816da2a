#include "gazecast/renderer/renderer.hpp"

#include <gazecast_shaders/raycast.spv.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "gazecast/common/log.hpp"

namespace gazecast::renderer {

namespace {

// Must match shaders/raycast.comp.
constexpr std::uint32_t kDense = 1u, kStepFactors = 2u, kEarlyTerm = 4u, kSkip = 8u, kShading = 16u,
                        kCountBuffer = 32u, kWriteImage = 64u, kWriteColours = 128u,
                        kCountSamples = 256u, kColourIndex = 512u;

struct alignas(16) Params {
  float eye[4];
  float right[4];
  float up[4];
  float forward[4];
  float half_extent[4];
  float texel[4];
  float value_map[4];
  float background[4];
  float phong[4];
  std::int32_t viewport[4];
  std::int32_t dims[4];
  std::int32_t blocks[4];
};
static_assert(sizeof(Params) == 12 * 16);
static_assert(std::has_single_bit(static_cast<unsigned>(kSkipBlockSize)), "the shader finds a block by shifting");

enum Binding : std::uint32_t {
  kParams = 0, kVolume = 1, kTable = 2, kOccupancy = 3, kPositions = 4, kSteps = 5, kColours = 6, kImage = 7, kCount = 8,
  kSamples = 9, kColourIndexBinding = 10
};

constexpr float kPiF = 3.14159265358979323846f;

// Parameter slots: each record call takes the next one, so up to kSlots raycasts can be recorded
// (in one or several command buffers) before the first of them must have completed.
constexpr std::uint32_t kSlots = kRecordSlots;
constexpr std::uint32_t kQueriesPerSlot = 3;  // raycast start, raycast end, readback end

// The volume texture's texels (docs/RENDERER.md, "Shading"): R the scalar (8-bit volumes: the raw
// byte; wider ones: the value range in 16 bits), GBA the voxel's gradient direction in world
// space from central differences of the normalized values (clamped at the edges, like the
// sampler), as a unit vector offset-encoded (q = round(n * 127) + 128, or * 32767 + 32768), zero
// where the differences vanish. Computed once per volume on the host, in slabs of z on all cores.
void write_shading_texels(const Volume& v, bool wide, std::byte* out) {
  const int nx = v.dims[0], ny = v.dims[1], nz = v.dims[2];
  const std::size_t n = v.voxel_count();
  auto slabs = [&](auto&& body) {
    int threads = std::max(1, std::min<int>(static_cast<int>(std::thread::hardware_concurrency()), nz));
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (int z = nz * t / threads; z < nz * (t + 1) / threads; ++z) body(z);
      });
    }
    for (auto& th : pool) th.join();
  };
  const double lo = v.value_min, inv_range = 1.0 / (v.value_max - v.value_min);
  auto normalize = [&](double x) { return static_cast<float>(std::clamp((x - lo) * inv_range, 0.0, 1.0)); };
  // Normalized values: a table for bytes, a copy of the volume otherwise.
  std::array<float, 256> lut{};
  std::vector<float> norm;
  const std::uint8_t* bytes = reinterpret_cast<const std::uint8_t*>(v.data.data());
  if (v.format == VoxelFormat::u8) {
    for (int i = 0; i < 256; ++i) lut[i] = normalize(i);
  } else {
    norm.resize(n);
    slabs([&](int z) {
      std::size_t row0 = static_cast<std::size_t>(z) * ny * nx;
      for (std::size_t i = row0; i < row0 + static_cast<std::size_t>(ny) * nx; ++i) {
        if (v.format == VoxelFormat::u16) {
          std::uint16_t s;
          std::memcpy(&s, v.data.data() + 2 * i, 2);
          norm[i] = normalize(s);
        } else {
          float f;
          std::memcpy(&f, v.data.data() + 4 * i, 4);
          norm[i] = std::isfinite(f) ? normalize(f) : 0.0f;
        }
      }
    });
  }
  auto value = [&](std::size_t i) { return norm.empty() ? lut[bytes[i]] : norm[i]; };
  const auto he = v.half_extent();
  const float inv_voxel[3] = {static_cast<float>(v.dims[0] / (2 * he[0])), static_cast<float>(v.dims[1] / (2 * he[1])),
                              static_cast<float>(v.dims[2] / (2 * he[2]))};
  const float qscale = wide ? 32767.0f : 127.0f;
  const std::uint32_t qzero = wide ? 32768u : 128u;
  slabs([&](int z) {
    const std::size_t sy = static_cast<std::size_t>(nx), sz = static_cast<std::size_t>(nx) * ny;
    const std::size_t zp = z + 1 < nz ? sz : 0, zm = z > 0 ? sz : 0;
    for (int y = 0; y < ny; ++y) {
      const std::size_t yp = y + 1 < ny ? sy : 0, ym = y > 0 ? sy : 0;
      for (int x = 0; x < nx; ++x) {
        const std::size_t i = static_cast<std::size_t>(z) * sz + y * sy + x;
        const std::size_t xp = x + 1 < nx ? 1 : 0, xm = x > 0 ? 1 : 0;
        const float c = value(i);
        const float d[3] = {value(i + xp) - value(i - xm), value(i + yp) - value(i - ym), value(i + zp) - value(i - zm)};
        std::uint32_t q[3] = {qzero, qzero, qzero};
        if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > 1e-8f) {
          const float g[3] = {d[0] * inv_voxel[0], d[1] * inv_voxel[1], d[2] * inv_voxel[2]};
          const float k = qscale / std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
          // Rounded half away from zero (std::round), without a library call per component.
          for (int a = 0; a < 3; ++a) {
            const float e = g[a] * k;
            q[a] = static_cast<std::uint32_t>(static_cast<std::int32_t>(qzero) + static_cast<std::int32_t>(e + std::copysign(0.5f, e)));
          }
        }
        if (wide) {
          std::uint16_t t[4] = {static_cast<std::uint16_t>(std::lround(c * 65535.0f)), static_cast<std::uint16_t>(q[0]),
                                static_cast<std::uint16_t>(q[1]), static_cast<std::uint16_t>(q[2])};
          std::memcpy(out + 8 * i, t, 8);
        } else {
          std::uint32_t r = v.format == VoxelFormat::u8 ? bytes[i] : static_cast<std::uint32_t>(std::lround(c * 255.0f));
          const std::uint8_t t[4] = {static_cast<std::uint8_t>(r), static_cast<std::uint8_t>(q[0]),
                                     static_cast<std::uint8_t>(q[1]), static_cast<std::uint8_t>(q[2])};
          std::memcpy(out + 4 * i, t, 4);
        }
      }
    }
  });
}

}  // namespace

RayList RayList::dense(int width, int height) {
  RayList r;
  std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  r.x.resize(n);
  r.y.resize(n);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      std::size_t i = static_cast<std::size_t>(y) * width + x;
      r.x[i] = static_cast<float>(x) + 0.5f;
      r.y[i] = static_cast<float>(y) + 0.5f;
    }
  return r;
}

struct Renderer::Impl {
  const VulkanContext* ctx = nullptr;
  Volume info;  // no data
  BlockRanges ranges;
  TransferFunction tf;
  double empty_fraction = 0;
  VkFormat tex_format = VK_FORMAT_UNDEFINED;
  float value_scale = 1, value_bias = 0;
  float gradient_zero = 0.5f;  // the texture's encoding of a zero gradient component

  Image volume_tex;
  UniqueSampler sampler;
  Buffer table;
  Buffer occupancy;
  Buffer params;
  Buffer dummy;
  UniqueDescriptorSetLayout set_layout;
  UniqueDescriptorPool pool;
  std::array<VkDescriptorSet, kSlots> sets{};
  VkDeviceSize param_stride = 256;
  std::uint32_t slot = 0;       // the slot of the latest record call
  std::uint32_t next_slot = 0;
  UniquePipelineLayout pipeline_layout;
  UniquePipeline pipeline;
  UniqueQueryPool queries;
  bool timestamps_ok = false;
  bool last_timed = false;
  bool last_readback = false;

  Image output;
  int width = 0, height = 0;
  Buffer image_readback;

  // render_rays() storage
  Buffer ray_pos, ray_steps, ray_colours, colour_readback;
  Buffer samples;               // count_samples: per-ray sample counts, host-visible
  std::size_t samples_rays = 0; // entries the latest counting record wrote (at most)

  VkCommandBuffer cmd = VK_NULL_HANDLE;
  UniqueFence fence;

  ~Impl() {
    if (ctx && cmd) vkFreeCommandBuffers(ctx->device(), ctx->command_pool(), 1, &cmd);
  }

  Status create_pipeline();
  Status upload_volume(const Volume& v);
  Status upload_transfer_function();
  Status ensure_output(int w, int h);
  Status ensure_buffer(Buffer& b, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use);
  void write_params(const Camera& camera, int w, int h, std::uint32_t ray_count, std::uint32_t flags,
                    const RenderOptions& o);
  void bind(VkBuffer positions, VkBuffer steps, VkBuffer colours, VkBuffer count, bool count_samples,
            VkBuffer colour_index = VK_NULL_HANDLE);
  Status ensure_samples(std::size_t rays);
  void record_dispatch(VkCommandBuffer c, const RenderOptions& o, std::uint32_t gx, std::uint32_t gy,
                       VkBuffer indirect);
  Result<FrameStats> submit_own(const std::function<void(VkCommandBuffer)>& record);
  FrameStats timings() const;
};

Status Renderer::Impl::create_pipeline() {
  VkDevice dev = ctx->device();
  std::vector<VkDescriptorSetLayoutBinding> bindings = {
      {kParams, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kVolume, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kTable, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kOccupancy, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kPositions, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kSteps, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kColours, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kImage, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kCount, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kSamples, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
      {kColourIndexBinding, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr},
  };
  VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
  li.bindingCount = static_cast<std::uint32_t>(bindings.size());
  li.pBindings = bindings.data();
  VkDescriptorSetLayout layout = VK_NULL_HANDLE;
  VkResult r = vkCreateDescriptorSetLayout(dev, &li, nullptr, &layout);
  if (r != VK_SUCCESS) return vk_error("vkCreateDescriptorSetLayout", r);
  set_layout = UniqueDescriptorSetLayout(dev, layout);

  std::vector<VkDescriptorPoolSize> sizes = {{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1},
                                             {VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1},
                                             {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 8},
                                             {VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 1}};
  VkDescriptorPoolCreateInfo pi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
  pi.maxSets = kSlots;
  for (auto& sz : sizes) sz.descriptorCount *= kSlots;
  pi.poolSizeCount = static_cast<std::uint32_t>(sizes.size());
  pi.pPoolSizes = sizes.data();
  VkDescriptorPool p = VK_NULL_HANDLE;
  r = vkCreateDescriptorPool(dev, &pi, nullptr, &p);
  if (r != VK_SUCCESS) return vk_error("vkCreateDescriptorPool", r);
  pool = UniqueDescriptorPool(dev, p);
  VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
  ai.descriptorPool = p;
  std::array<VkDescriptorSetLayout, kSlots> layouts;
  layouts.fill(layout);
  ai.descriptorSetCount = kSlots;
  ai.pSetLayouts = layouts.data();
  r = vkAllocateDescriptorSets(dev, &ai, sets.data());
  if (r != VK_SUCCESS) return vk_error("vkAllocateDescriptorSets", r);

  VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
  pli.setLayoutCount = 1;
  pli.pSetLayouts = &layout;
  VkPipelineLayout pl = VK_NULL_HANDLE;
  r = vkCreatePipelineLayout(dev, &pli, nullptr, &pl);
  if (r != VK_SUCCESS) return vk_error("vkCreatePipelineLayout", r);
  pipeline_layout = UniquePipelineLayout(dev, pl);

  auto module = create_shader_module(*ctx, std::span<const std::uint32_t>(raycast_spv, std::size(raycast_spv)));
  if (!module) return module.error();
  VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
  ci.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO};
  ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
  ci.stage.module = module->get();
  ci.stage.pName = "main";
  ci.layout = pl;
  VkPipeline pipe = VK_NULL_HANDLE;
  r = vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &ci, nullptr, &pipe);
  if (r != VK_SUCCESS) return vk_error("vkCreateComputePipelines (raycast)", r);
  pipeline = UniquePipeline(dev, pipe);

  VkSamplerCreateInfo si{VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO};
  si.magFilter = VK_FILTER_LINEAR;
  si.minFilter = VK_FILTER_LINEAR;
  si.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
  si.addressModeU = si.addressModeV = si.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
  si.maxLod = 0;
  VkSampler s = VK_NULL_HANDLE;
  r = vkCreateSampler(dev, &si, nullptr, &s);
  if (r != VK_SUCCESS) return vk_error("vkCreateSampler", r);
  sampler = UniqueSampler(dev, s);

  timestamps_ok = ctx->timestamp_valid_bits() > 0;
  if (timestamps_ok) {
    VkQueryPoolCreateInfo qi{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    qi.queryType = VK_QUERY_TYPE_TIMESTAMP;
    qi.queryCount = kQueriesPerSlot * kSlots;
    VkQueryPool q = VK_NULL_HANDLE;
    r = vkCreateQueryPool(dev, &qi, nullptr, &q);
    if (r != VK_SUCCESS) return vk_error("vkCreateQueryPool", r);
    queries = UniqueQueryPool(dev, q);
  } else {
    log::warn("renderer: the queue has no timestamp support; GPU pass times are not available");
  }

  auto d = Buffer::create(*ctx, 64, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, MemoryUse::device);
  if (!d) return d.error();
  dummy = std::move(d).value();
  VkDeviceSize align = std::max<VkDeviceSize>(ctx->properties().limits.minUniformBufferOffsetAlignment, 16);
  param_stride = (sizeof(Params) + align - 1) / align * align;
  auto u = Buffer::create(*ctx, param_stride * kSlots, VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, MemoryUse::upload);
  if (!u) return u.error();
  params = std::move(u).value();

  VkCommandBufferAllocateInfo ca{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
  ca.commandPool = ctx->command_pool();
  ca.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
  ca.commandBufferCount = 1;
  r = vkAllocateCommandBuffers(dev, &ca, &cmd);
  if (r != VK_SUCCESS) return vk_error("vkAllocateCommandBuffers", r);
  VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
  VkFence f = VK_NULL_HANDLE;
  r = vkCreateFence(dev, &fi, nullptr, &f);
  if (r != VK_SUCCESS) return vk_error("vkCreateFence", r);
  fence = UniqueFence(dev, f);
  return ok_status();
}

Status Renderer::Impl::upload_volume(const Volume& v) {
  if (auto s = v.validate(); !s) return s.error().wrap("renderer: volume " + v.name);
  const VkFormatFeatureFlags need = VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT |
                                    VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT | VK_FORMAT_FEATURE_TRANSFER_DST_BIT;
  // One texel per voxel holds the scalar and the voxel's gradient, so a shaded sample is one
  // fetch. 8-bit volumes keep their exact values in RGBA8; wider ones get 16 bits of their value
  // range in RGBA16 (8 bits only where the device cannot filter RGBA16).
  bool wide = v.format != VoxelFormat::u8 && ctx->supports_optimal_features(VK_FORMAT_R16G16B16A16_UNORM, need);
  if (!wide && !ctx->supports_optimal_features(VK_FORMAT_R8G8B8A8_UNORM, need)) {
    return Error{"renderer: the device cannot filter RGBA8 3D textures linearly"};
  }
  if (v.format != VoxelFormat::u8 && !wide) {
    log::info("renderer: RGBA16 cannot be filtered linearly here; ", to_string(v.format),
              " values are uploaded with 8 bits of their range");
  }
  tex_format = wide ? VK_FORMAT_R16G16B16A16_UNORM : VK_FORMAT_R8G8B8A8_UNORM;
  if (v.format == VoxelFormat::u8) {  // raw bytes, mapped onto the value range in the shader
    double range = v.value_max - v.value_min;
    value_scale = static_cast<float>(255.0 / range);
    value_bias = static_cast<float>(-v.value_min / range);
  } else {
    value_scale = 1;
    value_bias = 0;
  }
  gradient_zero = wide ? 32768.0f / 65535.0f : 128.0f / 255.0f;
  VkExtent3D extent{static_cast<std::uint32_t>(v.dims[0]), static_cast<std::uint32_t>(v.dims[1]),
                    static_cast<std::uint32_t>(v.dims[2])};
  VkImageFormatProperties ifp{};
  VkResult r = vkGetPhysicalDeviceImageFormatProperties(ctx->physical_device(), tex_format, VK_IMAGE_TYPE_3D,
                                                       VK_IMAGE_TILING_OPTIMAL,
                                                       VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT, 0, &ifp);
  if (r != VK_SUCCESS || extent.width > ifp.maxExtent.width || extent.height > ifp.maxExtent.height ||
      extent.depth > ifp.maxExtent.depth) {
    return Error{"renderer: a " + std::to_string(v.dims[0]) + "x" + std::to_string(v.dims[1]) + "x" +
                 std::to_string(v.dims[2]) + " 3D texture exceeds this device's limits (" +
                 std::to_string(ifp.maxExtent.width) + "x" + std::to_string(ifp.maxExtent.height) + "x" +
                 std::to_string(ifp.maxExtent.depth) + ")"};
  }
  auto img = Image::create(*ctx, {VK_IMAGE_TYPE_3D, tex_format, extent,
                                  VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT});
  if (!img) return img.error().wrap("renderer: volume texture");
  const std::size_t texel_bytes = wide ? 8 : 4;
  auto staging = Buffer::create(*ctx, v.voxel_count() * texel_bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::upload);
  if (!staging) return staging.error().wrap("renderer: volume staging buffer");
  auto t0 = std::chrono::steady_clock::now();
  write_shading_texels(v, wide, static_cast<std::byte*>(staging->mapped()));  // coherent memory
  auto t1 = std::chrono::steady_clock::now();
  VkImage image = img->get();
  VkBuffer src = staging->get();
  auto s = ctx->submit_and_wait([&](VkCommandBuffer c) {
    transition_image(c, image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                     VK_ACCESS_TRANSFER_WRITE_BIT);
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = extent;
    vkCmdCopyBufferToImage(c, src, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1, &region);
    transition_image(c, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                     VK_ACCESS_TRANSFER_WRITE_BIT, VK_ACCESS_SHADER_READ_BIT);
  });
  if (!s) return s.error().wrap("renderer: uploading the volume");
  auto t2 = std::chrono::steady_clock::now();
  log::debug("renderer: gradient texels ", std::chrono::duration<double, std::milli>(t1 - t0).count(), " ms, copy to the ",
             wide ? "RGBA16" : "RGBA8", " texture ", std::chrono::duration<double, std::milli>(t2 - t1).count(), " ms");
  volume_tex = std::move(img).value();
  info = Volume{};
  info.dims = v.dims;
  info.spacing = v.spacing;
  info.format = v.format;
  info.value_min = v.value_min;
  info.value_max = v.value_max;
  info.name = v.name;
  ranges = compute_block_ranges(v, kSkipBlockSize);
  log::debug("renderer: volume ", v.name, " ", v.dims[0], "x", v.dims[1], "x", v.dims[2], " ", to_string(v.format),
             " uploaded; ", ranges.count(), " blocks of ", kSkipBlockSize, "^3");
  return ok_status();
}

Status Renderer::Impl::upload_transfer_function() {
  auto t = tf.table();
  std::vector<float> flat;
  flat.reserve(t.size() * 4);
  for (const auto& e : t) flat.insert(flat.end(), e.begin(), e.end());
  auto tb = upload_buffer(*ctx, std::as_bytes(std::span<const float>(flat)), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  if (!tb) return tb.error().wrap("renderer: transfer function table");
  // A block is empty when every table entry its value range can reach has zero opacity. The
  // shader reads each block's distance to the nearest occupied one, so one jump leaves a whole
  // empty cube of blocks.
  std::vector<std::uint8_t> occ(ranges.count());
  std::size_t empty = 0;
  for (std::size_t b = 0; b < ranges.count(); ++b) {
    int i0 = std::max(0, static_cast<int>(std::floor(ranges.min[b] * (kTableSize - 1))) - 1);
    int i1 = std::min(kTableSize - 1, static_cast<int>(std::ceil(ranges.max[b] * (kTableSize - 1))) + 1);
    bool visible = false;
    for (int i = i0; i <= i1 && !visible; ++i) visible = t[i][3] > 0.0f;
    occ[b] = visible ? 1u : 0u;
    if (!visible) ++empty;
  }
  std::vector<std::uint32_t> distance = chebyshev_block_distance(occ, ranges.blocks);
  auto ob = upload_buffer(*ctx, std::as_bytes(std::span<const std::uint32_t>(distance)), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
  table = std::move(tb).value();
  occupancy = std::move(ob).value();
  empty_fraction = ranges.count() ? static_cast<double>(empty) / static_cast<double>(ranges.count()) : 0.0;
  log::debug("renderer: transfer function '", tf.name, "': ", empty, " of ", ranges.count(), " blocks empty");
  return ok_status();
}

Status Renderer::Impl::ensure_output(int w, int h) {
  if (w <= 0 || h <= 0 || w > 16384 || h > 16384) {
    return Error{"renderer: image size " + std::to_string(w) + "x" + std::to_string(h) + " is outside 1..16384"};
  }
  if (output && w == width && h == height) return ok_status();
  vkDeviceWaitIdle(ctx->device());
  auto img = Image::create(*ctx, {VK_IMAGE_TYPE_2D, VK_FORMAT_R8G8B8A8_UNORM,
                                  {static_cast<std::uint32_t>(w), static_cast<std::uint32_t>(h), 1},
                                  VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT |
                                      VK_IMAGE_USAGE_TRANSFER_DST_BIT | VK_IMAGE_USAGE_SAMPLED_BIT});
  if (!img) return img.error().wrap("renderer: output image");
  VkImage image = img->get();
  auto s = ctx->submit_and_wait([&](VkCommandBuffer c) {
    transition_image(c, image, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_GENERAL, 0,
                     VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT);
  });
  if (!s) return s.error();
  output = std::move(img).value();
  width = w;
  height = h;
  image_readback = Buffer{};
  return ok_status();
}

Status Renderer::Impl::ensure_buffer(Buffer& b, VkDeviceSize size, VkBufferUsageFlags usage, MemoryUse use) {
  if (b && b.size() >= size) return ok_status();
  vkDeviceWaitIdle(ctx->device());
  auto nb = Buffer::create(*ctx, std::max<VkDeviceSize>(size, 256), usage, use);
  if (!nb) return nb.error();
  b = std::move(nb).value();
  return ok_status();
}

// A counting record writes host-visible memory directly (a few MB, only on frames that count),
// so reading it needs no copy; the buffer only grows, and a record that would grow it must not
// overlap a submission still using it (counting frames are rendered synchronously).
Status Renderer::Impl::ensure_samples(std::size_t rays) {
  if (auto s = ensure_buffer(samples, std::max<std::size_t>(rays, 1) * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, MemoryUse::readback); !s) {
    return s;
  }
  samples_rays = rays;
  return ok_status();
}

void Renderer::Impl::write_params(const Camera& camera, int w, int h, std::uint32_t ray_count, std::uint32_t flags,
                                  const RenderOptions& o) {
  Params p{};
  const RayFrame rf = camera.ray_frame(w, h);  // off-axis when the camera has a window
  auto h3 = info.half_extent();
  for (int a = 0; a < 3; ++a) {
    p.eye[a] = rf.eye[a];
    p.right[a] = rf.right[a];
    p.up[a] = rf.up[a];
    p.forward[a] = rf.forward[a];
    p.half_extent[a] = static_cast<float>(h3[a]);
    p.texel[a] = 1.0f / static_cast<float>(info.dims[a]);
    p.background[a] = o.background[a];
    p.dims[a] = info.dims[a];
    p.blocks[a] = ranges.blocks[a];
  }
  p.half_extent[3] = static_cast<float>(0.5 * info.min_voxel_world());
  p.texel[3] = std::max(o.step_scale, 1e-3f);
  p.value_map[0] = value_scale;
  p.value_map[1] = value_bias;
  p.value_map[2] = o.termination_alpha;
  // The coarse rays' threshold (raycast.comp reads it for step factors above 1 only).
  p.background[3] = o.coarse_termination_alpha >= 0 ? o.coarse_termination_alpha : o.termination_alpha;
  // The marked rays' threshold (negative: the shader applies their factor's rule).
  p.eye[3] = o.mid_termination_alpha >= 0 ? o.mid_termination_alpha : -1.0f;
  p.value_map[3] = gradient_zero;
  p.phong[0] = o.phong.ambient;
  p.phong[1] = o.phong.diffuse;
  p.phong[2] = o.phong.specular;
  p.phong[3] = o.phong.shininess;
  if (o.early_termination) flags |= kEarlyTerm;
  if (o.empty_space_skipping) flags |= kSkip;
  if (o.shading) flags |= kShading;
  p.viewport[0] = w;
  p.viewport[1] = h;
  p.viewport[2] = static_cast<std::int32_t>(ray_count);
  p.viewport[3] = static_cast<std::int32_t>(flags);
  p.dims[3] = kSkipBlockSize;
  p.blocks[3] = std::countr_zero(static_cast<unsigned>(kSkipBlockSize));  // block index = voxel >> shift
  params.write(&p, sizeof(p), static_cast<std::size_t>(param_stride * slot));
}

void Renderer::Impl::bind(VkBuffer positions, VkBuffer steps, VkBuffer colours, VkBuffer count, bool count_samples,
                          VkBuffer colour_index) {
  VkDescriptorBufferInfo ubo{params.get(), param_stride * slot, sizeof(Params)};
  VkDescriptorImageInfo vol{sampler.get(), volume_tex.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
  VkDescriptorBufferInfo tab{table.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo occ{occupancy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo pos{positions ? positions : dummy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo stp{steps ? steps : dummy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo col{colours ? colours : dummy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorImageInfo img{VK_NULL_HANDLE, output.view(), VK_IMAGE_LAYOUT_GENERAL};
  VkDescriptorBufferInfo cnt{count ? count : dummy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo smp{count_samples ? samples.get() : dummy.get(), 0, VK_WHOLE_SIZE};
  VkDescriptorBufferInfo idx{colour_index ? colour_index : dummy.get(), 0, VK_WHOLE_SIZE};
  std::vector<VkWriteDescriptorSet> w(11, VkWriteDescriptorSet{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET});
  auto fill = [&](std::size_t i, std::uint32_t binding, VkDescriptorType type, const VkDescriptorBufferInfo* b,
                  const VkDescriptorImageInfo* im) {
    w[i].dstSet = sets[slot];
    w[i].dstBinding = binding;
    w[i].descriptorCount = 1;
    w[i].descriptorType = type;
    w[i].pBufferInfo = b;
    w[i].pImageInfo = im;
  };
  fill(0, kParams, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, &ubo, nullptr);
  fill(1, kVolume, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, nullptr, &vol);
  fill(2, kTable, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &tab, nullptr);
  fill(3, kOccupancy, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &occ, nullptr);
  fill(4, kPositions, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &pos, nullptr);
  fill(5, kSteps, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &stp, nullptr);
  fill(6, kColours, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &col, nullptr);
  fill(7, kImage, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, nullptr, &img);
  fill(8, kCount, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &cnt, nullptr);
  fill(9, kSamples, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &smp, nullptr);
  fill(10, kColourIndexBinding, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, &idx, nullptr);
  vkUpdateDescriptorSets(ctx->device(), static_cast<std::uint32_t>(w.size()), w.data(), 0, nullptr);
}

void Renderer::Impl::record_dispatch(VkCommandBuffer c, const RenderOptions& o, std::uint32_t gx, std::uint32_t gy,
                                     VkBuffer indirect) {
  // The previous frame's readers of the output (blits, copies, reconstruction) finish first.
  VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  before.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_WRITE_BIT | VK_ACCESS_HOST_WRITE_BIT;
  before.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_INDIRECT_COMMAND_READ_BIT |
                         VK_ACCESS_UNIFORM_READ_BIT;
  vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT | VK_PIPELINE_STAGE_HOST_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_DRAW_INDIRECT_BIT, 0, 1, &before, 0,
                       nullptr, 0, nullptr);
  last_timed = timestamps_ok && o.timestamps;
  if (last_timed) {
    vkCmdResetQueryPool(c, queries.get(), kQueriesPerSlot * slot, kQueriesPerSlot);
    vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queries.get(), kQueriesPerSlot * slot);
  }
  vkCmdBindPipeline(c, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.get());
  vkCmdBindDescriptorSets(c, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout.get(), 0, 1, &sets[slot], 0, nullptr);
  if (indirect) {
    vkCmdDispatchIndirect(c, indirect, 0);
  } else if (gx > 0 && gy > 0) {
    vkCmdDispatch(c, gx, gy, 1);
  }
  if (last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, queries.get(), kQueriesPerSlot * slot + 1);
  VkMemoryBarrier after{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
  after.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
  after.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT;
  VkPipelineStageFlags after_stages = VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT;
  if (o.count_samples) {  // the host reads the sample counts straight from their buffer
    after.dstAccessMask |= VK_ACCESS_HOST_READ_BIT;
    after_stages |= VK_PIPELINE_STAGE_HOST_BIT;
  }
  vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, after_stages, 0, 1, &after, 0, nullptr, 0, nullptr);
  last_readback = false;
}

FrameStats Renderer::Impl::timings() const {
  FrameStats s;
  if (!last_timed) return s;
  std::uint64_t ts[3] = {0, 0, 0};
  std::uint32_t count = last_readback ? 3 : 2;
  VkResult r = vkGetQueryPoolResults(ctx->device(), queries.get(), kQueriesPerSlot * slot, count, sizeof(ts), ts, sizeof(std::uint64_t),
                                     VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT);
  if (r != VK_SUCCESS) return s;
  std::uint32_t bits = ctx->timestamp_valid_bits();
  std::uint64_t mask = bits >= 64 ? ~0ull : ((1ull << bits) - 1);
  double period = ctx->timestamp_period_ns() * 1e-6;  // ms per tick
  auto diff = [&](int a, int b) { return static_cast<double>(((ts[b] & mask) - (ts[a] & mask)) & mask) * period; };
  s.raycast_gpu_ms = diff(0, 1);
  s.frame_gpu_ms = s.raycast_gpu_ms;
  if (last_readback) {
    s.readback_gpu_ms = diff(1, 2);
    s.frame_gpu_ms = diff(0, 2);
  }
  return s;
}

Result<FrameStats> Renderer::Impl::submit_own(const std::function<void(VkCommandBuffer)>& record) {
  VkDevice dev = ctx->device();
  vkResetCommandBuffer(cmd, 0);
  VkCommandBufferBeginInfo b{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
  b.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
  vkBeginCommandBuffer(cmd, &b);
  record(cmd);
  VkResult r = vkEndCommandBuffer(cmd);
  if (r != VK_SUCCESS) return vk_error("vkEndCommandBuffer", r);
  VkFence f = fence.get();
  vkResetFences(dev, 1, &f);
  VkSubmitInfo s{VK_STRUCTURE_TYPE_SUBMIT_INFO};
  s.commandBufferCount = 1;
  s.pCommandBuffers = &cmd;
  auto t0 = std::chrono::steady_clock::now();
  r = vkQueueSubmit(ctx->queue(), 1, &s, f);
  if (r != VK_SUCCESS) return vk_error("vkQueueSubmit (frame)", r);
  r = vkWaitForFences(dev, 1, &f, VK_TRUE, UINT64_MAX);
  auto t1 = std::chrono::steady_clock::now();
  if (r != VK_SUCCESS) return vk_error("vkWaitForFences (frame)", r);
  FrameStats stats = timings();
  stats.cpu_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  return stats;
}

// ---- Renderer ----

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;
Renderer::~Renderer() {
  if (impl_ && impl_->ctx) vkDeviceWaitIdle(impl_->ctx->device());
}

Result<Renderer> Renderer::create(const VulkanContext& ctx, const Volume& volume, const TransferFunction& tf) {
  auto impl = std::make_unique<Impl>();
  impl->ctx = &ctx;
  if (auto s = tf.validate(); !s) return s.error().wrap("renderer");
  impl->tf = tf;
  if (auto s = impl->create_pipeline(); !s) return s.error();
  if (auto s = impl->upload_volume(volume); !s) return s.error();
  if (auto s = impl->upload_transfer_function(); !s) return s.error();
  if (auto s = impl->ensure_output(1, 1); !s) return s.error();
  return Renderer(std::move(impl));
}

Status Renderer::set_volume(const Volume& volume) {
  vkDeviceWaitIdle(impl_->ctx->device());
  if (auto s = impl_->upload_volume(volume); !s) return s;
  return impl_->upload_transfer_function();
}

Status Renderer::set_transfer_function(const TransferFunction& tf) {
  if (auto s = tf.validate(); !s) return s.error().wrap("renderer");
  vkDeviceWaitIdle(impl_->ctx->device());
  impl_->tf = tf;
  return impl_->upload_transfer_function();
}

const TransferFunction& Renderer::transfer_function() const { return impl_->tf; }
const Volume& Renderer::volume_info() const { return impl_->info; }
VkFormat Renderer::volume_format() const { return impl_->tex_format; }
double mean_samples(const std::vector<std::uint32_t>& counts) {
  if (counts.empty()) return 0.0;
  double sum = 0;
  for (std::uint32_t c : counts) sum += c;
  return sum / static_cast<double>(counts.size());
}

double Renderer::base_step() const { return 0.5 * impl_->info.min_voxel_world(); }
double Renderer::empty_block_fraction() const { return impl_->empty_fraction; }
const Image& Renderer::output_image() const { return impl_->output; }
int Renderer::width() const { return impl_->width; }
int Renderer::height() const { return impl_->height; }
FrameStats Renderer::read_timings() const { return impl_->timings(); }

Status Renderer::resize(int width, int height) { return impl_->ensure_output(width, height); }

Status Renderer::record_dense(VkCommandBuffer cmd, const Camera& camera, const RenderOptions& options) {
  Impl& m = *impl_;
  m.slot = m.next_slot;
  m.next_slot = (m.next_slot + 1) % kSlots;
  const std::size_t pixels = static_cast<std::size_t>(m.width) * m.height;
  if (options.count_samples) {
    if (auto s = m.ensure_samples(pixels); !s) return s;
  }
  m.write_params(camera, m.width, m.height, static_cast<std::uint32_t>(pixels), kDense | (options.count_samples ? kCountSamples : 0u),
                 options);
  m.bind(VK_NULL_HANDLE, VK_NULL_HANDLE, VK_NULL_HANDLE, VK_NULL_HANDLE, options.count_samples);
  m.record_dispatch(cmd, options, (static_cast<std::uint32_t>(m.width) + 7) / 8, (static_cast<std::uint32_t>(m.height) + 7) / 8,
                    VK_NULL_HANDLE);
  return ok_status();
}

Status Renderer::record_rays(VkCommandBuffer cmd, const Camera& camera, int width, int height, const GpuRays& rays,
                             const RenderOptions& options) {
  Impl& m = *impl_;
  if (!rays.positions) return Error{"renderer: record_rays needs a positions buffer"};
  if (!rays.colours && !rays.write_image) return Error{"renderer: record_rays writes nowhere (no colours buffer, write_image off)"};
  if (rays.write_image && (width != m.width || height != m.height)) {
    if (auto s = m.ensure_output(width, height); !s) return s;
  }
  m.slot = m.next_slot;
  m.next_slot = (m.next_slot + 1) % kSlots;
  std::uint32_t flags = 0;
  if (rays.step_factors) flags |= kStepFactors;
  if (rays.count_buffer) flags |= kCountBuffer;
  if (rays.write_image) flags |= kWriteImage;
  if (rays.colours) flags |= kWriteColours;
  if (rays.colours && rays.colour_index) flags |= kColourIndex;
  if (options.count_samples) {
    if (auto s = m.ensure_samples(rays.count); !s) return s;
    flags |= kCountSamples;
  }
  m.write_params(camera, width, height, rays.count, flags, options);
  m.bind(rays.positions, rays.step_factors, rays.colours, rays.count_buffer, options.count_samples, rays.colour_index);
  std::uint32_t groups = (rays.count + kRaysPerGroup - 1) / kRaysPerGroup;
  std::uint32_t gx = std::min<std::uint32_t>(groups, 65535u);
  std::uint32_t gy = gx > 0 ? (groups + gx - 1) / gx : 0;
  m.record_dispatch(cmd, options, gx, gy, rays.count_buffer);
  return ok_status();
}

Result<Frame> Renderer::render(const Camera& camera, int width, int height, const RenderOptions& options) {
  Impl& m = *impl_;
  if (auto s = m.ensure_output(width, height); !s) return s.error();
  VkDeviceSize bytes = static_cast<VkDeviceSize>(width) * height * 4;
  if (options.readback) {
    if (auto s = m.ensure_buffer(m.image_readback, bytes, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback); !s) {
      return s.error();
    }
  }
  auto stats = m.submit_own([&](VkCommandBuffer c) {
    (void)record_dense(c, camera, options);
    if (options.readback) {
      VkBufferImageCopy region{};
      region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
      region.imageExtent = {static_cast<std::uint32_t>(width), static_cast<std::uint32_t>(height), 1};
      vkCmdCopyImageToBuffer(c, m.output.get(), VK_IMAGE_LAYOUT_GENERAL, m.image_readback.get(), 1, &region);
      VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      host.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0,
                           nullptr);
      if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_TRANSFER_BIT, m.queries.get(), kQueriesPerSlot * m.slot + 2);
      m.last_readback = true;
    }
  });
  if (!stats) return stats.error();
  Frame frame;
  frame.stats = *stats;
  frame.stats.rays = static_cast<std::uint32_t>(width * height);
  if (options.count_samples) frame.stats.samples_per_ray = mean_samples(sample_counts(frame.stats.rays));
  if (options.readback) {
    m.image_readback.invalidate();
    frame.image = ImageRGBA8(width, height);
    std::memcpy(frame.image.pixels.data(), m.image_readback.mapped(), bytes);
  }
  return frame;
}

Result<Frame> Renderer::render_rays(const Camera& camera, int width, int height, const RayList& rays,
                                    const RenderOptions& options) {
  Impl& m = *impl_;
  std::size_t n = rays.size();
  if (rays.y.size() != n || (!rays.step_factor.empty() && rays.step_factor.size() != n)) {
    return Error{"renderer: ray list arrays differ in length"};
  }
  if (n == 0) return Frame{};
  if (auto s = m.ensure_output(width, height); !s) return s.error();
  VkBufferUsageFlags storage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT;
  if (auto s = m.ensure_buffer(m.ray_pos, n * 8, storage, MemoryUse::upload); !s) return s.error();
  if (auto s = m.ensure_buffer(m.ray_colours, n * 4, storage | VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryUse::device); !s) {
    return s.error();
  }
  std::vector<float> interleaved(n * 2);
  for (std::size_t i = 0; i < n; ++i) {
    interleaved[2 * i] = rays.x[i];
    interleaved[2 * i + 1] = rays.y[i];
  }
  m.ray_pos.write(interleaved.data(), interleaved.size() * sizeof(float));
  GpuRays g;
  g.positions = m.ray_pos.get();
  g.colours = m.ray_colours.get();
  g.count = static_cast<std::uint32_t>(n);
  if (!rays.step_factor.empty()) {
    if (auto s = m.ensure_buffer(m.ray_steps, n * 4, storage, MemoryUse::upload); !s) return s.error();
    m.ray_steps.write(rays.step_factor.data(), n * sizeof(float));
    g.step_factors = m.ray_steps.get();
  }
  if (options.readback) {
    if (auto s = m.ensure_buffer(m.colour_readback, n * 4, VK_BUFFER_USAGE_TRANSFER_DST_BIT, MemoryUse::readback); !s) {
      return s.error();
    }
  }
  Status recorded = ok_status();
  auto stats = m.submit_own([&](VkCommandBuffer c) {
    recorded = record_rays(c, camera, width, height, g, options);
    if (recorded && options.readback) {
      VkBufferCopy region{0, 0, n * 4};
      vkCmdCopyBuffer(c, m.ray_colours.get(), m.colour_readback.get(), 1, &region);
      VkMemoryBarrier host{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
      host.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
      host.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
      vkCmdPipelineBarrier(c, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &host, 0, nullptr, 0,
                           nullptr);
      if (m.last_timed) vkCmdWriteTimestamp(c, VK_PIPELINE_STAGE_TRANSFER_BIT, m.queries.get(), kQueriesPerSlot * m.slot + 2);
      m.last_readback = true;
    }
  });
  if (!recorded) return recorded.error();
  if (!stats) return stats.error();
  Frame frame;
  frame.stats = *stats;
  frame.stats.rays = static_cast<std::uint32_t>(n);
  if (options.count_samples) frame.stats.samples_per_ray = mean_samples(sample_counts(n));
  if (options.readback) {
    m.colour_readback.invalidate();
    frame.ray_colours.resize(n);
    std::memcpy(frame.ray_colours.data(), m.colour_readback.mapped(), n * 4);
  }
  return frame;
}

std::vector<std::uint32_t> Renderer::sample_counts(std::size_t rays) const {
  const Impl& m = *impl_;
  std::vector<std::uint32_t> out;
  if (!m.samples) return out;
  std::size_t n = std::min(rays, m.samples_rays);
  m.samples.invalidate();
  out.resize(n);
  std::memcpy(out.data(), m.samples.mapped(), n * 4);
  return out;
}

}  // namespace gazecast::renderer
