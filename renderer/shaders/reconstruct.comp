#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction, step 2: every screen pixel from its natural neighbours' colours with
// the mask's Sibson weights. Mask pixel = screen pixel + (W - gaze_x, H - gaze_y). Neighbours
// that were not cast (origin off screen) drop out and the remaining weights are renormalised.
// Integer weights, so a constant colour reconstructs exactly. A pixel keeps its largest
// pc.mask.w (FoveatedRenderer's reconstruction slots, 4 by default) weights: `words` holds up to
// 4 of them, `words_far` the next 4, read when it keeps more or when none of the kept
// neighbours was cast (then the further ones stand in). Words and colours are read through
// texel buffers (vector gathers on llvmpipe, where a storage buffer is read lane by lane). kSparse shows only the pixels that
// hold a cast ray (their own weight is 1), the background elsewhere. With kToBuffer the result
// goes to `current` (packed RGBA8) for the temporal pass, else to the output image.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"

layout(binding = 7) uniform usamplerBuffer words;
layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(std430, binding = 12) writeonly buffer Current { uint current[]; };
layout(binding = 14) uniform usamplerBuffer full_colour;
layout(binding = 15) uniform usamplerBuffer words_far;

uvec4 acc = uvec4(0u);
uint wsum = 0u;

// Branch-free (llvmpipe runs the lanes of a SIMD row in lockstep, so a branch costs both paths):
// an empty slot has weight 0, a neighbour that was not cast gets weight 0.
void add(uint word, uint ibits, uint imask) {
  uint col = texelFetch(full_colour, int(word & imask)).r;
  uint w = col == kNotCast ? 0u : word >> ibits;
  acc += uvec4(col & 255u, (col >> 8) & 255u, (col >> 16) & 255u, col >> 24) * w;
  wsum += w;
}

void main() {
  ivec2 px = ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= pc.screen.x || px.y >= pc.screen.y) return;
  ivec2 m = px + pc.screen.xy - pc.screen.zw;
  uint pixel = uint(m.y) * uint(pc.mask.x) + uint(m.x);
  uint ibits = pc.bits.x;
  uint imask = ibits >= 32u ? 0xffffffffu : ((1u << ibits) - 1u);
  if ((pc.bits.y & kSparse) != 0u) {
    // Only a pixel holding a cast ray (one slot with the full weight) shows its colour.
    uint word = texelFetch(words, int(pixel)).x;
    uint wfull = ibits >= 32u ? 0u : (0xffffffffu >> ibits);
    uint col = texelFetch(full_colour, int(word & imask)).r;
    if ((word >> ibits) == wfull && col != kNotCast) {
      acc = uvec4(col & 255u, (col >> 8) & 255u, (col >> 16) & 255u, col >> 24);
      wsum = 1u;
    }
  } else {
    uvec4 near = texelFetch(words, int(pixel));
    add(near.x, ibits, imask);
    add(near.y, ibits, imask);
    add(near.z, ibits, imask);
    add(near.w, ibits, imask);
    if (pc.mask.w > 4 || wsum == 0u) {
      uvec4 far = texelFetch(words_far, int(pixel));
      add(far.x, ibits, imask);
      add(far.y, ibits, imask);
      add(far.z, ibits, imask);
      add(far.w, ibits, imask);
    }
  }
  // Float division: integer division has no SIMD instruction and is scalarised per lane. A
  // constant colour still comes back exactly (acc = c * wsum; the relative error of the float
  // quotient, about 2^-23, cannot move c across a rounding boundary).
  uvec4 c8 = wsum > 0u ? uvec4(floor(vec4(acc) * (1.0 / float(wsum)) + 0.5)) : uvec4(round(pc.background * 255.0));
  if ((pc.bits.y & kToBuffer) != 0u) {
    current[uint(px.y) * uint(pc.screen.x) + uint(px.x)] = c8.r | (c8.g << 8) | (c8.b << 16) | (c8.a << 24);
  } else {
    imageStore(out_image, px, vec4(c8) / 255.0);
  }
}
