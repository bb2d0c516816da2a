// I-VT on synthetic streams whose answer is known.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast/gaze_sim/random.hpp"
#include "gazecast/gaze_sim/summary.hpp"

namespace gz = gazecast::gaze;

namespace {

// 1000 Hz: x = 500 px until t = 200 ms, then 800 px (an instant 300 px step), 400 ms in all.
gz::GazeStream step_stream(double noise_px = 0, std::uint64_t seed = 1) {
  gz::GazeStream s;
  gz::Rng rng(seed);
  for (int k = 0; k < 400; ++k) {
    double x = k < 200 ? 500.0 : 800.0;
    s.samples.push_back({k * 1000, x + noise_px * rng.normal(), 300 + noise_px * rng.normal(), true, std::nullopt});
  }
  return s;
}

}  // namespace

TEST(Ivt, StepWithoutWindowIsOneSaccadeOfOneSample) {
  gz::IvtOptions o{.pixels_per_degree = 30, .velocity_window_us = 0};
  auto r = gz::classify_ivt(step_stream(), o);
  EXPECT_EQ(r.fixations, 2u);
  EXPECT_EQ(r.saccades, 1u);
  ASSERT_EQ(r.segments.size(), 3u);
  EXPECT_EQ(r.segments[0].kind, gz::Motion::fixation);
  EXPECT_EQ(r.segments[0].last, 199u);
  EXPECT_EQ(r.segments[1].kind, gz::Motion::saccade);
  EXPECT_EQ(r.segments[1].first, 200u);
  EXPECT_EQ(r.segments[1].last, 200u);
  // 300 px / 30 px/deg = 10 deg in 1 ms = 10000 deg/s.
  EXPECT_NEAR(r.segments[1].amplitude_deg, 10.0, 1e-9);
  EXPECT_NEAR(r.segments[1].peak_velocity_deg_s, 10000.0, 1e-6);
  EXPECT_NEAR(r.segments[0].x_px, 500.0, 1e-9);
  EXPECT_NEAR(r.segments[2].x_px, 800.0, 1e-9);
  EXPECT_EQ(r.labels[199], gz::Motion::fixation);
  EXPECT_EQ(r.labels[200], gz::Motion::saccade);
}

TEST(Ivt, StepWithTwentyMillisecondWindowSpansTheWindow) {
  gz::IvtOptions o{.pixels_per_degree = 30};  // 20 ms window: samples within 10 ms see the step
  auto r = gz::classify_ivt(step_stream(), o);
  EXPECT_EQ(r.fixations, 2u);
  EXPECT_EQ(r.saccades, 1u);
  ASSERT_EQ(r.segments.size(), 3u);
  EXPECT_EQ(r.segments[1].first, 190u);
  EXPECT_EQ(r.segments[1].last, 209u);
  // 10 deg over a 20 ms window = 500 deg/s.
  EXPECT_NEAR(r.segments[1].peak_velocity_deg_s, 500.0, 1e-6);
  EXPECT_NEAR(r.segments[1].amplitude_deg, 10.0, 1e-9);
}

TEST(Ivt, TrackerNoiseIsNotASaccadeWithTheWindowButIsWithout) {
  // 0.05 deg RMS noise at 30 px/deg: consecutive samples differ by ~2 px -> ~70 deg/s.
  auto noisy = step_stream(1.5, 7);
  auto windowed = gz::classify_ivt(noisy, {.pixels_per_degree = 30});
  EXPECT_EQ(windowed.saccades, 1u);
  EXPECT_EQ(windowed.fixations, 2u);
  auto raw = gz::classify_ivt(noisy, {.pixels_per_degree = 30, .velocity_window_us = 0});
  EXPECT_GT(raw.saccades, 20u);
}

TEST(Ivt, ThresholdDecides) {
  // A slow ramp of 20 deg/s is a fixation at 30 deg/s and a "saccade" at 10 deg/s.
  gz::GazeStream s;
  for (int k = 0; k < 300; ++k) s.samples.push_back({k * 1000, 100 + 0.6 * k, 100, true, std::nullopt});  // 0.6 px/ms
  auto at30 = gz::classify_ivt(s, {.pixels_per_degree = 30});
  EXPECT_EQ(at30.saccades, 0u);
  EXPECT_EQ(at30.fixations, 1u);
  auto at10 = gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_threshold_deg_s = 10});
  EXPECT_EQ(at10.saccades, 1u);
  EXPECT_EQ(at10.fixations, 0u);
  EXPECT_NEAR(at10.velocity_deg_s[150], 20.0, 1e-9);
}

TEST(Ivt, InvalidSamplesSplitAndShortFixationsAreDropped) {
  auto s = step_stream();
  for (int k = 100; k < 190; ++k) s.samples[k].valid = false;  // a 90 ms blink: longer than the 75 ms bridge
  for (int k = 350; k < 400; ++k) s.samples[k].valid = false;  // a lost tail: leaves 148 ms
  s.samples[300].valid = false;  // one dropped sample is bridged, not a split
  auto r = gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_window_us = 0});
  EXPECT_EQ(r.labels[120], gz::Motion::invalid);
  EXPECT_EQ(r.labels[300], gz::Motion::invalid);
  EXPECT_EQ(r.saccades, 1u);
  EXPECT_EQ(r.fixations, 2u);  // 0..99 and 201..349; 190..199 (9 ms) is under the 60 ms minimum
  auto all = gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_window_us = 0, .min_fixation_us = 0});
  EXPECT_EQ(all.fixations, 3u);
  auto longer = gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_window_us = 0, .min_fixation_us = 100000});
  EXPECT_EQ(longer.fixations, 1u);  // only 201..349 (148 ms) is at least 100 ms
  // Without bridging, the dropped sample splits 201..349 into two fixations.
  auto unbridged = gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_window_us = 0, .max_gap_us = 1000, .min_fixation_us = 0});
  EXPECT_EQ(unbridged.fixations, 4u);
}

TEST(Ivt, PreconditionsFailLoudly) {
  auto s = step_stream();
  EXPECT_THROW(gz::classify_ivt(s, {}), std::invalid_argument);
  EXPECT_THROW(gz::classify_ivt(s, {.pixels_per_degree = 30, .velocity_threshold_deg_s = 0}), std::invalid_argument);
  gz::GazeStream empty;
  auto r = gz::classify_ivt(empty, {.pixels_per_degree = 30});
  EXPECT_EQ(r.fixations + r.saccades, 0u);
}

TEST(Ivt, PixelsPerDegreeOfTheThesisDisplay) {
  // 24" 1080p at 60 cm (the thesis' screen): 0.2767 mm pixels, 1 deg = 10.47 mm -> 37.84 px/deg.
  EXPECT_NEAR(gz::pixels_per_degree(1920, 1080, 24.0, 0.6), 37.84, 0.01);
  EXPECT_NEAR(gz::pixels_per_degree(1920, 1080, 24.0, 1.2), 2 * gz::pixels_per_degree(1920, 1080, 24.0, 0.6), 0.01);
}
