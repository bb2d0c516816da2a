#pragma once
// Desktop sessions with the foveated renderer (gazecast-view): a GLFW window presenting the
// foveated (or regular) frame through a swapchain, or a headless run that records every frame
// to PNG and the frame times to CSV. The gaze comes from any gaze::GazeSource (a recording, the
// simulator, a live tracker) or, in a window, from the mouse.
//
// Window controls: the mouse is the gaze in mouse mode; left drag orbits, the wheel zooms;
// F toggles foveated / regular, G the fixation point, P the sparse samples without
// reconstruction, T temporal smoothing, 1-6 transfer-function presets, Esc quits. The title
// shows the frame time and the pass times.
#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "gazecast/common/result.hpp"
#include "gazecast/gaze_sim/sample.hpp"
#include "gazecast/renderer/adapt.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::renderer {

// A gaze in display pixels of the display its source recorded (src_w x src_h; 0: the mask's own
// display) -> the mask's display -> the viewport (the mask's screen inside that display).
// in_viewport: the source already gives viewport pixels (the simulator, the mouse).
struct GazeMapper {
  foveation::View view;
  int src_w = 0, src_h = 0;
  bool in_viewport = false;
  std::array<double, 2> to_viewport(double x, double y) const {
    if (in_viewport) return {x, y};
    if (src_w > 0 && src_h > 0) {
      x *= static_cast<double>(view.display.width_px) / src_w;
      y *= static_cast<double>(view.display.height_px) / src_h;
    }
    return {x - view.origin_x_px, y - view.origin_y_px};
  }
};

struct SessionOptions {
  bool headless = false;
  int max_frames = 0;                 // 0: until the window closes (headless needs > 0)
  std::filesystem::path record_dir;   // headless: frame_NNNN.png + frames.csv here
  bool record_png = true;             // headless: write the PNGs (the CSV always)
  bool foveated = true;               // start in foveated mode
  bool show_fixation = true;
  bool sparse_only = false;
  bool spin = false;                  // turn the camera a little every frame
  bool mouse_gaze = false;            // window only: the cursor is the gaze
  // Gaze samples are in display pixels of a display this large (0: the mask's display); they
  // are scaled to the mask's display, then moved into the viewport.
  int gaze_display_width = 0;
  int gaze_display_height = 0;
  bool gaze_in_viewport = false;      // samples are viewport pixels already (the simulator here)
  FoveatedOptions foveated_options;
  // Frame-time target (issue 15): with target_ms > 0 every frame is planned by the adaptive
  // front end (adaptive.hpp) in this mode - step factor, and for regular frames the resolution
  // scale - rendered, then presented (window) or recorded (headless); frames.csv gains the knobs
  // and the prediction. 0: the fixed step of foveated_options.render.step_scale.
  double target_ms = 0;
  AdaptMode adapt = AdaptMode::predictive;
  // Writes the session's camera and transfer-function changes as a camera path
  // (docs/FORMATS.md) when the session ends; empty: no recording.
  std::filesystem::path record_sequence;
  std::string volume_name;            // written as the path's `volume` line
  std::string tf_spec = "default";    // the initial transfer function's preset name or file
  ContextOptions context;
  std::string title = "gazecast-view";
  std::function<void(int)> on_frame;  // after every frame (tests)
};

struct SessionReport {
  int frames = 0;
  double mean_frame_ms = 0;
  int saccades = 0;
};

// `gaze` may be null only with mouse_gaze in a window. The mask serves the window size.
Result<SessionReport> run_session(const SessionOptions& options, const Volume& volume, const TransferFunction& tf,
                                  const Camera& camera, const stippling::SamplingMask& mask, gaze::GazeSource* gaze);

}  // namespace gazecast::renderer
