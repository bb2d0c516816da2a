// GazeSource implementations: playback in real time and locked to frames, the live simulator.
#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>

#include "gazecast/gaze_sim/source.hpp"

namespace gz = gazecast::gaze;

namespace {

// 100 Hz, 10 samples: x = 10 * k; sample 5 invalid.
gz::GazeStream ten() {
  gz::GazeStream s;
  for (int k = 0; k < 10; ++k) s.samples.push_back({k * 10000, 10.0 * k, 1.0, k != 5, std::nullopt});
  return s;
}

}  // namespace

TEST(PlaybackSource, RealTimeAnswersTheNewestSampleInTheCallersClock) {
  gz::PlaybackSource src(ten());
  const std::int64_t t0 = 5'000'000;  // the caller's clock does not start at 0
  auto a = src.sample_at(t0);
  ASSERT_TRUE(a);
  EXPECT_DOUBLE_EQ(a->x_px, 0);
  EXPECT_EQ(a->t_us, t0);
  auto b = src.sample_at(t0 + 25000);  // between samples 2 and 3: sample 2
  ASSERT_TRUE(b);
  EXPECT_DOUBLE_EQ(b->x_px, 20);
  EXPECT_EQ(b->t_us, t0 + 20000);
  EXPECT_FALSE(src.sample_at(t0 - 1));  // before the start
  auto c = src.sample_at(t0 + 55000);
  EXPECT_FALSE(c->valid);
  EXPECT_FALSE(src.finished());
  auto end = src.sample_at(t0 + 10'000'000);
  EXPECT_DOUBLE_EQ(end->x_px, 90);  // holds the last sample
  EXPECT_TRUE(src.finished());
}

TEST(PlaybackSource, HoldLastValidSkipsTheBlink) {
  gz::PlaybackSource src(ten(), {.hold_last_valid = true});
  src.sample_at(0);
  auto c = src.sample_at(55000);
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->valid);
  EXPECT_DOUBLE_EQ(c->x_px, 40);
}

TEST(PlaybackSource, FrameLockedIgnoresTheClock) {
  // 50 frames per second over a 100 Hz stream: every second sample, whatever now_us says.
  gz::PlaybackSource src(ten(), {.clock = gz::PlaybackClock::frame_locked, .frame_rate_hz = 50});
  std::vector<double> xs;
  for (int f = 0; f < 5; ++f) xs.push_back(src.sample_at(123456789 * (f % 2))->x_px);
  EXPECT_EQ(xs, (std::vector<double>{0, 20, 40, 60, 80}));
  EXPECT_EQ(src.sample_at(0)->t_us, 90000);  // frame 5 at 100 ms: sample 9 in the frame clock
}

TEST(PlaybackSource, LoopsWhenAsked) {
  gz::PlaybackSource src(ten(), {.loop = true});
  src.sample_at(0);
  auto g = src.sample_at(100000 + 30000);  // one 100 ms pass, then 30 ms
  ASSERT_TRUE(g);
  EXPECT_DOUBLE_EQ(g->x_px, 30);
  EXPECT_EQ(g->t_us, 130000);
  EXPECT_FALSE(src.finished());
}

TEST(SimulatedSource, MatchesTheOfflineSimulator) {
  gz::ViewingParams p;
  p.seed = 17;
  p.rate_hz = 500;
  auto offline = gz::simulate_viewing(p, 2.0);
  std::unique_ptr<gz::GazeSource> src = std::make_unique<gz::SimulatedSource>(p, gz::PlaybackClock::frame_locked, 100);
  for (int f = 0; f < 150; ++f) {
    auto g = src->sample_at(0);
    ASSERT_TRUE(g);
    const auto& want = offline.samples[static_cast<std::size_t>(f) * 5];  // 500 Hz / 100 fps
    EXPECT_EQ(g->t_us, want.t_us);
    EXPECT_EQ(g->valid, want.valid);
    if (want.valid) {
      EXPECT_DOUBLE_EQ(g->x_px, want.x_px);
    }
  }
  gz::SimulatedSource live(p);
  auto first = live.sample_at(1000);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->t_us, 1000);
  auto later = live.sample_at(1000 + 10100);  // 10.1 ms later: the sample at 10 ms
  EXPECT_EQ(later->t_us, 1000 + 10000);
}

TEST(Sources, BadParametersFailLoudly) {
  EXPECT_THROW(gz::PlaybackSource(ten(), {.clock = gz::PlaybackClock::frame_locked, .frame_rate_hz = 0}), std::invalid_argument);
  gz::ViewingParams p;
  p.rate_hz = 0;
  EXPECT_THROW(gz::SimulatedSource{p}, std::invalid_argument);
  p.rate_hz = 100;
  p.pixels_per_degree = -1;
  EXPECT_THROW(gz::simulate_viewing(p, 1.0), std::invalid_argument);
}
