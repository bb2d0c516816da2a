#pragma once
// Holding a frame-time target (issue 15, thesis chapter 4.3-4.4): a hybrid cost model - the
// work a frame will do (rays x samples per ray, from cost_model.hpp) times a cost per unit of
// work that an online regressor (KRLS, or linear RLS) learns from the frames already rendered -
// and a controller that picks the next frame's sampling from the prediction before the frame is
// drawn, with the thesis' damping (at most 20% finer per frame on the model's word; further only
// as far as the last frame's measured time at the same work supports; coarser at once).
//
// Knobs: the step factor (ray space: RenderOptions::step_scale), the resolution scale (image
// space, dense frames: the frame is cast at a fraction of the viewport and scaled up) and the
// foveation level (foveated frames: one of a few cached masks built at other density scales).
// The modes of the thesis' evaluation (4.5): none (fixed sampling, predicted but not adapted),
// predictive, last-frame (scales the sampling by the last frame's measured time) and two-pass
// (a quarter of the last frame's sampling, then a second pass sized to the budget left).
#include <array>
#include <deque>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/renderer/krls.hpp"

namespace gazecast::renderer {

enum class AdaptMode { none, predictive, last_frame, two_pass };
const char* to_string(AdaptMode m);  // "none", "predictive", "last-frame", "two-pass"
Result<AdaptMode> parse_adapt_mode(std::string_view text);

struct Knobs {
  double step_factor = 1.0;       // multiplies the base step (half the smallest voxel side)
  double resolution_scale = 1.0;  // dense frames: rays per axis / viewport pixels per axis
  int foveation_level = 0;        // index into FrameSituation::levels
};

// One way of covering the screen with rays: the dense frame (one level, scale 1) or a foveated
// mask at a density scale; its ray count and the estimated volume samples per ray at step 1.
struct CoverageLevel {
  double density_scale = 1.0;
  double rays = 0;
  double samples_per_ray = 0;
  double shaded_per_ray = -1;  // of the samples, those at visible values (< 0: unknown); diagnostic
  double jumps_per_ray = 0;    // empty-space jumps (each costs about a sample: work())
};

// What is known about the next frame before it is drawn.
struct FrameSituation {
  std::vector<CoverageLevel> levels;  // at least one
  int default_level = 0;              // the level "none" uses (density scale 1)
  bool dense = true;                  // the resolution knob applies
  double box_depth = 0;               // mean world length of the probes inside the box
  double hit_fraction = 0;
  double max_samples = 0;
  double azimuth_deg = 0, elevation_deg = 0;
};

// krls: the thesis' regressor; linear: RLS on work and rays; geometric: the geometric mean of the
// two (their errors are partly independent: on the 2ffc766 runs' frames the mean's log error sd
// was below both in all eight runs, see docs/benchmarks/adapt.md); combined: a weighted geometric
// mean, each weighted by the inverse of its mean squared log error over the last
// kCombineWindow frames (equal weights until kCombineMinFrames are known). Where one regressor
// goes wrong for a stretch - KRLS extrapolating in the foveated run's haze section, 15-20% low
// for five frames while linear was within 5% - the weights move to the other within a few frames;
// replayed on the logged predictions of 31 recorded runs (93 modes) it lowered the log error sd
// of 69 and the median error of 61 against the plain geometric mean (docs/benchmarks/adapt.md).
enum class PredictorKind { krls, linear, combined, geometric };
const char* to_string(PredictorKind k);
Result<PredictorKind> parse_predictor_kind(std::string_view text);

class CostPredictor {
 public:
  // The thesis' gamma and tolerance; forgetting 0.97 (the thesis' lambda; dlib has none): on a
  // shared machine the cost per sample drifts with the load, which no feature sees.
  static KrlsParams default_params() { return {0.00025, 0.006, 1000, 0.97}; }
  explicit CostPredictor(PredictorKind kind = PredictorKind::krls, KrlsParams params = default_params());
  // Frame time in ms; nullopt before the first training sample.
  std::optional<double> predict_ms(const FrameSituation& s, const Knobs& k) const { return predict_ms(s, k, kind_); }
  // By any of the kinds (every CostPredictor trains both regressors).
  std::optional<double> predict_ms(const FrameSituation& s, const Knobs& k, PredictorKind kind) const;
  void train(const FrameSituation& s, const Knobs& k, double measured_ms);
  bool trained() const { return samples_ > 0; }
  PredictorKind kind() const { return kind_; }
  std::size_t dictionary_size() const { return krls_.dictionary_size(); }

