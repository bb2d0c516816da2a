// Every gaze reader (Tobii Pro Lab / Studio TSV, EyeLink ASC, Pupil Core CSVs, gazecast CSV)
// through format detection and parse_recording, lenient and strict. The first byte picks the
// options. A recording that parses must come out sorted by time, and the CSV it writes must parse
// again to the same samples.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_util.hpp"
#include "gazecast/gaze_sim/read.hpp"

using namespace gazecast::gaze;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::uint8_t c = data[0];
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  (void)detect_format(text);
  ReadOptions options;
  options.strict = c & 1;
  options.eye = static_cast<EyeChoice>((c >> 1) % 3);
  if (c & 8) {
    options.screen_width_px = 1920;
    options.screen_height_px = 1080;
  }
  if (c & 16) {  // gazecast-gaze's assumed screen for normalised Tobii positions
    options.normalised_screen_width_px = 1920;
    options.normalised_screen_height_px = 1080;
  }
  auto r = parse_recording(text, "fuzz", options);
  if (!r.ok()) {
    GAZECAST_FUZZ_CHECK(!r.error().empty());
    return 0;
  }
  const GazeStream& s = r.value().stream;
  const auto& samples = s.samples;
  GAZECAST_FUZZ_CHECK(!samples.empty());
  for (std::size_t i = 1; i < samples.size(); ++i) GAZECAST_FUZZ_CHECK(samples[i - 1].t_us <= samples[i].t_us);
  // The round trip docs/RELIABILITY.md claims: the gazecast CSV it writes parses again, to the
  // same samples (times exact, positions to the CSV's 0.01 px, head positions to 0.1 mm), the
  // same validity and the same screen size.
  const std::string csv = format_csv(s);
  auto again = parse_recording(csv, "fuzz-csv", {});
  GAZECAST_FUZZ_CHECK(again.ok());
  const GazeStream& t = again.value().stream;
  GAZECAST_FUZZ_CHECK(t.samples.size() == samples.size());
  GAZECAST_FUZZ_CHECK(t.screen_width_px == s.screen_width_px && t.screen_height_px == s.screen_height_px);
  auto near = [](double a, double b, double step) { return std::abs(a - b) <= step + 1e-12 * std::abs(a); };
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const GazeSample &a = samples[i], &b = t.samples[i];
    GAZECAST_FUZZ_CHECK(a.t_us == b.t_us);
    const bool finite = std::isfinite(a.x_px) && std::isfinite(a.y_px);
    GAZECAST_FUZZ_CHECK(finite == (std::isfinite(b.x_px) && std::isfinite(b.y_px)));
    if (finite) {
      GAZECAST_FUZZ_CHECK(near(a.x_px, b.x_px, 0.005) && near(a.y_px, b.y_px, 0.005));
      GAZECAST_FUZZ_CHECK(a.valid == b.valid);
    } else {
      GAZECAST_FUZZ_CHECK(!b.valid || a.valid);
    }
    GAZECAST_FUZZ_CHECK(a.head.has_value() == b.head.has_value());
    if (a.head && b.head)
      GAZECAST_FUZZ_CHECK(near(a.head->x_m, b.head->x_m, 5e-5) && near(a.head->y_m, b.head->y_m, 5e-5) &&
                          near(a.head->z_m, b.head->z_m, 5e-5));
  }
  return 0;
}
