#pragma once
// The one stream of gaze samples that the renderer and the wall client both consume.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace gazecast::gaze {

struct HeadPosition {
  double x_m = 0, y_m = 0, z_m = 0;  // metres, in the display's (or wall's) frame
};

struct GazeSample {
  std::int64_t t_us = 0;         // timestamp, microseconds from the stream's start
  double x_px = 0, y_px = 0;     // screen position, pixels, origin top-left
  bool valid = false;            // false: blink, tracking loss, missing value
  std::optional<HeadPosition> head;
  // When valid is false, x_px/y_px hold what the tracker reported, or NaN when it reported
  // nothing (a blink, '.' in an EyeLink file, -1 in a Tobii Studio file). Check `valid` first.
};

struct GazeStream {
  std::string source;            // file name or generator description
  std::string format;            // "tobii", "eyelink", "pupil", "csv", "simulated", ...
  int screen_width_px = 0;       // as recorded (0 when the file does not say)
  int screen_height_px = 0;
  std::vector<GazeSample> samples;
  double nominal_rate_hz = 0;    // the rate the file declares (EyeLink RATE, simulator), 0 if none
  std::int64_t origin_us = 0;    // the recording's own clock at t_us = 0 (tracker timestamps)
};

// A source of gaze for a live session: a recording played back, the simulator, the mouse or a
// tracker. next() returns the newest sample at time `now_us` (sources may block or not).
class GazeSource {
 public:
  virtual ~GazeSource() = default;
  virtual std::optional<GazeSample> sample_at(std::int64_t now_us) = 0;
};

}  // namespace gazecast::gaze
