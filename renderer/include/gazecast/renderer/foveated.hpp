#pragma once
// The foveated frame (issue 8, METHOD.md section 3): a sampling mask (stippling::SamplingMask)
// in GPU buffers, shifted every frame so its dense centre sits under the gaze.
//
// One frame, recorded into one command buffer:
//   1. compaction (two dispatches): the mask rays whose origins land on screen, in the mask's
//      Morton order, with a step factor each from the acuity fall-off (foveation::step_factor of
//      the ray's eccentricity, tabulated); an indirect dispatch command and the ray count; and
//      for every mask ray its place in the cast list (or "not cast").
//   2. raycast: Renderer::record_rays with the indirect dispatch; the raycaster's opacity
//      correction uses each ray's real step (base * factor).
//   3. reconstruction: every pixel from its natural neighbours' colours with the mask's Sibson
//      weights (its largest kReconstructionSlots; neighbours that were not cast drop out and the
//      weights are renormalised).
//   4. temporal smoothing: the periphery is the mean of the last n <= 8 reconstructions; the
//      history restarts when the camera or the transfer function changes and on a saccade.
// Each pass is timed with GPU timestamps. Nothing is read back unless asked.
#include <vulkan/vulkan.h>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast/gaze_sim/sample.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/gpu_resources.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::renderer {

inline constexpr int kTemporalFrames = 8;

// Natural neighbours a pixel's reconstruction uses: its largest Sibson weights, renormalised.
// The stippler stores up to 8; on the default 1024x1024 mask the 4 largest leave out a mean
// 0.65% of a pixel's weight (p99 6%), and reading half the words made the pass about 40%
// cheaper on lavapipe (docs/FOVEATED.md). 8 reproduces the stored weights exactly.
inline constexpr int kReconstructionSlots = 4;

// The foveated renderer's tuned defaults (docs/FOVEATED.md, "What was tried"): steps coarsen
// beyond the fovea's edge (at least as from 0.5 deg; 1 deg before session 12), and the masks it builds cap their density at
// 2.4 samples per minimum angle of resolution (one ray per pixel within about 1.5 deg) with a
// far-periphery floor of one ray per 128 pixels. 2.4 since session 12 (2.5 before): 4.4% fewer
// rays, every guard of issue 18 kept (docs/FOVEATED.md, "Session 11: the rays").
inline constexpr double kDefaultStepStartDeg = -1.0;
inline constexpr double kDefaultStepPeripheryStartDeg = 0.5;
inline constexpr double kDefaultMarSamples = 2.4;
inline constexpr double kDefaultDensityFloor = 1.0 / 128.0;
// Pixels per coarse grid point in each axis (FoveatedOptions::coarse_step): 4 or 8. The coarse
// periphery starts where the mask has one ray per 32 pixels or fewer (rays about 5.7 px apart)
// and reaches the 1/128 floor (11.3 px apart) within about 0.1 deg beyond, so 8 (interpolated
// with Catmull-Rom cubics) serves nearly all of it; 4 (bilinear) costs 4x the grid points and
// about 0.003 more peripheral SSIM and FWQI on the Mandelbulb (docs/FOVEATED.md, session 7).
inline constexpr int kDefaultCoarseStep = 8;

// Early termination of the rays beyond the fovea's edge (step factor above 1): they stop at this
// accumulated alpha instead of render.termination_alpha (0.99). Session 10 measured it on the 16
// configurations of the render block: 2.8-10.8% fewer samples per frame, the fovea's rays
// unchanged, every quality guard of issue 18 kept (docs/FOVEATED.md, "Session 11: the rays").
inline constexpr float kDefaultCoarseTerminationAlpha = 0.95f;
// Early termination of the fovea's outer band: the rays of step factor 1 (with the default steps
// every ray within the fovea's edge) from kDefaultMidTerminationFromDeg outwards stop at this
// alpha, where issue 18 guards only the 35 dB content PSNR within 2.5 deg (40 dB within 1 deg).
// Session 12 measured it on the 16 configurations of the render block (docs/FOVEATED.md,
// "Session 12: the rays").
inline constexpr float kDefaultMidTerminationAlpha = 0.98f;
inline constexpr double kDefaultMidTerminationFromDeg = 1.0;