  // Work units: rays cast x (samples per ray at this step + empty-space jumps + the ray's own
  // setup). Weights from dense 256^2 frames on lavapipe under the default, bone, haze and an
  // opaque function (test_adapt_gpu's views, fastest of 5): a sample cost about 5 ms per 65536
  // rays whether shaded or not (the six gradient fetches hardly show: the loop's own overhead
  // and the lanes waiting on the bundle's longest ray dominate), a jump about the same, a ray's
  // setup about two samples.
  static constexpr double kRaySetupUnits = 2.0;
  // A dense frame cast at a lower resolution pays more per sample: its rays lie further apart,
  // so a bundle's lanes share fewer texture cache lines (a hypothesis; the cost is measured).
  // Within a transfer function's stretch of the 84 logged dense runs (scripts/adapt_switch_cost.py)
  // the cost per unit of work went as resolution^-0.42 (MRI) and ^-0.14 (Mandelbulb) where not
  // everything was shaded, ^-0.17 and ^+0.01 under haze; no feature carried it into a run that had
  // not yet cast below full resolution, as at the MRI's switch to haze (frame 42, 1.1-1.8x its
  // prediction). The samples count resolution^-kResolutionSampleExponent each (replayed on the
  // linear regressor: the switch frame's median 1.40 -> 1.29x, the log error sd 0.104 -> 0.099 on
  // the MRI and 0.080 -> 0.078 on the Mandelbulb; docs/benchmarks/adapt.md "Session 12").
  static constexpr double kResolutionSampleExponent = 0.3;
  // What one sample of this frame counts in the work (1 at full resolution and on foveated frames).
  static double sample_units(const FrameSituation& s, const Knobs& k);
  static double work(const FrameSituation& s, const Knobs& k);
  static constexpr int kCombineWindow = 8;
  static constexpr int kCombineMinFrames = 4;
  // Added to each mean squared log error before inverting: two regressors both within ~3% are
  // weighted about equally, not by which one's tiny error is tinier.
  static constexpr double kCombineFloor = 1e-3;
  // combined's weight on KRLS (linear gets 1 - it), from the errors seen so far.
  double krls_weight() const;
  // KRLS inputs, each on a scale of tens (the thesis' gamma assumes such scales).
  static std::vector<double> features(const FrameSituation& s, const Knobs& k);

