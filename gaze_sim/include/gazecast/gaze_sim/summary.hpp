#pragma once
// Numbers that describe a stream: sample count, valid fraction, rate, duration, eye movements.
#include <cstddef>

#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast/gaze_sim/sample.hpp"

namespace gazecast::gaze {

struct StreamSummary {
  std::size_t samples = 0;        // every sample row, valid or not
  std::size_t valid_samples = 0;
  double valid_fraction = 0;      // valid_samples / samples (0 for an empty stream)
  double rate_hz = 0;             // 1 / typical_interval_us
  double duration_s = 0;          // first to last sample's timestamp (no period added; gaps count)
  std::size_t fixations = 0, saccades = 0;  // I-VT
};

// Median of the positive intervals between consecutive timestamps (0 if fewer than 2 samples).
double median_interval_us(const GazeStream& stream);
// Mean of the intervals no longer than 1.5 medians: the sample period, robust to timestamps
// rounded to milliseconds and to gaps in the recording (0 if fewer than 2 samples).
double typical_interval_us(const GazeStream& stream);
// 1e6 / typical_interval_us, 0 if unknown.
double estimate_rate_hz(const GazeStream& stream);

StreamSummary summarize(const GazeStream& stream, const IvtOptions& ivt);

// Pixels per degree at the centre of a flat display seen head-on (the same formula as
// gazecast::foveation, repeated here because gaze_sim depends on nothing of ours).
double pixels_per_degree(int width_px, int height_px, double diagonal_inch, double distance_m);

}  // namespace gazecast::gaze
