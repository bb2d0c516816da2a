// Shared by the foveated passes (compact_count, compact, coarse, reconstruct, temporal, upsample):
// the push constants and the display geometry. Keep in step with FoveatedPush in
// src/foveated.cpp.
layout(push_constant) uniform Push {
  ivec4 screen;     // width, height, gaze x, gaze y (integer pixels; the mask centre's screen position)
  ivec4 mask;       // mask width, mask height, mask rays, natural neighbours a pixel keeps (1..8)
  uvec4 bits;       // index bits, flags, frames in the history before this one, ring slot written now
  vec4 geom;        // display: viewport origin - display centre (x, y, pixels), pitch x, pitch y (m)
  vec4 geom2;       // eye distance (m), fovea radius (deg), step table entries per degree, table size
  vec4 background;  // rgba of pixels no cast ray reaches
  ivec4 box;        // the exact (fine) region: first pixel x, y (multiples of 8); coarse grid width, height
  uvec4 frame;      // frame serial number (tile histories), coarse grid step (pixels), exact region end x, y
} pc;

const uint kStepFactors = 1u;  // compaction: per-ray step factor from the acuity table
const uint kSparse = 2u;       // reconstruction: show only the cast samples
const uint kTemporal = 8u;     // coarse pass: average over the history too
const uint kNotCast = 0x00ff00ffu;  // full_colour of a ray that was not cast (magenta, alpha 0)
const uint kFrames = 8u;            // temporal ring length (kTemporalFrames)

// Per row of 8x8 tiles the exact region's pixels [x0, x1) (FoveatedRenderer exact_rows_for): the
// tiles that may hold a pixel within coarse_from_deg of the gaze, a convex region, so contiguous.
// A texel buffer: llvmpipe gathers it as a vector, where a storage buffer is read lane by lane.
layout(binding = 18) uniform isamplerBuffer exact_rows;
bool exact_pixel(ivec2 p) {
  ivec2 r = texelFetch(exact_rows, p.y >> 3).xy;
  return p.x >= r.x && p.x < r.y;
}

vec3 eye_to(vec2 p) { return vec3((p.x + pc.geom.x) * pc.geom.z, (p.y + pc.geom.y) * pc.geom.w, pc.geom2.x); }

// Visual angle (degrees) between screen points p and g, as foveation::View::eccentricity_deg.
float eccentricity_deg(vec2 p, vec2 g) {
  vec3 a = eye_to(p), b = eye_to(g);
  return degrees(atan(length(cross(a, b)), dot(a, b)));
}

uvec4 unpack_rgba8(uint v) { return uvec4(v & 255u, (v >> 8) & 255u, (v >> 16) & 255u, v >> 24); }
uint pack_rgba8(uvec4 c) { return c.r | (c.g << 8) | (c.b << 16) | (c.a << 24); }
