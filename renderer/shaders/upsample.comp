#version 450
#extension GL_GOOGLE_include_directive : require
// The coarse periphery spread over the output image: the bilinear interpolation of the coarse
// grid (coarse.comp) with the same sample positions and edge clamping as a linear-filter blit
// (texel centres at (i + 0.5) * W / grid width), written only outside the exact region
// (exact_rows), which reconstruct/temporal write. It replaced vkCmdBlitImage, which
// lavapipe ran over every pixel of the image (the exact region too) at about the cost of the
// whole reconstruction.
//
// With a grid of exactly one point per s x s pixels (s = kBlockStep, 4 or 8: the screen a
// multiple of s, the usual case; FoveatedRenderer picks the pipeline per frame) one invocation
// writes the s x s pixels that lie between two grid columns and two grid rows - x from
// s a - s/2 to s a + s/2 - 1 between columns a - 1 and a, at the fixed fractions (i + 0.5) / s -
// so it loads 4 grid points for s^2 pixels. Otherwise (kBlockStep 0) one invocation per pixel.
//
// The 8-pixel grid (pc.frame.y == 8, where the mask is at its density floor: rays about 11 px
// apart) is interpolated with Catmull-Rom cubics instead (the 4 x 4 grid points around the
// pixel, edges clamped), which pass through the grid points like the bilinear filter but follow
// the natural-neighbour interpolant between them more closely: bilinear from 8 px cost peripheral
// SSIM that the 4-pixel grid did not (docs/FOVEATED.md).
// Where all 16 grid points around a block are one colour (the background) the block is stored
// as that colour without the interpolation (see below).
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"

layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(rgba8, binding = 16) uniform readonly image2D coarse_image;
// A specialisation constant, not a test of the push constants: llvmpipe runs both sides of a
// branch in lockstep, so the per-pixel path's grid loads ran beside the blocks' for every
// invocation; a constant block size also lets the loops below unroll.
layout(constant_id = 0) const int kBlockStep = 4;
// Per block of the 8-pixel path, (packed colour, 1) when at the end of the last frame that ran this
// pipeline all the block's pixels held that one colour (and none was the exact region's), else
// (_, 0). The host clears it whenever a frame wrote the image otherwise (FoveatedRenderer,
// block_colours_valid).
layout(std430, binding = 22) buffer BlockColours { uvec2 block_colour[]; };


vec4 grid(ivec2 g) { return imageLoad(coarse_image, clamp(g, ivec2(0), pc.box.zw - 1)); }

// Catmull-Rom weights of the grid points at -1, 0, 1, 2 for a position t in [0, 1) between 0 and 1.
vec4 cubic_weights(float t) {
  float t2 = t * t, t3 = t2 * t;
  return 0.5 * vec4(-t3 + 2.0 * t2 - t, 3.0 * t3 - 5.0 * t2 + 2.0, -3.0 * t3 + 4.0 * t2 + t, t3 - t2);
}

bool cubic() { return pc.frame.y == 8u; }

// Whether pixel (x, y) is on the screen: a test only the blocks along the screen's edges make.
bool on_screen(int x, int y) { return uint(x) < uint(pc.screen.x) && uint(y) < uint(pc.screen.y); }

