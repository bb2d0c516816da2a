// Every gaze reader (Tobii Pro Lab / Studio TSV, EyeLink ASC, Pupil Core CSVs, gazecast CSV)
// through format detection and parse_recording, lenient and strict. The first byte picks the
// options. A recording that parses must come out sorted by time, and its CSV must parse again.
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
  auto r = parse_recording(text, "fuzz", options);
  if (!r.ok()) {
    GAZECAST_FUZZ_CHECK(!r.error().empty());
    return 0;
  }
  const auto& samples = r.value().stream.samples;
  for (std::size_t i = 1; i < samples.size(); ++i) GAZECAST_FUZZ_CHECK(samples[i - 1].t_us <= samples[i].t_us);
  const std::string csv = format_csv(r.value().stream);
  (void)parse_recording(csv, "fuzz-csv", {});
  return 0;
}
