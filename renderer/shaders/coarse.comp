#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction of the far periphery on a coarse grid (every pc.frame.y pixels in each
// axis): the natural-neighbour colour at one pixel per grid cell and, with kTemporal, its mean
// over the history (a ring and running sums after the full-resolution ones in the same
// buffers). upsample.comp then spreads the grid bilinearly over the pixels outside the exact
// region around the gaze. Out there the mask has about one ray per
// 16 x 16 pixels, so its interpolant hardly changes within a cell; grid point i samples pixel
// floor((i + 0.5) * W / grid width), half a pixel beside the upsampling's texel centre.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"
#include "fov_reconstruct.glsl"

layout(std430, binding = 10) buffer Ring { uint ring[]; };
layout(std430, binding = 11) buffer Sums { uvec2 sums[]; };
// Read back through texel buffers (vector gathers on llvmpipe; see temporal.comp).
layout(binding = 19) uniform usamplerBuffer ring_in;
layout(binding = 20) uniform usamplerBuffer sums_in;
layout(rgba8, binding = 16) uniform writeonly image2D coarse_image;

void main() {
  ivec2 cg = pc.box.xy + ivec2(gl_GlobalInvocationID.xy);  // box.xy: this dispatch's first grid point
  ivec2 size = pc.box.zw;
  if (cg.x >= size.x || cg.y >= size.y) return;
  ivec2 px = min(ivec2((vec2(cg) + 0.5) * vec2(pc.screen.xy) / vec2(size)), pc.screen.xy - 1);
  uvec4 c = reconstruct_pixel(px);
  if ((pc.bits.y & kTemporal) != 0u) {
    uint npix = uint(pc.screen.x) * uint(pc.screen.y);
    uint ncoarse = uint(size.x) * uint(size.y);
    uint ci = uint(cg.y) * uint(size.x) + uint(cg.x);
    uint history = pc.bits.z;
    uint at = kFrames * npix + pc.bits.w * ncoarse + ci;
    uvec4 sum = c;
    if (history > 0u) {
      uvec2 s = texelFetch(sums_in, int(npix + ci)).xy;
      sum += uvec4(s.x & 0xffffu, s.x >> 16, s.y & 0xffffu, s.y >> 16);
      if (history >= kFrames) sum -= unpack_rgba8(texelFetch(ring_in, int(at)).r);
    }
    ring[at] = pack_rgba8(c);
    sums[npix + ci] = uvec2(sum.r | (sum.g << 16), sum.b | (sum.a << 16));
    uint n = min(history + 1u, kFrames);
    c = mean_of(sum, n);
  }
  imageStore(coarse_image, cg, vec4(c) / 255.0);
}
