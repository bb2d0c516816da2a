#version 450
#extension GL_GOOGLE_include_directive : require
// The coarse periphery spread over the output image: the bilinear interpolation of the coarse
// grid (coarse.comp) with the same sample positions and edge clamping as a linear-filter blit
// (texel centres at (i + 0.5) * W / grid width), written only outside the exact region
// (exact_rows), which reconstruct/temporal write. It replaced vkCmdBlitImage, which
// lavapipe ran over every pixel of the image (the exact region too) at about the cost of the
// whole reconstruction.
//
// With a grid of exactly one point per 4 x 4 pixels (the screen a multiple of 4: the usual case;
// FoveatedRenderer sets kBlocks at creation) one invocation writes the 4 x 4 pixels that lie between two grid columns
// and two grid rows - x from 4a - 2 to 4a + 1 between columns a - 1 and a, at the fixed fractions
// 1/8, 3/8, 5/8, 7/8 - so it loads 4 grid points for 16 pixels. Otherwise one invocation per
// pixel.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"

layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(rgba8, binding = 16) uniform readonly image2D coarse_image;
// A specialisation constant, not a test of the push constants: llvmpipe runs both sides of a
// branch in lockstep, so the per-pixel path's grid loads ran beside the blocks' for every invocation.
layout(constant_id = 0) const bool kBlocks = true;


vec4 grid(ivec2 g) { return imageLoad(coarse_image, clamp(g, ivec2(0), pc.box.zw - 1)); }

void blocks() {
  ivec2 a = ivec2(gl_GlobalInvocationID.xy);
  ivec2 grid_size = pc.box.zw;
  if (a.x > grid_size.x || a.y > grid_size.y) return;
  ivec2 p0 = 4 * a - 2;
  // The whole block inside the exact region: nothing to write.
  // The block spans at most 2 x 2 tiles and the region is whole tiles: two rows decide.
  ivec2 lo = max(p0, ivec2(0)), hi = min(p0 + 3, pc.screen.xy - 1);
  ivec2 row_lo = texelFetch(exact_rows, lo.y >> 3).xy, row_hi = texelFetch(exact_rows, hi.y >> 3).xy;
  if (lo.x >= row_lo.x && hi.x < row_lo.y && lo.x >= row_hi.x && hi.x < row_hi.y) return;
  vec4 c00 = grid(a - 1), c10 = grid(ivec2(a.x, a.y - 1));
  vec4 c01 = grid(ivec2(a.x - 1, a.y)), c11 = grid(a);
  for (int j = 0; j < 4; ++j) {
    float fy = (float(j) + 0.5) * 0.25;
    vec4 left = mix(c00, c01, fy), right = mix(c10, c11, fy);
    int y = p0.y + j;
    ivec2 row = (y >> 3) == (lo.y >> 3) ? row_lo : row_hi;
    for (int i = 0; i < 4; ++i) {
      int x = p0.x + i;
      if (x < 0 || y < 0 || x >= pc.screen.x || y >= pc.screen.y || (x >= row.x && x < row.y)) continue;
      imageStore(out_image, ivec2(x, y), mix(left, right, (float(i) + 0.5) * 0.25));
    }
  }
}

void pixels() {
  ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (p.x >= pc.screen.x || p.y >= pc.screen.y || exact_pixel(p)) return;
  vec2 u = (vec2(p) + 0.5) * vec2(pc.box.zw) / vec2(pc.screen.xy) - 0.5;
  ivec2 g = ivec2(floor(u));
  vec2 f = u - vec2(g);
  vec4 top = mix(grid(g), grid(g + ivec2(1, 0)), f.x);
  vec4 bottom = mix(grid(g + ivec2(0, 1)), grid(g + ivec2(1, 1)), f.x);
  imageStore(out_image, p, mix(top, bottom, f.y));
}

void main() {
  if (kBlocks) {
    blocks();
  } else {
    pixels();
  }
}
