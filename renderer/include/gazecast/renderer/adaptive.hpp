#pragma once
// A frame-time-holding front end over the raycaster and the foveated renderer (issue 15): per
// frame it estimates the frame's work before drawing (VolumeCostModel: probe rays through the
// volume's cells under the current transfer function; for foveated frames the rays the mask
// casts at this gaze and their step factors), predicts the time (CostPredictor), lets the
// AdaptController pick step factor / resolution scale / foveation level, renders, measures
// (host time submit -> fence of every pass; no readback in it) and trains the predictor.
//
// gazecast-view, gazecast-bench adapt and the GPU test use it; callers that record their own
// command buffers (the windowed viewer) use plan() and observe() around their frame.
#include <array>
#include <memory>
#include <optional>
#include <vector>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/renderer/adapt.hpp"
#include "gazecast/renderer/camera.hpp"
#include "gazecast/renderer/cost_model.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::renderer {

struct AdaptiveOptions {
  AdaptMode mode = AdaptMode::predictive;
  AdaptConfig config;
  // The geometric mean of KRLS and linear RLS: on the same frames its log error sd was at or
  // below KRLS's in all twelve dev A/B runs (docs/benchmarks/adapt.md); KRLS is --predictor krls.
  PredictorKind predictor = PredictorKind::combined;
  int probes = 24;              // dense: a probes x probes grid; foveated: about probes^2 cast rays
  // Diagnostic: the renderer counts the samples it takes (a store per ray in the shader; the
  // count is read back after the timed part), to check the cost model against.
  bool count_samples = false;
  RenderOptions render;         // step_scale is the controller's
  FoveatedOptions foveated;     // foveated frames (render inside it is replaced by `render`)
};

// One foveation level: a foveated renderer over its own mask, built at a density scale.
struct FoveationLevel {
  FoveatedRenderer* renderer = nullptr;
  const stippling::SamplingMask* mask = nullptr;
  double density_scale = 1.0;
};

struct AdaptivePlan {
  FrameSituation situation;
  Knobs knobs;                          // the first (or only) pass's
  std::optional<double> predicted_ms;   // by the active predictor, for these knobs
  std::optional<double> alternative_ms; // by the other predictor (KRLS <-> linear; combined: KRLS)
  std::array<double, 4> predicted_by{-1, -1, -1, -1};  // krls, linear, combined, geometric, for these knobs (-1: untrained)
  double plan_ms = 0;                   // host time of estimate + prediction + choice
};

struct AdaptiveFrame {
  FrameSituation situation;             // what the frame was planned on
  Knobs knobs;                          // of the image shown
  double frame_ms = 0;                  // all passes, host submit -> fence
  double gpu_ms = -1;                   // all passes, the queue's timestamps (-1: not available)
  std::array<double, 4> predicted_by{-1, -1, -1, -1};  // krls, linear, combined, geometric (two-pass: summed)
  std::optional<double> predicted_ms;   // prediction of the frame (two-pass: of its passes, summed)
  std::optional<double> alternative_ms;
  double predictor_ms = 0;              // plan + training, host time
  int passes = 1;
  double estimated_samples_per_ray = 0; // of the shown pass, at its step
  double estimated_shaded_per_ray = 0;  // of those, at visible values
  double estimated_jumps_per_ray = 0;
  double measured_samples_per_ray = -1; // count_samples: what the shown pass took (-1: not counted)
  std::uint32_t rays = 0;               // rays cast by the shown pass
  // Minor page faults of the whole process (getrusage: lavapipe's threads included) while the
  // frame's passes ran (submit -> fence, the timed part: a first touch of fresh memory there is
  // time the frame pays and its prediction does not see) and over the rest of render() before
  // the readback (cost estimate, plan, training). -1: not counted.
  long minor_faults = -1;
  long minor_faults_host = -1;
  ImageRGBA8 image;                     // readback only: viewport size (scaled up if cast smaller)
};

class AdaptiveRenderer {
 public:
  // Dense when `levels` is empty; else foveated with these levels (ascending density scale),
  // default_level the one "none" and the first frames use. The renderer and the levels'
  // renderers and masks must outlive this object.
  static Result<AdaptiveRenderer> create(const VulkanContext& ctx, Renderer& renderer, const Volume& volume,
                                         int width, int height, std::vector<FoveationLevel> levels,
                                         int default_level, AdaptiveOptions options);
  AdaptiveRenderer(AdaptiveRenderer&&) noexcept;
  AdaptiveRenderer& operator=(AdaptiveRenderer&&) noexcept;
  ~AdaptiveRenderer();

  // A warm start, before the first frame is shown: renders this view at prime_knobs() (the
  // same knobs in every mode), trains the predictors on their measured times and gives the
  // controller the last of them (the first frame's knobs, step 1 at the default level) as the
  // frame before, without a prediction to count in its margin; then, where the controller's
  // first plan moves to another mask or resolution (AdaptController::prime_plan: the predictive
  // foveated run's denser mask), renders that plan too and seeds it instead. Returns the frames
  // rendered.
  // Foveated renderers keep these frames in their temporal history: reset it before a replay
  // that compares images.
  Result<int> prime(const Camera& camera, const GazeInput& gaze);
  // Coarser and finer steps at the default level (and step 1 on every other level), last the
  // knobs an unprimed adapting mode starts with: the controller's first plan then has a
  // measured frame at the same view to go by.
  std::vector<Knobs> prime_knobs() const;
  // After the renderer's transfer function changed (the cost model's cells follow it).
  void set_transfer_function(const TransferFunction& tf);
  AdaptivePlan plan(const Camera& camera, const GazeInput& gaze);
  // The frame as shown (its knobs and measured time): trains the predictors, moves the controller.
  void observe(const AdaptivePlan& plan, const Knobs& shown, double frame_ms);
  // Plan, render (two passes in two-pass mode), observe.
  Result<AdaptiveFrame> render(const Camera& camera, const GazeInput& gaze, bool readback);

  AdaptMode mode() const;
  bool foveated() const;
  const AdaptController& controller() const;
  // The raycast's viewport for these knobs (dense: scaled; foveated: the screen).
  std::array<int, 2> cast_size(const Knobs& k) const;

 private:
  struct Impl;
  explicit AdaptiveRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Bilinear scaling of an RGBA8 image (a lower-resolution frame to the viewport).
ImageRGBA8 scale_image(const ImageRGBA8& src, int width, int height);

}  // namespace gazecast::renderer
