#version 450
#extension GL_GOOGLE_include_directive : require
// Foveated reconstruction, after the coarse grid: every pixel of the exact region
// (pc.box: the whole screen without the coarse periphery, else the tiles around the gaze) from
// its natural neighbours' colours with the mask's Sibson weights (fov_reconstruct.glsl), written to
// the output image. With temporal smoothing temporal.comp does this itself (one fused pass).
layout(local_size_x = 8, local_size_y = 8) in;
#include "fov_common.glsl"
#include "fov_reconstruct.glsl"

layout(rgba8, binding = 9) uniform writeonly image2D out_image;

void main() {
  ivec2 px = pc.box.xy + ivec2(gl_GlobalInvocationID.xy);
  if (px.x >= pc.screen.x || px.y >= pc.screen.y || !exact_pixel(px)) return;
  imageStore(out_image, px, vec4(reconstruct_pixel(px)) / 255.0);
}
