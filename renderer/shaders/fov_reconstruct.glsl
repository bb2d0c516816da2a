// The natural-neighbour reconstruction of one screen pixel (coarse.comp and reconstruct.comp).
// Mask pixel = screen pixel + (W - gaze_x, H - gaze_y). Neighbours that were not cast (origin off
// screen) drop out and the remaining weights are renormalised. Integer weights, so a constant
// colour reconstructs exactly. A pixel keeps its largest pc.mask.w (FoveatedRenderer's
// reconstruction slots, 4 by default) weights: `words` holds up to 4 of them, `words_far` the
// next 4, read when it keeps more or when none of the kept neighbours was cast (then the further
// ones stand in). Words and colours are read through texel buffers (vector gathers on llvmpipe,
// where a storage buffer is read lane by lane). Needs fov_common.glsl.
layout(binding = 7) uniform usamplerBuffer words;
layout(binding = 14) uniform usamplerBuffer full_colour;
layout(binding = 15) uniform usamplerBuffer words_far;
// False in the pipelines the host dispatches only over pixels far enough from the screen's edges
// that a kept neighbour is always cast (FoveatedRenderer's edge_margin) with at most 4 slots:
// there the far words are never needed, and llvmpipe, whose lanes run in lockstep, would
// otherwise fetch them for every pixel.
layout(constant_id = 0) const bool kFarWords = true;

// Branch-free (llvmpipe runs the lanes of a SIMD row in lockstep, so a branch costs both paths):
// an empty slot has weight 0, a neighbour that was not cast gets weight 0.
void add_neighbour(uint word, uint col, uint ibits, inout uvec4 acc, inout uint wsum) {
  uint w = col == kNotCast ? 0u : word >> ibits;
  acc += unpack_rgba8(col) * w;
  wsum += w;
}

uint colour_of(uint word, uint imask) { return texelFetch(full_colour, int(word & imask)).r; }

// The rounded mean (sum + n / 2) / n of n <= 8 frames' colours (sum <= 8 x 255), exactly as the
// integer division, in floats: llvmpipe has no SIMD integer division and ran it lane by lane and
// channel by channel (32 scalar divisions per SIMD row). Exact: the quotient's fraction is a
// multiple of 1/n, and the 0.5 / n added keeps it at least 1/(2n) >= 1/16 from the next integer
// below and above, far more than the float error (a few 2^-24 relative at values < 2^11).
uvec4 mean_of(uvec4 sum, uint n) {
  return uvec4((vec4(sum + uvec4(n >> 1)) + 0.5) * (1.0 / float(n)));
}

// RGBA8 of screen pixel px; kSparse shows only the pixels that hold a cast ray (their own weight
// is the full weight), the background elsewhere. The sparse view reuses the first slot's word and
// colour rather than fetching them in a branch of its own: llvmpipe ran that branch's two gathers
// for every pixel of every pass, the sparse view or not.
uvec4 reconstruct_pixel(ivec2 px) {
  ivec2 m = px + pc.screen.xy - pc.screen.zw;
  uint pixel = uint(m.y) * uint(pc.mask.x) + uint(m.x);
  uint ibits = pc.bits.x;
  uint imask = ibits >= 32u ? 0xffffffffu : ((1u << ibits) - 1u);
  uvec4 acc = uvec4(0u);
  uint wsum = 0u;
  uvec4 near = texelFetch(words, int(pixel));
  uint c0 = colour_of(near.x, imask);
  add_neighbour(near.x, c0, ibits, acc, wsum);
  add_neighbour(near.y, colour_of(near.y, imask), ibits, acc, wsum);
  add_neighbour(near.z, colour_of(near.z, imask), ibits, acc, wsum);
  add_neighbour(near.w, colour_of(near.w, imask), ibits, acc, wsum);
  const bool sparse = (pc.bits.y & kSparse) != 0u;
  // A loop of 0 or 1 trips, not an if: llvmpipe runs an if's body for every SIMD row, but skips
  // a loop that no lane of the row enters, so away from the screen's edges the far words are not
  // fetched (the coarse grid runs this pipeline over all its points in one dispatch).
  for (uint once = (kFarWords && !sparse && (pc.mask.w > 4 || wsum == 0u)) ? 0u : 1u; once < 1u; ++once) {
    uvec4 far = texelFetch(words_far, int(pixel));
    add_neighbour(far.x, colour_of(far.x, imask), ibits, acc, wsum);
    add_neighbour(far.y, colour_of(far.y, imask), ibits, acc, wsum);
    add_neighbour(far.z, colour_of(far.z, imask), ibits, acc, wsum);
    add_neighbour(far.w, colour_of(far.w, imask), ibits, acc, wsum);
  }
  if (sparse) {
    uint wfull = ibits >= 32u ? 0u : (0xffffffffu >> ibits);
    bool own = (near.x >> ibits) == wfull && c0 != kNotCast;
    acc = own ? unpack_rgba8(c0) : uvec4(0u);
    wsum = own ? 1u : 0u;
  }
  // Float division: integer division has no SIMD instruction and is scalarised per lane. A
  // constant colour still comes back exactly (acc = c * wsum; the relative error of the float
  // quotient, about 2^-23, cannot move c across a rounding boundary).
  return wsum > 0u ? uvec4(floor(vec4(acc) * (1.0 / float(wsum)) + 0.5)) : uvec4(round(pc.background * 255.0));
}
