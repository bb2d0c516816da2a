#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction, step 1: the cast rays' colours (in cast order) moved to their mask
// ray's index, so the reconstruction reads one colour per neighbour without an indirection.
// Rays that were not cast get kNotCast; a cast colour that happens to equal it is moved by one
// step in its red channel (it cannot occur over a black background: alpha 0 with colour).
layout(local_size_x = 64) in;
#include "fov_common.glsl"

layout(std430, binding = 4) readonly buffer Remap { uint remap[]; };
layout(std430, binding = 8) readonly buffer Colours { uint colours[]; };
layout(std430, binding = 13) writeonly buffer FullColours { uint full_colour[]; };

void main() {
  uint i = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
  if (i >= uint(pc.mask.z)) return;
  uint c = remap[i];
  uint col = kNotCast;
  if (c != kInvalid) {
    col = colours[c];
    if (col == kNotCast) col ^= 1u;
  }
  full_colour[i] = col;
}
