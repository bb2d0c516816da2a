#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction, step 3 (after scatter and coarse): every pixel of the exact region
// (pc.box: the whole screen without the coarse periphery, else the tiles around the gaze) from
// its natural neighbours' colours with the mask's Sibson weights (fov_reconstruct.glsl). With
// kToBuffer the result goes to `current` (packed RGBA8) for the temporal pass, else to the
// output image.
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"
#include "fov_reconstruct.glsl"

layout(rgba8, binding = 9) uniform writeonly image2D out_image;
layout(std430, binding = 12) writeonly buffer Current { uint current[]; };

void main() {
  ivec2 px = pc.box.xy + ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= pc.screen.x || px.y >= pc.screen.y) return;
  uvec4 c8 = reconstruct_pixel(px);
  if ((pc.bits.y & kToBuffer) != 0u) {
    current[uint(px.y) * uint(pc.screen.x) + uint(px.x)] = pack_rgba8(c8);
  } else {
    imageStore(out_image, px, vec4(c8) / 255.0);
  }
}
