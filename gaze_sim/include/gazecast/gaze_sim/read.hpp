#pragma once
// Readers for recorded gaze: Tobii (Pro Lab / Pro SDK TSV, Tobii Studio TSV), EyeLink ASC,
// Pupil Core (gaze_positions.csv, gaze_positions_on_surface_*.csv) and the plain gazecast CSV.
// The format is detected from the content, never from the file name.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/gaze_sim/result.hpp"
#include "gazecast/gaze_sim/sample.hpp"

namespace gazecast::gaze {

enum class Format { unknown, tobii_pro_lab, tobii_studio, eyelink_asc, pupil_gaze, pupil_surface, csv };
const char* to_string(Format f);  // "tobii-pro-lab", "tobii-studio", "eyelink-asc", ...

// Which eye a binocular recording's position comes from.
enum class EyeChoice { average, left, right };

struct ReadOptions {
  // strict: the first malformed row stops the read with "file:line: expected ...".
  // Otherwise malformed rows are skipped and counted (ReadReport::skipped_rows).
  bool strict = false;
  // Screen size in pixels. Needed for normalised positions (Pupil); overrides nothing that the
  // file states itself, except where the file says nothing.
  int screen_width_px = 0;
  int screen_height_px = 0;
  // Tobii exports with normalised (0..1) positions and no screen size anywhere: scaled to this
  // size instead (0: refuse them). gazecast-gaze passes 1920x1080, the display its --diagonal
  // 24 and --distance 0.6 defaults describe (the thesis' monitor).
  int normalised_screen_width_px = 0;
  int normalised_screen_height_px = 0;
  double pupil_min_confidence = 0.6;  // Pupil Labs' own recommendation for usable gaze
  EyeChoice eye = EyeChoice::average;
};

struct ReadReport {
  Format format = Format::unknown;
  std::size_t skipped_rows = 0;     // malformed rows left out (lenient mode)
  std::size_t reordered = 0;        // samples that came out of time order and were sorted
  std::size_t calibration_rows = 0; // EyeLink calibration / validation data rows (not samples)
  // Normalised (0..1) positions scaled to ReadOptions::normalised_screen_*: the file and the
  // caller gave no screen size, so this one was assumed.
  bool screen_assumed = false;
  std::vector<std::string> warnings;  // "file:line: what", the first few only
};

struct Recording {
  GazeStream stream;
  ReadReport report;
};

// Looks at the first lines of a file's text and names its format (Format::unknown if none).
Format detect_format(std::string_view text);

// Parses a whole recording held in memory; `source` names it in messages ("file.tsv:12: ...").
GazeResult<Recording> parse_recording(std::string_view text, const std::string& source,
                                      const ReadOptions& options = {});
// Reads and parses a file.
GazeResult<Recording> read_recording(const std::filesystem::path& path, const ReadOptions& options = {});

// The plain gazecast CSV: "t_us,x_px,y_px,valid[,head_x_m,head_y_m,head_z_m]" with a comment
// line carrying the screen size. Invalid samples without a position are written as "nan".
std::string format_csv(const GazeStream& stream);

}  // namespace gazecast::gaze
