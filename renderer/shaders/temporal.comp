#version 450
#extension GL_GOOGLE_include_directive : require
// Reconstruction and temporal smoothing of the exact region (pc.box) in one pass: every pixel from
// its natural neighbours (fov_reconstruct.glsl, as reconstruct.comp), then the mean of the last
// n (<= 8) reconstructed frames, from a ring of frames and a running per-pixel sum (16 bits per channel),
// so each pixel costs one ring read and write whatever n is. Inside the fovea the current frame
// is shown unchanged; over one degree beyond its edge the mean blends in. The host resets the
// history (bits.z = 0) while the camera or the transfer function changes and on a saccade.
// The exact region follows the gaze, so an 8x8 tile may have been coarse in the last frames:
// each tile keeps (frame serial, frames of history) in two alternating slots, and a tile whose
// last entry is not from the previous frame starts its history again. Writes the output image.
// One pass instead of reconstruct.comp writing a per-pixel buffer that this pass read back: on
// llvmpipe a storage buffer is loaded and stored lane by lane, so the round trip and the second
// dispatch cost about as much as the smoothing itself.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"
#include "fov_reconstruct.glsl"

layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(std430, binding = 10) buffer Ring { uint ring[]; };
layout(std430, binding = 11) buffer Sums { uvec2 sums[]; };
layout(std430, binding = 17) buffer TileHistory { uvec2 tile_history[]; };
// The same three buffers read back through texel buffers: llvmpipe loads a storage buffer lane by
// lane (a bounds branch per lane and component), a texel buffer with one vector gather.
layout(binding = 19) uniform usamplerBuffer ring_in;
layout(binding = 20) uniform usamplerBuffer sums_in;
layout(binding = 21) uniform usamplerBuffer tile_history_in;

void main() {
  ivec2 px = pc.box.xy + ivec2(gl_GlobalInvocationID.xy);
  // Tiles of the box beyond the exact region (its corners) are the upsampling's; they write no
  // history entry, so they start again when they join.
  if (px.x >= pc.screen.x || px.y >= pc.screen.y || !exact_pixel(px)) return;
  uint tiles_x = (uint(pc.screen.x) + 7u) / 8u;
  uint tiles = tiles_x * ((uint(pc.screen.y) + 7u) / 8u);
  uint tile = uint(px.y / 8) * tiles_x + uint(px.x / 8);
  uint frame = pc.frame.x;
  uvec2 last = texelFetch(tile_history_in, int(((frame + 1u) & 1u) * tiles + tile)).xy;
  uint history = last.x == frame - 1u ? min(last.y, pc.bits.z) : 0u;
  if (gl_LocalInvocationIndex == 0u) tile_history[(frame & 1u) * tiles + tile] = uvec2(frame, min(history + 1u, kFrames));

  uint pixel = uint(px.y) * uint(pc.screen.x) + uint(px.x);
  uint npix = uint(pc.screen.x) * uint(pc.screen.y);
  uvec4 c = reconstruct_pixel(px);
  uint packed = pack_rgba8(c);
  uint slot = pc.bits.w;
  uvec4 sum = c;
  if (history > 0u) {
    uvec2 s = texelFetch(sums_in, int(pixel)).xy;
    sum += uvec4(s.x & 0xffffu, s.x >> 16, s.y & 0xffffu, s.y >> 16);
    if (history >= kFrames) sum -= unpack_rgba8(texelFetch(ring_in, int(slot * npix + pixel)).r);
  }
  ring[slot * npix + pixel] = packed;
  sums[pixel] = uvec2(sum.r | (sum.g << 16), sum.b | (sum.a << 16));
  uint n = min(history + 1u, kFrames);
  vec4 cur = vec4(c) / 255.0;
  float t = 0.0;
  if (n > 1u) t = clamp(eccentricity_deg(vec2(px) + 0.5, vec2(pc.screen.zw)) - pc.geom2.y, 0.0, 1.0);
  vec4 mean = vec4(mean_of(sum, n)) / 255.0;
  imageStore(out_image, px, t > 0.0 ? mix(cur, mean, t) : cur);
}
