#pragma once
// A small CPU raycaster that follows shaders/raycast.comp step by step (camera rays from its own
// view and projection matrices, derived from Camera's parameters and not from Camera's code; box
// intersection, sample positions, trilinear filtering with clamp-to-edge, transfer-function
// table interpolation, opacity correction, Phong from per-voxel gradients (central differences,
// quantized to unit vectors as the volume texture stores them, blended trilinearly), compositing). It
// skips no space: it is the ground truth the GPU image is held to. It terminates a ray early only
// when o.early_termination says so, by the shader's rule: once the accumulated alpha exceeds
// o.termination_alpha, or o.coarse_termination_alpha (when not negative) for a step factor above 1,
// or o.mid_termination_alpha (when not negative) for a marked ray (a negative step value -f: factor f).
#include <array>

#include "gazecast/common/image.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"

namespace gazecast::renderer::testing {

// Colour over the background and accumulated opacity of one ray, in [0, 1].
std::array<double, 4> reference_ray(const Volume& v, const TransferFunction& tf, const Camera& cam, double px,
                                    double py, int width, int height, const RenderOptions& o, double step_value = 1.0);

ImageRGBA8 reference_image(const Volume& v, const TransferFunction& tf, const Camera& cam, int width, int height,
                           const RenderOptions& o);

// Length of the ray through pixel position (px, py) inside the volume box.
double path_length_in_box(const Volume& v, const Camera& cam, double px, double py, int width, int height);

// PSNR over all four channels, in dB (infinity for identical images).
double psnr(const ImageRGBA8& a, const ImageRGBA8& b);
int max_channel_difference(const ImageRGBA8& a, const ImageRGBA8& b);

}  // namespace gazecast::renderer::testing
