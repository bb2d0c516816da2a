// gazecast-gaze: look at gaze recordings and make simulated ones.
//   gazecast-gaze summary FILE [--json PATH]   samples, valid fraction, rate, duration, I-VT
//   gazecast-gaze simulate --out FILE.csv      a plain gazecast CSV of a simulated viewer
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/gaze_sim/ivt.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/simulate.hpp"
#include "gazecast/gaze_sim/summary.hpp"

namespace gz = gazecast::gaze;

namespace {

struct SummaryConfig {
  std::string file;
  std::string json_path;
  bool strict = false;
  int width = 0, height = 0;
  double ppd = 0;
  double diagonal_inch = 24.0, distance_m = 0.6;
  double threshold = 30.0;
  double min_confidence = 0.6;
};

struct SimulateConfig {
  std::string out;
  std::string mode = "viewing";
  double duration_s = 10.0;
  std::uint64_t seed = 1;
  double rate_hz = 1000.0;
  int width = 1920, height = 1080;
  double ppd = 0;
  double diagonal_inch = 24.0, distance_m = 0.6;
  double latency_ms = 0, noise_deg = 0.03;
  int grid_columns = 16, grid_rows = 16;
  std::size_t scatter_count = 256;
  double hold_ms = 100;
  int users = 2;
};

constexpr int kAssumedWidth = 1920, kAssumedHeight = 1080;

[[noreturn]] void fail(const std::string& message) { throw gazecast::ErrorException({message}); }

int run_summary(const SummaryConfig& c) {
  gz::ReadOptions opt;
  opt.strict = c.strict;
  opt.screen_width_px = c.width;
  opt.screen_height_px = c.height;
  opt.pupil_min_confidence = c.min_confidence;
  // The display the --diagonal 24 / --distance 0.6 defaults describe (the thesis' monitor).
  opt.normalised_screen_width_px = kAssumedWidth;
  opt.normalised_screen_height_px = kAssumedHeight;
  auto rec = gz::read_recording(c.file, opt);
  if (!rec) fail(rec.error());
  const auto& s = rec->stream;
  int w = s.screen_width_px > 0 ? s.screen_width_px : 1920, h = s.screen_height_px > 0 ? s.screen_height_px : 1080;
  double ppd = c.ppd > 0 ? c.ppd : gz::pixels_per_degree(w, h, c.diagonal_inch, c.distance_m);
  gz::IvtOptions ivt;
  ivt.pixels_per_degree = ppd;
  ivt.velocity_threshold_deg_s = c.threshold;
  auto sum = gz::summarize(s, ivt);

  std::printf("gazecast gaze summary: %s\n", c.file.c_str());
  std::printf("  format        %s (%s)\n", gz::to_string(rec->report.format), s.format.c_str());
  if (rec->report.screen_assumed)
    std::printf("  screen        %dx%d px (assumed: the file's positions are normalised and it states no size; "
                "--width/--height change it)\n",
                s.screen_width_px, s.screen_height_px);
  else if (s.screen_width_px > 0)
    std::printf("  screen        %dx%d px\n", s.screen_width_px, s.screen_height_px);
  if (rec->report.calibration_rows)
    std::printf("  calibration   %zu rows of calibration/validation data (not samples)\n", rec->report.calibration_rows);
  std::printf("  samples       %zu (%zu valid, %.1f%%)\n", sum.samples, sum.valid_samples, 100.0 * sum.valid_fraction);
  if (s.nominal_rate_hz > 0)
    std::printf("  rate          %.2f Hz (the file says %.2f Hz)\n", sum.rate_hz, s.nominal_rate_hz);
  else
    std::printf("  rate          %.2f Hz\n", sum.rate_hz);
  std::printf("  duration      %.3f s\n", sum.duration_s);
  std::printf("  I-VT          %zu fixations, %zu saccades (%.0f deg/s, %.2f px/deg)\n", sum.fixations, sum.saccades,
              c.threshold, ppd);
  if (rec->report.skipped_rows) std::printf("  skipped rows  %zu\n", rec->report.skipped_rows);
  for (const auto& wmsg : rec->report.warnings) std::fprintf(stderr, "gazecast-gaze: warning: %s\n", wmsg.c_str());

  if (!c.json_path.empty()) {
    nlohmann::json j;
    j["file"] = c.file;
    j["format"] = gz::to_string(rec->report.format);
    j["samples"] = sum.samples;
    j["valid_samples"] = sum.valid_samples;
    j["valid_fraction"] = sum.valid_fraction;
    j["rate_hz"] = sum.rate_hz;
    j["nominal_rate_hz"] = s.nominal_rate_hz;
    j["duration_s"] = sum.duration_s;
    j["fixations"] = sum.fixations;
    j["saccades"] = sum.saccades;
    j["pixels_per_degree"] = ppd;
    j["velocity_threshold_deg_s"] = c.threshold;
    j["screen_width_px"] = s.screen_width_px;
    j["screen_height_px"] = s.screen_height_px;
    j["screen_assumed"] = rec->report.screen_assumed;
    j["calibration_rows"] = rec->report.calibration_rows;
    j["skipped_rows"] = rec->report.skipped_rows;
    j["reordered_samples"] = rec->report.reordered;
    j["warnings"] = rec->report.warnings;
    if (auto st = gazecast::write_json_atomic(c.json_path, j); !st) fail(st.error().message);
    std::printf("  summary JSON  %s\n", c.json_path.c_str());
  }
  return gazecast::kExitOk;
}

void write_stream(const std::filesystem::path& path, const gz::GazeStream& s) {
  if (auto st = gazecast::write_text_atomic(path, gz::format_csv(s)); !st) fail(st.error().message);
  std::printf("  wrote %s: %zu samples, %s\n", path.string().c_str(), s.samples.size(), s.source.c_str());
}

int run_simulate(const SimulateConfig& c) {
  double ppd = c.ppd > 0 ? c.ppd : gz::pixels_per_degree(c.width, c.height, c.diagonal_inch, c.distance_m);
  const std::filesystem::path out(c.out);
  if (c.mode == "viewing") {
    gz::ViewingParams p;
    p.seed = c.seed;
    p.rate_hz = c.rate_hz;
    p.width_px = c.width;
    p.height_px = c.height;
    p.pixels_per_degree = ppd;
    p.latency_ms = c.latency_ms;
    p.noise_deg = c.noise_deg;
    write_stream(out, gz::simulate_viewing(p, c.duration_s));
  } else if (c.mode == "grid" || c.mode == "scatter") {
    auto pts = c.mode == "grid" ? gz::grid_gazes(c.width, c.height, c.grid_columns, c.grid_rows)
                                : gz::scatter_gazes(c.width, c.height, c.scatter_count, c.seed);
    auto hold = static_cast<std::int64_t>(c.hold_ms * 1000.0);
    write_stream(out, gz::points_as_stream(pts, c.width, c.height, hold, c.rate_hz));
  } else if (c.mode == "wall") {
    gz::WallUsersParams p;
    p.users = c.users;
    p.seed = c.seed;
    p.rate_hz = c.rate_hz;
    auto streams = gz::simulate_wall_users(p, c.duration_s);
    for (std::size_t u = 0; u < streams.size(); ++u) {
      auto path = out;
      if (streams.size() > 1)
        path = out.parent_path() / (out.stem().string() + "-user" + std::to_string(u + 1) + out.extension().string());
      write_stream(path, streams[u]);
    }
  }
  return gazecast::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Gaze recordings and simulated gaze for gazecast: summarise a recording (Tobii, EyeLink, Pupil, CSV; "
               "the format is detected from the content) or write a simulated one as CSV",
               "gazecast-gaze"};
  app.require_subcommand(1);
  gazecast::add_log_level_option(app);

  SummaryConfig sc;
  auto* summary = app.add_subcommand("summary", "Print samples, valid fraction, rate, duration, fixations and saccades");
  summary->add_option("file", sc.file, "Recording: Tobii TSV, EyeLink ASC, Pupil gaze_positions.csv or gazecast CSV")
      ->required()
      ->check(CLI::ExistingFile);
  summary->add_option("--json", sc.json_path, "Also write the summary as JSON (samples, rate_hz, duration_s, valid_fraction, ...)");
  summary->add_flag("--strict", sc.strict, "Stop at the first malformed row instead of skipping and counting it");
  summary->add_option("--width", sc.width,
                      "Screen width in pixels where the file gives none (needed for Pupil's normalised positions; "
                      "Tobii's normalised positions assume 1920, the 24\" display of --diagonal/--distance)")
      ->check(CLI::PositiveNumber);
  summary->add_option("--height", sc.height, "Screen height in pixels where the file gives none (Tobii normalised: 1080 assumed)")
      ->check(CLI::PositiveNumber);
  summary->add_option("--ppd", sc.ppd, "Pixels per degree for I-VT (default: from --diagonal and --distance)")
      ->check(CLI::PositiveNumber);
  summary->add_option("--diagonal", sc.diagonal_inch, "Screen diagonal in inches")->capture_default_str()->check(CLI::PositiveNumber);
  summary->add_option("--distance", sc.distance_m, "Viewing distance in metres")->capture_default_str()->check(CLI::PositiveNumber);
  summary->add_option("--velocity-threshold", sc.threshold, "I-VT threshold in deg/s")->capture_default_str()->check(CLI::PositiveNumber);
  summary->add_option("--min-confidence", sc.min_confidence, "Pupil: lowest confidence counted as valid")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));

  SimulateConfig mc;
  auto* simulate = app.add_subcommand("simulate", "Write a simulated gaze stream as a plain gazecast CSV (t_us,x_px,y_px,valid)");
  simulate->add_option("--out", mc.out, "Output CSV (written atomically)")->required();
  simulate->add_option("--mode", mc.mode, "viewing (realistic viewer), grid, scatter (benchmark gazes) or wall (head-tracked users)")
      ->capture_default_str()
      ->check(CLI::IsMember({"viewing", "grid", "scatter", "wall"}));
  simulate->add_option("--duration-s", mc.duration_s, "Duration in seconds (viewing, wall)")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--seed", mc.seed, "Random seed: the same seed gives the same file")->capture_default_str();
  simulate->add_option("--rate-hz", mc.rate_hz, "Sample rate")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--width", mc.width, "Screen width in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--height", mc.height, "Screen height in pixels")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--ppd", mc.ppd, "Pixels per degree (default: from --diagonal and --distance)")->check(CLI::PositiveNumber);
  simulate->add_option("--diagonal", mc.diagonal_inch, "Screen diagonal in inches")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--distance", mc.distance_m, "Viewing distance in metres")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--latency-ms", mc.latency_ms, "Tracker latency (viewing)")->capture_default_str()->check(CLI::NonNegativeNumber);
  simulate->add_option("--noise-deg", mc.noise_deg, "Tracker noise, deg RMS per axis (viewing)")->capture_default_str()->check(CLI::NonNegativeNumber);
  simulate->add_option("--columns", mc.grid_columns, "Grid columns (grid)")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--rows", mc.grid_rows, "Grid rows (grid)")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--count", mc.scatter_count, "Number of scattered gazes (scatter)")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--hold-ms", mc.hold_ms, "How long each grid/scatter gaze is held")->capture_default_str()->check(CLI::PositiveNumber);
  simulate->add_option("--users", mc.users, "Users in front of the wall (wall); several users give FILE-userN.csv")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));

  return gazecast::run_app(app, argc, argv, [&] {
    if (summary->parsed()) return run_summary(sc);
    return run_simulate(mc);
  });
}