void blocks() {
  ivec2 a = ivec2(gl_GlobalInvocationID.xy);
  ivec2 grid_size = pc.box.zw;
  if (a.x > grid_size.x || a.y > grid_size.y) return;
  ivec2 p0 = kBlockStep * a - kBlockStep / 2;
  // The whole block inside the exact region: nothing to write.
  // The block (at most 8 x 8) spans at most 2 x 2 tiles and the region is whole tiles: two rows decide.
  ivec2 lo = max(p0, ivec2(0)), hi = min(p0 + kBlockStep - 1, pc.screen.xy - 1);
  ivec2 row_lo = texelFetch(exact_rows, lo.y >> 3).xy, row_hi = texelFetch(exact_rows, hi.y >> 3).xy;
  const uint block = uint(a.y) * uint(grid_size.x + 1) + uint(a.x);
  if (lo.x >= row_lo.x && hi.x < row_lo.y && lo.x >= row_hi.x && hi.x < row_hi.y) {
    if (kBlockStep == 8) block_colour[block] = uvec2(0u);  // the exact region's pass writes it
    return;
  }
  const float inv = 1.0 / float(kBlockStep);
  if (kBlockStep == 8) {
    // Catmull-Rom over grid columns a - 2 .. a + 1 and rows a - 2 .. a + 1.
    vec4 g[4][4];
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) g[r][k] = grid(a + ivec2(k - 2, r - 2));
    // The same fractions in both axes: one set of weights for the whole block.
    vec4 w[8];  // kBlockStep == 8 here (a spec-constant size would be 0 in the per-pixel pipeline)
    for (int i = 0; i < kBlockStep; ++i) w[i] = cubic_weights((float(i) + 0.5) * inv);
    // All 16 grid points one colour (the background, where every ray around missed the data):
    // the cubic is that colour (its weights sum to 1), so the block is stored without the
    // interpolation. The choice is a loop's trip count, not an if: llvmpipe runs both sides of
    // an if for every lane but leaves a loop once no lane is left in it, so a SIMD row of flat
    // blocks (the background is large and contiguous) skips the interpolation's loop.
    bool one_colour = true;
    for (int r = 0; r < 4; ++r)
      for (int k = 0; k < 4; ++k) one_colour = one_colour && g[r][k] == g[1][1];
    // A one-colour block whose pixels already hold that colour from the last frame (the
    // background, where neither the data nor the exact region came or went) is not written again:
    // the stores were most of this pass's time (docs/FOVEATED.md, session 11). The block's pixels
    // in the exact region, if any, are that pass's, so such a block is not kept for the next frame.
    const bool touches_exact = (lo.x < row_lo.y && hi.x >= row_lo.x) || (lo.x < row_hi.y && hi.x >= row_hi.x);
    const uint packed = packUnorm4x8(g[1][1]);
    const uvec2 last = block_colour[block];
    const bool kept = one_colour && last.y != 0u && last.x == packed;
    block_colour[block] = uvec2(packed, one_colour && !touches_exact ? 1u : 0u);
    const int cubic_rows = one_colour ? 0 : kBlockStep;
    const int flat_rows = one_colour && !kept ? kBlockStep : 0;
    vec4 flat_colour = g[1][1];
    for (int j = 0; j < flat_rows; ++j) {
      int y = p0.y + j;
      for (int i = 0; i < kBlockStep; ++i) {
        int x = p0.x + i;
        if (!on_screen(x, y)) continue;
        imageStore(out_image, ivec2(x, y), flat_colour);
      }
    }
    for (int j = 0; j < cubic_rows; ++j) {
      vec4 wy = w[j];
      vec4 col[4];
      for (int k = 0; k < 4; ++k) col[k] = wy.x * g[0][k] + wy.y * g[1][k] + wy.z * g[2][k] + wy.w * g[3][k];
      int y = p0.y + j;
      for (int i = 0; i < kBlockStep; ++i) {
        int x = p0.x + i;
        if (!on_screen(x, y)) continue;
        vec4 wx = w[i];
        imageStore(out_image, ivec2(x, y), wx.x * col[0] + wx.y * col[1] + wx.z * col[2] + wx.w * col[3]);
      }
    }
    return;
  }
  vec4 c00 = grid(a - 1), c10 = grid(ivec2(a.x, a.y - 1));
  vec4 c01 = grid(ivec2(a.x - 1, a.y)), c11 = grid(a);
  for (int j = 0; j < kBlockStep; ++j) {
    float fy = (float(j) + 0.5) * inv;
    vec4 left = mix(c00, c01, fy), right = mix(c10, c11, fy);
    int y = p0.y + j;
    ivec2 row = (y >> 3) == (lo.y >> 3) ? row_lo : row_hi;
    for (int i = 0; i < kBlockStep; ++i) {
      int x = p0.x + i;
      if (x < 0 || y < 0 || x >= pc.screen.x || y >= pc.screen.y || (x >= row.x && x < row.y)) continue;
      imageStore(out_image, ivec2(x, y), mix(left, right, (float(i) + 0.5) * inv));
    }
  }
}

void pixels() {
  ivec2 p = ivec2(gl_GlobalInvocationID.xy);
  if (p.x >= pc.screen.x || p.y >= pc.screen.y || exact_pixel(p)) return;
  vec2 u = (vec2(p) + 0.5) * vec2(pc.box.zw) / vec2(pc.screen.xy) - 0.5;
  ivec2 g = ivec2(floor(u));
  vec2 f = u - vec2(g);
  // A push-constant test: llvmpipe runs both sides here, but only screens that are not a multiple
  // of the step take this path.
  if (cubic()) {
    vec4 wx = cubic_weights(f.x), wy = cubic_weights(f.y);
    vec4 c = vec4(0.0);
    for (int r = 0; r < 4; ++r) {
      vec4 line = wx.x * grid(g + ivec2(-1, r - 1)) + wx.y * grid(g + ivec2(0, r - 1)) + wx.z * grid(g + ivec2(1, r - 1)) +
                  wx.w * grid(g + ivec2(2, r - 1));
      c += wy[r] * line;
    }
    imageStore(out_image, p, clamp(c, 0.0, 1.0));
    return;
  }
  vec4 top = mix(grid(g), grid(g + ivec2(1, 0)), f.x);
  vec4 bottom = mix(grid(g + ivec2(0, 1)), grid(g + ivec2(1, 1)), f.x);
  imageStore(out_image, p, mix(top, bottom, f.y));
}

void main() {
  if (kBlockStep > 0) {
    blocks();
  } else {
    pixels();
  }
}
