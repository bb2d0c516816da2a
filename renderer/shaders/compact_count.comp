#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated compaction, pass 1: how many of each group's 256 mask rays land on screen once the
// mask centre sits at the gaze.
layout(local_size_x = 256) in;
#include "fov_common.glsl"

layout(std430, binding = 0) readonly buffer MaskPos { vec2 mask_pos[]; };
layout(std430, binding = 1) writeonly buffer GroupCounts { uint group_count[]; };

shared uint s_count;

void main() {
  if (gl_LocalInvocationID.x == 0u) s_count = 0u;
  barrier();
  uint i = gl_GlobalInvocationID.x;
  if (i < uint(pc.mask.z)) {
    vec2 p = mask_pos[i] + vec2(pc.screen.zw - pc.screen.xy);
    if (p.x > 0.0 && p.y > 0.0 && p.x < float(pc.screen.x) && p.y < float(pc.screen.y)) atomicAdd(s_count, 1u);
  }
  barrier();
  if (gl_LocalInvocationID.x == 0u) group_count[gl_WorkGroupID.x] = s_count;
}