struct FoveatedOptions {
  // The raycaster's options (render.readback is ignored; render.coarse_termination_alpha is
  // replaced by coarse_termination_alpha below).
  RenderOptions render;
  // RenderOptions::coarse_termination_alpha for this frame's rays (negative: every ray stops at
  // render.termination_alpha). Only rays with a step factor above 1 follow it, so with
  // step_factors off, or within the fovea, nothing changes. cast_samples() (the remote path)
  // casts with it too.
  float coarse_termination_alpha = kDefaultCoarseTerminationAlpha;
  // RenderOptions::mid_termination_alpha for this frame's rays of step factor 1 at eccentricities
  // of mid_termination_from_deg or more (either negative: off, those rays stop at
  // render.termination_alpha). The compaction marks them (a negative step value), so with
  // step_factors off nothing changes. cast_samples() casts with it too.
  float mid_termination_alpha = kDefaultMidTerminationAlpha;
  double mid_termination_from_deg = kDefaultMidTerminationFromDeg;
  bool step_factors = true;   // coarser steps with eccentricity (false: the base step everywhere)
  bool temporal = true;       // average the periphery over the last kTemporalFrames frames
  bool sparse_only = false;   // show the cast samples without reconstruction (thesis fig. 6.2h)
  bool readback = false;      // copy the final image to the host
  bool count_rays = false;    // copy the number of cast rays to the host (16 bytes)
  bool timestamps = true;
  // Reconstruct and smooth the far periphery (beyond the eccentricity where the mask has one ray
  // per 32 pixels or fewer) on a grid of one point per coarse_step x coarse_step pixels, spread
  // over the image by interpolation (upsample.comp: bilinear for 4, Catmull-Rom for 8); the
  // pixels around the gaze stay exact. Off: every pixel is reconstructed exactly.
  bool coarse_periphery = true;
  // 4 or 8 (anything else: record() and reconstruct_samples() return an error). A change
  // restarts the grid's history.
  int coarse_step = kDefaultCoarseStep;
  // Where the step factors start to grow (foveation::AcuityParams::step_start_deg; negative: the
  // fovea's edge, as the mask's acuity model says). Default: the edge, so every ray within the
  // fovea takes the base step (a start at 1 deg missed issue 18's 35 dB guard within 2.5 deg on
  // the Mandelbulb; docs/FOVEATED.md).
  double step_start_deg = kDefaultStepStartDeg;
  // Beyond the fovea's edge the steps are at least what a start at this eccentricity gives
  // there (negative: no such floor; only step_start_deg's). Default 0.5 deg: just outside the
  // fovea about 2.6x the base step (1.85x from 1 deg until session 12), a quarter fewer samples
  // beyond 2.5 deg with every guard of issue 18 kept (docs/FOVEATED.md, "Session 12: the
  // periphery's settings"), while the fovea's rays are exact.
  double step_periphery_start_deg = kDefaultStepPeripheryStartDeg;
};

// What one frame needs besides the camera: the gaze (screen pixels, top-left origin; clamped
// onto the screen) and whether a saccade happened since the last frame.
struct GazeInput {
  double x_px = 0;
  double y_px = 0;
  bool saccade = false;
};

struct FoveatedStats {
  // GPU times per pass (negative when the queue cannot time).
  double compact_gpu_ms = -1;
  double raycast_gpu_ms = -1;
  double reconstruct_gpu_ms = -1;  // scatter, coarse grid; the exact region too when temporal is off
  // With temporal smoothing: the exact region's reconstruction and mean in one pass
  // (temporal.comp); 0 when the pass was not recorded.
  double temporal_gpu_ms = -1;
  double upsample_gpu_ms = -1;  // the coarse periphery's upsampling onto the output (0 when none)
  double frame_gpu_ms = -1;     // first to last timestamp of the frame
  double cpu_ms = -1;           // render(): host time from submit to fence
  std::uint32_t rays_cast = 0;  // count_rays, readback or render.count_samples only
  double samples_per_ray = -1;  // render.count_samples: mean volume samples over the rays cast
  int frames_averaged = 1;      // temporal: frames in the periphery's mean (1 = off)
  std::size_t exact_pixels = 0; // pixels of the exact region (the rest shows the coarse grid)
  int gaze_x = 0, gaze_y = 0;   // the integer gaze the mask was centred on
};