 private:
  PredictorKind kind_;
  Krls krls_;
  LinearRls linear_;
  double sigma0_ = 1.0;        // the first frame's cost per unit of work (ns)
  double sigma_recent_ = 1.0;  // median of the last 3 measured costs per unit
  std::deque<double> recent_sigmas_;
  // log(measured / predicted) of KRLS and linear on each trained frame, predicted before it was
  // learnt (what the frame's plan saw): combined's weights.
  std::deque<std::array<double, 2>> recent_log_errors_;
  std::size_t samples_ = 0;
};

// The error split of issue 15's accuracy targets. The sd (n - 1) of values; 0 for fewer than 2.
double sample_sd(const std::vector<double>& values);
// The sd of log(measured / predicted) over pairs with both > 0.
double log_ratio_sd(const std::vector<double>& measured, const std::vector<double>& predicted);
// Noise: repeats[i] holds the times of one and the same frame (same work) measured several
// times; the pooled within-frame sd of their logs, sqrt(sum (l - mean_i)^2 / sum (n_i - 1)).
double pooled_log_sd(const std::vector<std::vector<double>>& repeats);
// The same, robust to the odd disturbed frame (another process preempting the raycast):
// 1.4826 x the median |log a - log b| over every pair of repeats of a frame, / sqrt(2).
double pairwise_robust_log_sd(const std::vector<std::vector<double>>& repeats);
// The same after taking out each pass's own mean shift (repeats[i][k]: frame i in pass k, every
// frame with the same number of passes): what is left is the frame-to-frame jitter within a
// pass; a pass slowed as a whole (another process busy for its minute) is the drift a
// forgetting regressor follows, not noise a frame's prediction has to carry.
double pass_corrected_log_sd(const std::vector<std::vector<double>>& repeats);
// What of a prediction error's log sd is not noise: sqrt(max(0, total^2 - noise^2)).
double model_error_sd(double total_sd, double noise_sd);

struct AdaptConfig {
  double target_ms = 33.3;
  double none_step = 1.0;      // "none": this step factor everywhere
  double start_step = 1.0;     // an adapting mode's first frame (nothing measured yet): the renderer's default, as "none"
  // Finest step: a quarter voxel. Finer than the renderer's usual half voxel so that the cheap
  // parts of a sequence (a fifth of T without adaption on the Mandelbulb's) can still use the
  // budget; foveated frames move to a denser mask before sampling finer than denser_mask_step.
  double min_step = 0.25, max_step = 8.0;
  double denser_mask_step = 0.5;
  double finer_limit = 0.8;    // thesis 4.4.1: the next step is at least 0.8x the last (see plan())
  // Beyond finer_limit, as far as the last frame's time scaled along the cost model's work
  // supports (true, since session 10) or scaled as 1 / step (false: the rule before).
  bool work_evidence = true;
  // When the work at the last knobs falls by more than 1.5x (a switch to something cheap), the
  // step follows the model past the damping and the resolution's hold, aiming this much lower;
  // <= 1: the damping holds. Session 10's opt-in 1.4 put the switch frame at 0.66 T by its own
  // margin; on the 83 logged dense frames of such a switch the model was within 0.99x at the
  // median and 1.13x at p90 (measured / predicted), so 1.1 since session 11
  // (docs/benchmarks/adapt.md "Session 11").
  double drop_margin = 1.1;
  bool resolution_knob = true; // dense frames: below max_step, lower the resolution
  double min_resolution = 0.5, resolution_quantum = 0.125;
  // Predictive: aim below the target by the spread of recent errors - at T / exp(m + z s), where
  // m is the median and s the robust deviation (1.4826 x the median absolute deviation) of the
  // log of the last margin_window measured / predicted ratios (at most max_aim x T, at least 0.6 T). Median
  // and MAD let one preempted frame widen the margin by little instead of for the whole window (a
  // quantile near the top of the window is its largest ratios: replayed, q95 over 40 frames had a
  // higher RMSE at more frames over T than this rule). z = 1.7 over 40 frames (session 9; before:
  // 1.75 over 24) was chosen offline, before any timed run, by replaying the logged predictions
  // and frame times of 82 recorded predictive runs (scripts/adapt_margin_replay.py): RMSE 19.9 ->
  // 19.7% of T and frames over T 4.7 -> 4.3% pooled, both lower on each sequence. The longer
  // window is what helps (the median of 12 frames follows the last frames' noise: 6% over); no
  // rule tried lowers the RMSE by more than a point at <= 5% over: the logged log error (sd 0.10,
  // p95 0.14) is what the RMSE pays for (docs/benchmarks/adapt.md, "Session 9").
  double margin_z = 1.7;
  int margin_window = 40;
  int margin_learning_frames = 4;  // the first frames' errors are the regressor learning: not counted
  // The aim (x T) until margin_window / 4 ratios are known: the first 14 frames of a primed run.
  // 0.85 until session 11, where those frames spent 0.34 of the 0.61 a run's 10% RMSE allows
  // (squared error in units of T^2) on every published run; replayed on 38 logged runs 0.92 did
  // not add frames over T (docs/benchmarks/adapt.md "Session 11").
  double start_aim = 0.92;
  // The margin's aim is at most this x T: with a narrow spread of recent errors (the box's 0.028
  // robust sd) it sat at 0.96 T, where the model's 4-10% misses went over T on 13% of frames.
  double max_aim = 0.95;
  double last_frame_aim = 0.9; // last-frame and two-pass aim at this x T
  double tolerance = 0.02;     // the step search stops within 2% of the aim
  int iterations = 8;
  bool foveation_knob = true;  // foveated frames with several levels: move between them
};

class AdaptController {
 public:
  explicit AdaptController(AdaptConfig config);
  // The next frame's knobs (two-pass: its first pass's).
  Knobs plan(AdaptMode mode, const FrameSituation& s, const CostPredictor& predictor);
  // Two-pass, after a first pass of `first_ms`: the second pass's knobs, or nullopt when the
  // first used half the budget or more (it is shown as is).
  std::optional<Knobs> second_pass(const FrameSituation& s, const Knobs& first, double first_ms) const;
  // After the frame was shown: its knobs, measured time (all passes), what was predicted and
  // its work (CostPredictor::work of its situation and knobs; <= 0: unknown).
  void observe(const Knobs& shown, double frame_ms, std::optional<double> predicted_ms, double work = -1);
  // A frame measured before the first one shown (AdaptiveRenderer::prime): the frame before for
  // the next plan (its knobs, time and work), not counted in the margin or its learning frames.
  void seed(const Knobs& shown, double frame_ms, double work);
  // The warm start's last frame (AdaptiveRenderer::prime, after the prime frames were measured
  // and seeded): the knobs the first frame would be planned at, when they are another mask or
  // resolution than the seeded frame's, to be measured and seeded too; nullopt when they are not.
  // The seed is evidence for another mask only as its time scaled along the work, and that
  // scales the foveated frame's fixed passes too (compaction, reconstruction: an estimated 9 ms
  // of a 33 ms default-mask frame at 512^2): the first frame, on the 1.4 mask, was held at
  // 0.68-0.77 T by it where the model, trained on that mask in the prime, would have gone to the
  // aim.
  std::optional<Knobs> prime_plan(AdaptMode mode, const FrameSituation& s, const CostPredictor& predictor);
  // The predictive mode's current aim (ms).
  double aim_ms() const;
  const AdaptConfig& config() const { return config_; }

 private:
  double search_step(const FrameSituation& s, const CostPredictor& p, Knobs k, double aim) const;
  AdaptConfig config_;
  Knobs last_;
  double last_ms_ = -1;
  double last_work_ = -1;
  bool started_ = false;
  bool planned_jump_ = false;
  int observed_ = 0;  // the last plan saw its work jump (its error is not noise)
  std::deque<double> ratios_;  // measured / predicted
};

}  // namespace gazecast::renderer
