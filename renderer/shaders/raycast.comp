#version 450
// gazecast raycaster: one invocation per ray, front-to-back compositing through a 3D texture.
//
// A ray is a continuous pixel position in a width x height viewport and a step factor. Dense
// frames generate the rays from the invocation (8x8 pixel tiles per 64-wide group, 4x2 blocks of
// eight consecutive invocations) and write
// the output image; ray lists come from storage buffers and write one colour per ray.
// Keep the CPU reference in tests/renderer/reference_raycaster.cpp in step with this file.

layout(local_size_x = 64) in;

const uint kDense = 1u;          // rays = every pixel; write out_image
const uint kStepFactors = 2u;    // per-ray step factors from `steps`
const uint kEarlyTerm = 4u;      // stop when alpha exceeds the threshold
const uint kSkip = 8u;           // empty-space skipping (block distance field)
const uint kShading = 16u;       // Phong from the texture's per-voxel gradients
const uint kCountBuffer = 32u;   // ray count from the indirect buffer
const uint kWriteImage = 64u;    // ray list: also write each ray's pixel of out_image
const uint kWriteColours = 128u; // ray list: write colours[ray]
const uint kCountSamples = 256u; // write samples[ray] (dense: ray = pixel index)
const uint kColourIndex = 512u;  // ray list: write colours[colour_index[ray]] (the foveated mask order)
const uint kNotCast = 0x00ff00ffu;  // the foveated renderer's colour of a mask ray not cast (fov_common.glsl)

layout(std140, binding = 0) uniform Params {
  vec4 eye;          // xyz; w: termination alpha of marked rays (negative: their factor's rule)
  vec4 right;        // camera right * tan(fov/2) * aspect
  vec4 up;           // camera up * tan(fov/2)
  vec4 forward;      // view direction (unit on the axis; off-axis for a sub-frustum)
  vec4 half_extent;  // xyz: box half size (world); w: base step (half the smallest voxel side)
  vec4 texel;        // xyz: 1 / dims (one voxel in texture coordinates); w: global step scale
  vec4 value_map;    // x: scale, y: bias (texture R -> [0, 1]); z: termination alpha; w: zero of GBA
  vec4 background;   // rgb; w: termination alpha of rays with a step factor above 1
  vec4 phong;        // ambient, diffuse, specular, shininess
  ivec4 viewport;    // width, height, ray count, flags
  ivec4 dims;        // voxels per axis; w: skipping block size (voxels, a power of two)
  ivec4 blocks;      // skipping blocks per axis; w: log2 of the block size
} P;

layout(binding = 1) uniform sampler3D volume_tex;
layout(std430, binding = 2) readonly buffer TransferTable { vec4 tf_table[]; };
// Per skipping block: Chebyshev distance (in blocks) to the nearest block the transfer function
// makes visible; 0 = occupied.
layout(std430, binding = 3) readonly buffer EmptyDistance { uint empty_distance[]; };
layout(std430, binding = 4) readonly buffer RayPositions { vec2 ray_pos[]; };
// Per ray its step factor f > 0, or -f for a *marked* ray of factor f, which stops at P.eye.w
// (RenderOptions::mid_termination_alpha; the foveated fovea's outer band, 1-2.5 deg).
layout(std430, binding = 5) readonly buffer RaySteps { float ray_step[]; };
layout(std430, binding = 6) writeonly buffer RayColours { uint ray_colour[]; };
layout(rgba8, binding = 7) uniform writeonly image2D out_image;
layout(std430, binding = 8) readonly buffer RayCount { uint dispatch_x; uint dispatch_y; uint dispatch_z; uint ray_count; };
// Volume samples (transfer-function lookups) each ray took; empty-space jumps take none.
layout(std430, binding = 9) writeonly buffer RaySamples { uint ray_samples[]; };
// kColourIndex: where each ray's colour goes (the foveated renderer's mask ray index).
layout(std430, binding = 10) readonly buffer ColourIndex { uint colour_index[]; };

float scalar(vec4 v) {
  return clamp(v.r * P.value_map.x + P.value_map.y, 0.0, 1.0);
}

vec4 classify(float s) {
  float x = s * 255.0;
  int i = min(int(x), 254);
  return mix(tf_table[i], tf_table[i + 1], x - float(i));
}