struct FoveatedFrame {
  FoveatedStats stats;
  ImageRGBA8 image;  // readback only: colour over the background, A = opacity
};

// The remote session (issue 16): the server casts the rays for a viewer's gaze and sends their
// colours; the client, holding the same mask, reconstructs and smooths them on its own device.
// A mask-order colour of a ray without a sample (not cast, or lost with no stand-in): the
// reconstruction leaves it out and renormalises (shaders/fov_common.glsl kNotCast).
inline constexpr std::uint32_t kSampleNotCast = 0x00ff00ffu;

struct CastSamples {
  int gaze_x = 0, gaze_y = 0;        // the integer gaze the mask was centred on (mask_gaze)
  bool restart_history = false;      // camera / transfer function changed, saccade, or temporal off
  std::vector<std::uint32_t> colours;  // cast order = mask order of the on-screen rays; RGBA8 packed
  FoveatedStats stats;               // compaction and raycast only (the other passes 0)
};

struct ReceivedSamples {
  int gaze_x = 0, gaze_y = 0;
  bool restart_history = false;
  std::span<const std::uint32_t> mask_colours;  // mask_rays() colours, kSampleNotCast where none
  // With readback: a picture whose storage the read-back reuses (moved into the frame's image
  // when its size fits), e.g. the frame before last. A fresh 4 MiB picture per frame costs a
  // page fault per 4 KiB page the first time it is written, on the client's gaze-to-photon path.
  ImageRGBA8* reuse = nullptr;
};

class FoveatedRenderer {
 public:
  // The mask must serve a width x height screen (mask.screen_width/height); its view and
  // acuity give the eccentricity and the step factors. `renderer` must outlive this object.
  // reconstruction_slots (1 or more): the most natural neighbours a pixel uses.
  static Result<FoveatedRenderer> create(const VulkanContext& ctx, Renderer& renderer,
                                         const stippling::SamplingMask& mask,
                                         int reconstruction_slots = kReconstructionSlots);
  // The client's side of the remote session: reconstruction and temporal smoothing only, no
  // volume (record(), render() and cast_samples() return an error).
  static Result<FoveatedRenderer> create_reconstructor(const VulkanContext& ctx, const stippling::SamplingMask& mask,
                                                       int reconstruction_slots = kReconstructionSlots);
  FoveatedRenderer(FoveatedRenderer&&) noexcept;
  FoveatedRenderer& operator=(FoveatedRenderer&&) noexcept;
  FoveatedRenderer(const FoveatedRenderer&) = delete;
  FoveatedRenderer& operator=(const FoveatedRenderer&) = delete;
  ~FoveatedRenderer();

  int width() const;
  int height() const;
  std::size_t mask_rays() const;
  int reconstruction_slots() const;  // after clamping to the mask's slots

  // Records the whole frame into `cmd`. The camera and the renderer's transfer function are
  // compared with the previous frame's to decide whether the temporal history continues.
  Status record(VkCommandBuffer cmd, const Camera& camera, const GazeInput& gaze, const FoveatedOptions& options);
  // After that command buffer completed: pass timings (and the ray count if it was asked for).
  FoveatedStats read_stats() const;
  // Records, submits, waits; reads back what the options ask for.
  Result<FoveatedFrame> render(const Camera& camera, const GazeInput& gaze, const FoveatedOptions& options);

  // The server's half of a frame: compaction and raycast for the gaze, the cast colours read
  // back (no reconstruction, no temporal pass). Reconstructing them with reconstruct_samples on
  // another instance (same mask, same options, frames in the same order) gives render()'s image.
  Result<CastSamples> cast_samples(const Camera& camera, const GazeInput& gaze, const FoveatedOptions& options);
  // The client's half: the mask-order colours uploaded, then the reconstruction, coarse
  // periphery and temporal passes as render() runs them; options.readback copies the image.
  Result<FoveatedFrame> reconstruct_samples(const ReceivedSamples& samples, const FoveatedOptions& options);

