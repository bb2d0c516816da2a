#pragma once
// Simulated gaze: the thesis' benchmark gazes (a deterministic grid and a seeded uniform
// scatter), a realistic viewer (fixations, main-sequence saccades, microsaccades, drift, smooth
// pursuit, blinks, tracker noise, dropouts and latency) and head-tracked users walking in front
// of a display wall. Everything is deterministic for a seed.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gazecast/gaze_sim/random.hpp"
#include "gazecast/gaze_sim/sample.hpp"

namespace gazecast::gaze {

struct ScreenPoint {
  double x_px = 0, y_px = 0;
};

// The centres of a columns x rows grid of equal cells covering the screen, row by row.
std::vector<ScreenPoint> grid_gazes(int width_px, int height_px, int columns, int rows);
// `count` points uniformly distributed over the screen.
std::vector<ScreenPoint> scatter_gazes(int width_px, int height_px, std::size_t count, std::uint64_t seed);
// Holds each point for `hold_us`, sampled at `rate_hz` (format "simulated").
GazeStream points_as_stream(const std::vector<ScreenPoint>& points, int width_px, int height_px,
                            std::int64_t hold_us, double rate_hz);

struct ViewingParams {
  std::uint64_t seed = 1;
  double rate_hz = 1000;
  int width_px = 1920, height_px = 1080;
  double pixels_per_degree = 37.8;  // 24" 1080p at 60 cm
  double margin_fraction = 0.03;    // targets keep this fraction of the screen from its edges

  // Fixations: log-normal durations (skewed: mean above median), never shorter than the minimum.
  double fixation_median_ms = 250, fixation_sigma = 0.45, fixation_min_ms = 80;
  // Saccades: gamma-distributed amplitudes; duration on the main sequence a + b * A.
  double saccade_amplitude_shape = 2.0, saccade_amplitude_scale_deg = 3.0;
  double saccade_min_amplitude_deg = 1.0;
  double main_sequence_intercept_ms = 21, main_sequence_slope_ms_per_deg = 2.2;
  // Fixational eye movements.
  double microsaccade_rate_hz = 1.2, microsaccade_median_deg = 0.3, microsaccade_max_deg = 1.0;
  double drift_sd_deg = 0.05, drift_time_constant_s = 0.2;
  // Smooth pursuit: instead of a saccade, with this probability the eye follows a moving target.
  double pursuit_probability = 0.08, pursuit_min_deg_s = 4, pursuit_max_deg_s = 20, pursuit_median_ms = 600;
  // Blinks (a Poisson process; at least one fixation between two blinks).
  double blink_rate_hz = 0.25, blink_median_ms = 150, blink_sigma = 0.3;
  // Tracker: white noise per axis, random sample loss, and latency (a sample stamped t shows
  // where the eye was at t - latency).
  double noise_deg = 0.03, dropout_probability = 0.001, latency_ms = 0;

  // Main-sequence duration in microseconds for an amplitude in degrees.
  [[nodiscard]] double saccade_duration_us(double amplitude_deg) const {
    return 1000.0 * (main_sequence_intercept_ms + main_sequence_slope_ms_per_deg * amplitude_deg);
  }
};

enum class EyeEventKind { fixation, saccade, microsaccade, pursuit, blink };
const char* to_string(EyeEventKind k);

// Ground truth of what the simulated eye did, in the stream's clock (latency included).
struct EyeEvent {
  EyeEventKind kind = EyeEventKind::fixation;
  std::int64_t start_us = 0, end_us = 0;
  double x0_px = 0, y0_px = 0, x1_px = 0, y1_px = 0;  // start and end position
  double amplitude_deg = 0;                            // saccades, microsaccades, pursuits
};

// Produces the samples of a simulated viewer one by one, for as long as asked.
// Throws std::invalid_argument unless rate, screen size and pixels per degree are positive.
class ViewingSimulator {
 public:
  explicit ViewingSimulator(const ViewingParams& params);
  GazeSample next();                                    // the next sample, every 1/rate_hz
  [[nodiscard]] std::int64_t next_time_us() const;      // timestamp the next sample will carry
  [[nodiscard]] const std::vector<EyeEvent>& events() const { return events_; }
  [[nodiscard]] const ViewingParams& params() const { return p_; }

 private:
  struct Micro {
    double start_us, dur_us, dx, dy;
  };
  struct Segment {
    EyeEventKind kind = EyeEventKind::fixation;
    double start_us = 0, end_us = 0;  // eye time
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    std::vector<Micro> micros;
  };
  void plan_next();
  void begin_fixation(double start_us, double x, double y);
  void record(EyeEventKind kind, double start_us, double end_us, double x0, double y0, double x1, double y1);
  void eye_position(double eye_us, double& x, double& y);
  void clamp_to_screen(double& x, double& y) const;

  ViewingParams p_;
  Rng rng_;        // plans the eye's movements (in eye time, so latency does not change them)
  Rng noise_rng_;  // drift, tracker noise and dropouts, one draw pattern per sample
  std::int64_t index_ = 0;
  double period_us_, latency_us_;
  Segment seg_;
  double next_blink_us_ = 0;
  double drift_x_ = 0, drift_y_ = 0, last_eye_us_ = 0;
  std::vector<EyeEvent> events_;
};

// `duration_s` of a simulated viewer (format "simulated"); `truth` receives the eye events
// that start before the end.
GazeStream simulate_viewing(const ViewingParams& params, double duration_s, std::vector<EyeEvent>* truth = nullptr);

// A display wall in its own frame: origin at the bottom-left corner, x right, y up, z out of
// the wall towards the viewers (metres). Wall pixels: origin top-left, y down.
struct WallSpec {
  double width_m = 6.0, height_m = 2.25;
  int width_px = 10800, height_px = 4096;  // the thesis' wall
};

struct WallUsersParams {
  WallSpec wall;
  int users = 2;
  std::uint64_t seed = 1;
  double rate_hz = 60;                         // head-tracker rate
  double min_distance_m = 1.0, max_distance_m = 4.0;
  double min_speed_m_s = 0.4, max_speed_m_s = 1.2;
  double pause_median_s = 4.0;                 // standing still between walks
  double min_eye_height_m = 1.5, max_eye_height_m = 1.85;
  double look_spread_deg = 15;                 // where on the wall they look, around straight ahead
  double look_median_s = 0.6;                  // how long they look at one place
  double head_noise_m = 0.003;                 // tracker noise per axis
};

// One stream per user: every sample carries the head position (wall frame) and, as x/y, the
// wall pixel the user looks at; invalid when that point is off the wall.
std::vector<GazeStream> simulate_wall_users(const WallUsersParams& params, double duration_s);

}  // namespace gazecast::gaze
