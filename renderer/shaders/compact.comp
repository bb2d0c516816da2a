#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated compaction, pass 2: an exclusive scan that keeps the mask's Morton order. Block b
// (kBlock consecutive mask rays, one invocation) starts at the sum of the counts of blocks
// 0..b-1 (pass 1) and gives its on-screen rays consecutive places in order. Each place learns
// its mask ray (cast_index), so the raycaster writes every colour straight to its mask ray's
// slot of full_colour, where the reconstruction reads its natural neighbours; a mask ray off
// screen gets the not-cast colour here. The last block writes the indirect dispatch for the
// raycaster (groups of 64 rays) and the ray count. A ray of factor 1 at or beyond the eccentricity
// in the step table's last entry gets the step value -1: the raycaster stops such marked rays at
// RenderOptions::mid_termination_alpha (FoveatedOptions::mid_termination_from_deg; off: no
// eccentricity reaches the entry).
layout(local_size_x = 64) in;
#include "fov_common.glsl"

layout(std430, binding = 0) readonly buffer MaskPos { vec2 mask_pos[]; };
layout(std430, binding = 1) readonly buffer BlockCounts { uint block_count[]; };
layout(std430, binding = 2) writeonly buffer OutPos { vec2 out_pos[]; };
layout(std430, binding = 3) writeonly buffer OutStep { float out_step[]; };
layout(std430, binding = 4) writeonly buffer CastIndex { uint cast_index[]; };
layout(std430, binding = 5) writeonly buffer Count { uint dispatch_x; uint dispatch_y; uint dispatch_z; uint ray_count; };
layout(std430, binding = 6) readonly buffer StepTable { float step_table[]; };
layout(std430, binding = 13) writeonly buffer FullColours { uint full_colour[]; };

const uint kBlock = 256u;

float step_factor_at(float ecc) {
  float x = clamp(ecc * pc.geom2.z, 0.0, pc.geom2.w - 1.0);
  int i = min(int(x), int(pc.geom2.w) - 2);
  return mix(step_table[i], step_table[i + 1], x - float(i));
}

void main() {
  uint b = gl_GlobalInvocationID.x;
  uint n = uint(pc.mask.z);
  uint first = b * kBlock;
  if (first >= n) return;
  uint last = min(first + kBlock, n);
  uint place = 0u;
  for (uint k = 0u; k < b; ++k) place += block_count[k];
  vec2 shift = vec2(pc.screen.zw - pc.screen.xy);
  vec2 size = vec2(pc.screen.xy);
  vec2 gaze = vec2(pc.screen.zw);
  bool steps = (pc.bits.y & kStepFactors) != 0u;
  float mid_from = step_table[int(pc.geom2.w)];
  for (uint i = first; i < last; ++i) {
    vec2 p = mask_pos[i] + shift;
    if (p.x > 0.0 && p.y > 0.0 && p.x < size.x && p.y < size.y) {
      cast_index[place] = i;
      out_pos[place] = p;
      float step = 1.0;
      if (steps) {
        float e = eccentricity_deg(p, gaze);
        step = step_factor_at(e);
        if (step <= 1.0 && e >= mid_from) step = -step;
      }
      out_step[place] = step;
      ++place;
    } else {
      full_colour[i] = kNotCast;
    }
  }
  if (last == n) {
    uint groups = (place + 63u) / 64u;
    uint gx = min(groups, 65535u);
    dispatch_x = gx;
    dispatch_y = gx > 0u ? (groups + gx - 1u) / gx : 1u;
    dispatch_z = 1u;
    ray_count = place;
  }
}
