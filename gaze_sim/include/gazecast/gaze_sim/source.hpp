#pragma once
// GazeSource implementations: a recording played back (in real time or one frame per call)
// and the live simulator. A real eye tracker plugs in as another GazeSource (docs/GAZE.md).
#include <cstdint>
#include <optional>

#include "gazecast/gaze_sim/sample.hpp"
#include "gazecast/gaze_sim/simulate.hpp"

namespace gazecast::gaze {

enum class PlaybackClock {
  real_time,     // stream time = now_us - now_us of the first call
  frame_locked,  // stream time = calls so far / frame_rate_hz; now_us is ignored (benchmarks)
};

struct PlaybackOptions {
  PlaybackClock clock = PlaybackClock::real_time;
  double frame_rate_hz = 60;     // frame_locked only
  bool loop = false;             // start over after the last sample
  bool hold_last_valid = false;  // answer the newest *valid* sample instead of the newest one
};

// Plays a recorded (or pre-simulated) stream. sample_at answers the newest sample whose
// timestamp is at or before the stream time, with t_us moved into the caller's clock
// (real_time) or the frame clock (frame_locked); nullopt before the first sample.
// Past the end without loop it keeps answering the last sample and finished() is true.
class PlaybackSource final : public GazeSource {
 public:
  explicit PlaybackSource(GazeStream stream, PlaybackOptions options = {});
  std::optional<GazeSample> sample_at(std::int64_t now_us) override;
  [[nodiscard]] bool finished() const { return finished_; }
  [[nodiscard]] const GazeStream& stream() const { return stream_; }

 private:
  GazeStream stream_;
  PlaybackOptions options_;
  std::optional<std::int64_t> origin_us_;
  std::int64_t frames_ = 0;
  std::int64_t length_us_ = 0;
  bool finished_ = false;
};

// The realistic viewer, generated as time goes on (it never runs out).
class SimulatedSource final : public GazeSource {
 public:
  explicit SimulatedSource(const ViewingParams& params, PlaybackClock clock = PlaybackClock::real_time,
                           double frame_rate_hz = 60);
  std::optional<GazeSample> sample_at(std::int64_t now_us) override;

 private:
  ViewingSimulator sim_;
  PlaybackClock clock_;
  double frame_rate_hz_;
  std::optional<std::int64_t> origin_us_;
  std::int64_t frames_ = 0;
  std::optional<GazeSample> last_;
};

}  // namespace gazecast::gaze
