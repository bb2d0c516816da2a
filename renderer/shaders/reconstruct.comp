#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction: every screen pixel from its natural neighbours' colours with the
// mask's Sibson weights. Mask pixel = screen pixel + (W - gaze_x, H - gaze_y). Neighbours that
// were not cast (origin off screen) drop out and the remaining weights are renormalised.
// Integer arithmetic, so a constant colour reconstructs exactly. kSparse shows only the pixels
// that hold a cast ray (their own weight is 1), the background elsewhere.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"

layout(std430, binding = 4) readonly buffer Remap { uint remap[]; };
layout(std430, binding = 7) readonly buffer Neighbours { uint words[]; };
layout(std430, binding = 8) readonly buffer Colours { uint colours[]; };
layout(rgba8, binding = 9) uniform writeonly image2D out_image;

void main() {
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= pc.screen.x || px.y >= pc.screen.y) return;
  ivec2 m = px + pc.screen.xy - pc.screen.zw;
  uint slots = uint(pc.mask.w);
  uint base = (uint(m.y) * uint(pc.mask.x) + uint(m.x)) * slots;
  uint ibits = pc.bits.x;
  uint imask = ibits >= 32u ? 0xffffffffu : ((1u << ibits) - 1u);
  uint wfull = ibits >= 32u ? 0u : (0xffffffffu >> ibits);
  bool sparse = (pc.bits.y & kSparse) != 0u;
  uvec4 acc = uvec4(0u);
  uint wsum = 0u;
  vec4 result = pc.background;
  for (uint s = 0u; s < slots; ++s) {
    uint word = words[base + s];
    uint w = word >> ibits;
    if (w == 0u) continue;
    uint c = remap[word & imask];
    if (c == kInvalid) continue;
    uint col = colours[c];
    if (sparse) {
      if (w == wfull) { acc = uvec4(col & 255u, (col >> 8) & 255u, (col >> 16) & 255u, col >> 24); wsum = 1u; }
      continue;
    }
    acc += uvec4(col & 255u, (col >> 8) & 255u, (col >> 16) & 255u, col >> 24) * w;
    wsum += w;
  }
  if (wsum > 0u) result = vec4((acc + uvec4(wsum / 2u)) / uvec4(wsum)) / 255.0;
  imageStore(out_image, px, result);
}
