#pragma once
// I-VT (velocity-threshold identification, Salvucci & Goldberg 2000): a sample whose angular
// velocity exceeds the threshold belongs to a saccade, the others to fixations. Works on any
// GazeStream given the display's pixels per degree.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "gazecast/gaze_sim/sample.hpp"

namespace gazecast::gaze {

struct IvtOptions {
  double pixels_per_degree = 0;          // required, > 0
  double velocity_threshold_deg_s = 30;  // the common default (Tobii's I-VT filter, Olsen 2012)
  // Velocity of sample i is measured between the samples that lie about window/2 before and
  // after it (Tobii's I-VT uses 20 ms) so tracker noise does not read as saccades.
  // 0: between each sample and the one before it.
  std::int64_t velocity_window_us = 20000;
  // Losses up to this long (a dropped sample) are bridged; longer ones (a blink) end the
  // fixation or saccade. 75 ms is Tobii's gap fill-in default.
  std::int64_t max_gap_us = 75000;
  std::int64_t min_fixation_us = 60000;  // shorter fixations are dropped (not counted)
};

enum class Motion { fixation, saccade, invalid };

struct MotionSegment {
  Motion kind = Motion::invalid;
  std::size_t first = 0, last = 0;       // sample indices, inclusive
  std::int64_t start_us = 0, end_us = 0;  // timestamps of the first and last sample
  double x_px = 0, y_px = 0;             // fixation: mean position; saccade: end position
  double amplitude_deg = 0;              // saccade: distance from the sample before to the one after
  double peak_velocity_deg_s = 0;
  [[nodiscard]] std::int64_t duration_us() const { return end_us - start_us; }
};

struct IvtResult {
  std::vector<Motion> labels;            // one per sample
  std::vector<double> velocity_deg_s;    // one per sample (0 for invalid samples)
  std::vector<MotionSegment> segments;   // fixations and saccades in time order
  std::size_t fixations = 0, saccades = 0;
};

// Throws std::invalid_argument when pixels_per_degree or the threshold is not positive.
IvtResult classify_ivt(const GazeStream& stream, const IvtOptions& options);

}  // namespace gazecast::gaze
