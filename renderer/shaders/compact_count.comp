#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated compaction, pass 1: how many rays of each block of kBlock consecutive mask rays land
// on screen once the mask centre sits at the gaze. One invocation walks one block: no shared
// memory and no barriers, which CPU drivers (lavapipe) run far faster than a workgroup scan.
layout(local_size_x = 64) in;
#include "fov_common.glsl"

layout(std430, binding = 0) readonly buffer MaskPos { vec2 mask_pos[]; };
layout(std430, binding = 1) writeonly buffer BlockCounts { uint block_count[]; };

const uint kBlock = 256u;

void main() {
  uint b = gl_GlobalInvocationID.x;
  uint n = uint(pc.mask.z);
  uint first = b * kBlock;
  if (first >= n) return;
  uint last = min(first + kBlock, n);
  vec2 shift = vec2(pc.screen.zw - pc.screen.xy);
  vec2 size = vec2(pc.screen.xy);
  uint count = 0u;
  for (uint i = first; i < last; ++i) {
    vec2 p = mask_pos[i] + shift;
    if (p.x > 0.0 && p.y > 0.0 && p.x < size.x && p.y < size.y) ++count;
  }
  block_count[b] = count;
}
