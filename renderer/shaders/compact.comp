#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated compaction, pass 2: an exclusive scan that keeps the mask's Morton order. Group g
// starts at the sum of the counts of groups 0..g-1 (pass 1), its rays take consecutive places
// by a shared-memory scan, and every mask ray learns its place in the cast list (remap; invalid
// when off screen) so the reconstruction can find the colours of its natural neighbours. The
// last group writes the indirect dispatch for the raycaster (groups of 64 rays) and the count.
layout(local_size_x = 256) in;
#include "fov_common.glsl"

layout(std430, binding = 0) readonly buffer MaskPos { vec2 mask_pos[]; };
layout(std430, binding = 1) readonly buffer GroupCounts { uint group_count[]; };
layout(std430, binding = 2) writeonly buffer OutPos { vec2 out_pos[]; };
layout(std430, binding = 3) writeonly buffer OutStep { float out_step[]; };
layout(std430, binding = 4) writeonly buffer Remap { uint remap[]; };
layout(std430, binding = 5) writeonly buffer Count { uint dispatch_x; uint dispatch_y; uint dispatch_z; uint ray_count; };
layout(std430, binding = 6) readonly buffer StepTable { float step_table[]; };

shared uint s_scan[256];
shared uint s_base;

float step_factor_at(float ecc) {
  float x = clamp(ecc * pc.geom2.z, 0.0, pc.geom2.w - 1.0);
  int i = min(int(x), int(pc.geom2.w) - 2);
  return mix(step_table[i], step_table[i + 1], x - float(i));
}

void main() {
  uint lid = gl_LocalInvocationID.x;
  uint g = gl_WorkGroupID.x;
  // The group's base: the counts of all earlier groups, summed by the whole group.
  uint part = 0u;
  for (uint k = lid; k < g; k += 256u) part += group_count[k];
  s_scan[lid] = part;
  barrier();
  for (uint stride = 128u; stride > 0u; stride >>= 1u) {
    if (lid < stride) s_scan[lid] += s_scan[lid + stride];
    barrier();
  }
  if (lid == 0u) s_base = s_scan[0];
  barrier();

  uint i = gl_GlobalInvocationID.x;
  vec2 p = vec2(-1.0);
  bool on = false;
  if (i < uint(pc.mask.z)) {
    p = mask_pos[i] + vec2(pc.screen.zw - pc.screen.xy);
    on = p.x > 0.0 && p.y > 0.0 && p.x < float(pc.screen.x) && p.y < float(pc.screen.y);
  }
  // Inclusive Hillis-Steele scan of the on-screen flags.
  s_scan[lid] = on ? 1u : 0u;
  barrier();
  for (uint d = 1u; d < 256u; d <<= 1u) {
    uint v = lid >= d ? s_scan[lid - d] : 0u;
    barrier();
    s_scan[lid] += v;
    barrier();
  }
  uint place = s_base + s_scan[lid] - (on ? 1u : 0u);
  if (i < uint(pc.mask.z)) {
    remap[i] = on ? place : kInvalid;
    if (on) {
      out_pos[place] = p;
      float f = 1.0;
      if ((pc.bits.y & kStepFactors) != 0u) f = step_factor_at(eccentricity_deg(p, vec2(pc.screen.zw)));
      out_step[place] = f;
    }
  }
  if (g == gl_NumWorkGroups.x - 1u && lid == 255u) {
    uint total = s_base + s_scan[255];
    uint groups = (total + 63u) / 64u;
    uint gx = min(groups, 65535u);
    dispatch_x = gx;
    dispatch_y = gx > 0u ? (groups + gx - 1u) / gx : 1u;
    dispatch_z = 1u;
    ray_count = total;
  }
}