  // With FoveatedOptions::coarse_periphery: the eccentricity (deg) beyond which the coarse grid
  // may be shown (infinity when the mask is dense everywhere), and the exact region for a gaze,
  // {x0, y0, x1, y1} in pixels (x1, y1 exclusive): whole 8x8 tiles holding every pixel within
  // coarse_from_deg() of the gaze; the whole screen when nothing is coarse.
  double coarse_from_deg() const;
  std::array<int, 4> exact_region(double x_px, double y_px) const;
  // The exact region itself, within that box: per row of 8x8 tiles (row k: pixel rows 8k..8k+7)
  // the pixels [x0, x1) reconstructed exactly (x0 == x1: none); the tiles of the box beyond
  // coarse_from_deg() (its corners) show the coarse grid. Every row when nothing is coarse.
  std::vector<std::array<int, 2>> exact_rows(double x_px, double y_px) const;

  // Restart the temporal history (a transfer function edit the renderer cannot see, a cut).
  void reset_history();
  // The final image (RGBA8, storage + transfer source + sampled, VK_IMAGE_LAYOUT_GENERAL);
  // after record() a barrier makes it visible to transfer and compute commands.
  const Image& output_image() const;

 private:
  struct Impl;
  explicit FoveatedRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The step factor the renderer gives a ray at eccentricity e: foveation::step_factor with the
// options' step_start_deg, beyond the fovea's edge at least its value with
// step_periphery_start_deg (when that is not negative). What the step table holds.
double foveated_step_factor(const foveation::AcuityParams& acuity, double eccentricity_deg, double step_start_deg,
                            double step_periphery_start_deg);

// The accumulated alpha at which the foveated frame stops a ray of this step factor at
// eccentricity e (negative: at options.render.termination_alpha): with options.step_factors,
// above factor 1 coarse_termination_alpha, at factor 1 from mid_termination_from_deg on
// mid_termination_alpha (negative options: off). What the compaction's marks and raycast.comp do
// (the cost model's probes follow it).
float foveated_termination_alpha(const FoveatedOptions& options, double step_factor, double eccentricity_deg);

// The integer gaze the mask is centred on: rounded and clamped onto the screen. The compaction
// casts, in mask order, the rays whose origin pixel (mx, my) lands on screen pixel
// (mx - W + gaze_x, my - H + gaze_y).
std::array<int, 2> mask_gaze(const stippling::SamplingMask& mask, double x_px, double y_px);

// The cast colours of a frame (cast order, as CastSamples::colours) moved to mask order for
// reconstruct_samples. `received` (one byte per cast ray; empty: all arrived) marks the rays
// whose colour came; a missing one takes the previous picture's pixel under the ray (the client
// shows that picture now, so nothing freezes or goes black), or stays kSampleNotCast without it.
std::vector<std::uint32_t> mask_order_samples(const stippling::SamplingMask& mask, int gaze_x, int gaze_y,
                                              std::span<const std::uint32_t> cast, std::span<const std::uint8_t> received,
                                              const ImageRGBA8* previous);

// Online saccade detection with gaze_sim's I-VT over a short sliding window of samples: feed
// every sample; saccade() is true when the newest valid sample is labelled a saccade, and
// took_saccade() once per saccade (the frame that should restart the temporal history).
class SaccadeDetector {
 public:
  explicit SaccadeDetector(double pixels_per_degree, double threshold_deg_s = 30.0,
                           std::int64_t window_us = 100000);
  void add(const gaze::GazeSample& sample);
  bool saccade() const { return in_saccade_; }
  // True once for every saccade onset since the last call.
  bool took_saccade();

 private:
  gaze::GazeStream window_;
  gaze::IvtOptions options_;
  std::int64_t window_us_;
  bool in_saccade_ = false;
  bool pending_ = false;
};

}  // namespace gazecast::renderer
