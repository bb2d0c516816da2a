#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction, step 2: every screen pixel from its natural neighbours' colours with
// the mask's Sibson weights. Mask pixel = screen pixel + (W - gaze_x, H - gaze_y). Neighbours
// that were not cast (origin off screen) drop out and the remaining weights are renormalised.
// Integer arithmetic, so a constant colour reconstructs exactly. The host packs each pixel's
// used slots first and pads the slots to a multiple of 4, so the words come four at a time and
// the loop stops at the first empty quad. kSparse shows only the pixels that hold a cast ray
// (their own weight is 1), the background elsewhere. With kToBuffer the result goes to
// `current` (packed RGBA8) for the temporal pass, else to the output image.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"

layout(std430, binding = 7) readonly buffer Neighbours { uvec4 words[]; };
layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(std430, binding = 12) writeonly buffer Current { uint current[]; };
layout(std430, binding = 13) readonly buffer FullColours { uint full_colour[]; };

uvec4 acc = uvec4(0u);
uint wsum = 0u;

void add(uint word, uint ibits, uint imask, uint wfull, bool sparse) {
  uint w = word >> ibits;
  if (w == 0u) return;
  uint col = full_colour[word & imask];
  if (col == kNotCast) return;
  uvec4 v = uvec4(col & 255u, (col >> 8) & 255u, (col >> 16) & 255u, col >> 24);
  if (sparse) {
    if (w == wfull) { acc = v; wsum = 1u; }
    return;
  }
  acc += v * w;
  wsum += w;
}

void main() {
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= pc.screen.x || px.y >= pc.screen.y) return;
  ivec2 m = px + pc.screen.xy - pc.screen.zw;
  uint quads = uint(pc.mask.w) / 4u;
  uint base = (uint(m.y) * uint(pc.mask.x) + uint(m.x)) * quads;
  uint ibits = pc.bits.x;
  uint imask = ibits >= 32u ? 0xffffffffu : ((1u << ibits) - 1u);
  uint wfull = ibits >= 32u ? 0u : (0xffffffffu >> ibits);
  bool sparse = (pc.bits.y & kSparse) != 0u;
  for (uint q = 0u; q < quads; ++q) {
    uvec4 w4 = words[base + q];
    if (w4.x == 0u) break;
    add(w4.x, ibits, imask, wfull, sparse);
    add(w4.y, ibits, imask, wfull, sparse);
    add(w4.z, ibits, imask, wfull, sparse);
    add(w4.w, ibits, imask, wfull, sparse);
  }
  uvec4 c8 = wsum > 0u ? (acc + uvec4(wsum / 2u)) / uvec4(wsum) : uvec4(round(pc.background * 255.0));
  if ((pc.bits.y & kToBuffer) != 0u) {
    current[uint(px.y) * uint(pc.screen.x) + uint(px.x)] = c8.r | (c8.g << 8) | (c8.b << 16) | (c8.a << 24);
  } else {
    imageStore(out_image, px, vec4(c8) / 255.0);
  }
}