void main() {
  uint flags = uint(P.viewport.w);
  int width = P.viewport.x;
  int height = P.viewport.y;
  vec2 ppos;
  ivec2 pixel;
  uint ray;
  if ((flags & kDense) != 0u) {
    uint lid = gl_LocalInvocationID.x;
    // Eight consecutive invocations (one SIMD vector on lavapipe's 256-bit lanes) take a 4x2
    // pixel block rather than a row of 8: squarer bundles have more alike ray lengths, so fewer
    // lanes idle while the longest ray of the bundle finishes (~10% less CPU time per frame).
    pixel = ivec2(gl_WorkGroupID.xy * 8u + uvec2((lid & 3u) | ((lid >> 1u) & 4u), ((lid >> 2u) & 1u) | ((lid >> 3u) & 6u)));
    if (pixel.x >= width || pixel.y >= height) return;
    ppos = vec2(pixel) + 0.5;
    ray = uint(pixel.y * width + pixel.x);
  } else {
    ray = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * 64u + gl_LocalInvocationID.x;
    uint count = (flags & kCountBuffer) != 0u ? min(ray_count, uint(P.viewport.z)) : uint(P.viewport.z);
    if (ray >= count) return;
    ppos = ray_pos[ray];
    pixel = ivec2(floor(ppos));
  }
  float step_value = (flags & kStepFactors) != 0u ? ray_step[ray] : 1.0;
  float factor = max(abs(step_value), 1e-3);
  // Coarse rays (the foveated periphery's) may stop earlier: the eye cannot see the last few
  // percent of their opacity; factor-1 rays (every dense ray) keep value_map.z exactly, unless
  // the list marks them (a negative step value) and marked rays have their own threshold.
  float stop_alpha = factor > 1.0 ? P.background.w : P.value_map.z;
  if (step_value < 0.0 && P.eye.w >= 0.0) stop_alpha = P.eye.w;

  vec2 ndc = vec2(2.0 * ppos.x / float(width) - 1.0, 1.0 - 2.0 * ppos.y / float(height));
  vec3 dir = normalize(P.forward.xyz + ndc.x * P.right.xyz + ndc.y * P.up.xyz);
  vec3 eye = P.eye.xyz;
  vec3 h = P.half_extent.xyz;
  vec3 safe_dir = mix(dir, vec3(1e-12), lessThan(abs(dir), vec3(1e-12)));
  vec3 inv = 1.0 / safe_dir;
  vec3 ta = (-h - eye) * inv;
  vec3 tb = (h - eye) * inv;
  vec3 tmin = min(ta, tb);
  vec3 tmax = max(ta, tb);
  float t_near = max(max(tmin.x, tmin.y), max(tmin.z, 0.0));
  float t_far = min(min(tmax.x, tmax.y), tmax.z);

  vec4 acc = vec4(0.0);
  uint samples = 0u;
  if (t_far > t_near) {
    float base = P.half_extent.w;
    float step_len = base * P.texel.w * factor;
    float inv_base = 1.0 / base;
    float step_ratio = P.texel.w * factor;  // step_len / base, exact
    vec3 inv_size = 1.0 / (2.0 * h);
    vec3 dims = vec3(P.dims.xyz);
    vec3 voxel_world = 2.0 * h / dims;
    int k = 0;
    float t = t_near;
    while (t < t_far) {
      vec3 p = eye + t * dir;
      vec3 tc = clamp((p + h) * inv_size, vec3(0.0), vec3(1.0));
      if ((flags & kSkip) != 0u) {
        ivec3 b = min(ivec3(tc * dims) >> P.blocks.w, P.blocks.xyz - 1);
        uint d = empty_distance[(b.z * P.blocks.y + b.y) * P.blocks.x + b.x];
        if (d != 0u) {
          // Every block within d - 1 of b is empty: jump to the first sample position (on this
          // ray's step grid) past that cube of blocks.
          ivec3 r = ivec3(int(d) - 1);
          vec3 cube_min = vec3(max(b - r, ivec3(0)) * P.dims.w) * voxel_world - h;
          vec3 cube_max = min(vec3((b + r + 1) * P.dims.w), dims) * voxel_world - h;
          vec3 ea = (cube_min - eye) * inv;
          vec3 eb = (cube_max - eye) * inv;
          vec3 emax = max(ea, eb);
          float t_exit = min(min(emax.x, emax.y), emax.z);
          k = max(int(ceil((t_exit - t_near) / step_len)), k + 1);
          t = t_near + float(k) * step_len;
          continue;
        }
      }
      vec4 v = texture(volume_tex, tc);
      vec4 c = classify(scalar(v));
      samples += 1u;
      if (c.a > 0.0) {
        // Opacity correction to this sample's segment: the table holds alpha per base step, so a
        // full segment of a dense ray at step scale 1 (ratio exactly 1) needs no exp2/log2.
        float ratio = t_far - t >= step_len ? step_ratio : (t_far - t) * inv_base;
        float a = c.a >= 1.0 ? 1.0 : ratio == 1.0 ? c.a : 1.0 - exp2(ratio * log2(1.0 - c.a));
        vec3 rgb = c.rgb;
        if ((flags & kShading) != 0u) {
          // The trilinear blend of the eight voxels' unit gradients (world space), renormalised;
          // where they cancel (flat or noisy data) the sample stays unshaded.
          vec3 g = v.gba - P.value_map.w;
          float gg = dot(g, g);
          if (gg > 1e-6) {
            float ndl = abs(dot(g, dir)) * inversesqrt(gg);
            rgb = rgb * (P.phong.x + P.phong.y * ndl) + vec3(P.phong.z * pow(ndl, P.phong.w));
          }
        }
        acc.rgb += (1.0 - acc.a) * a * rgb;
        acc.a += (1.0 - acc.a) * a;
        if ((flags & kEarlyTerm) != 0u && acc.a > stop_alpha) break;
      }
      k += 1;
      t = t_near + float(k) * step_len;
    }
  }
  vec4 outc = clamp(vec4(acc.rgb + (1.0 - acc.a) * P.background.rgb, acc.a), 0.0, 1.0);
  if ((flags & kDense) != 0u || (flags & kWriteImage) != 0u) {
    if (pixel.x >= 0 && pixel.y >= 0 && pixel.x < width && pixel.y < height) imageStore(out_image, pixel, outc);
  }
  if ((flags & kWriteColours) != 0u) {
    uint packed = packUnorm4x8(outc);
    uint dst = ray;
    if ((flags & kColourIndex) != 0u) {
      // Straight into the mask order the reconstruction reads (no scatter pass); a cast colour
      // equal to the not-cast sentinel moves by one step in red, as the scatter pass did.
      dst = colour_index[ray];
      if (packed == kNotCast) packed ^= 1u;
    }
    ray_colour[dst] = packed;
  }
  if ((flags & kCountSamples) != 0u) ray_samples[ray] = samples;
}
