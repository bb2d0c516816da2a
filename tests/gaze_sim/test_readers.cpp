// Readers: the sample recordings in tests/data/gaze (counts in tests/data/gaze/README.md),
// detection by content, and bad input (truncated, garbage) that must give errors, not crashes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/summary.hpp"

namespace gz = gazecast::gaze;

namespace {

std::string data(const std::string& name) { return std::string(GAZECAST_TEST_DATA_DIR) + "/gaze/" + name; }

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

gz::Recording load(const std::string& name, gz::ReadOptions opt = {}) {
  auto r = gz::read_recording(data(name), opt);
  if (!r) ADD_FAILURE() << r.error();
  return r ? std::move(r).value() : gz::Recording{};
}

std::size_t valid_count(const gz::GazeStream& s) {
  std::size_t n = 0;
  for (const auto& g : s.samples) n += g.valid;
  return n;
}

gz::ReadOptions screen(int w, int h) {
  gz::ReadOptions o;
  o.screen_width_px = w;
  o.screen_height_px = h;
  return o;
}

}  // namespace

TEST(GazeReaders, TobiiProLabSampleFile) {
  auto r = load("tobii_pro_lab.tsv");
  EXPECT_EQ(r.report.format, gz::Format::tobii_pro_lab);
  EXPECT_EQ(r.stream.format, "tobii");
  // 240 eye-tracker rows; the event row and the 3 mouse rows are not samples.
  ASSERT_EQ(r.stream.samples.size(), 240u);
  EXPECT_EQ(valid_count(r.stream), 228u);  // 12 blink rows with both eyes invalid
  EXPECT_EQ(r.report.skipped_rows, 0u);
  EXPECT_EQ(r.stream.screen_width_px, 1920);
  EXPECT_EQ(r.stream.screen_height_px, 1080);
  EXPECT_EQ(r.stream.origin_us, 1051981650);
  EXPECT_EQ(r.stream.samples.front().t_us, 0);
  EXPECT_EQ(r.stream.samples.back().t_us, 199166);  // microseconds, as the header says
  EXPECT_NEAR(gz::estimate_rate_hz(r.stream), 1200.0, 0.5);
  EXPECT_DOUBLE_EQ(r.stream.samples[0].x_px, 960);
  EXPECT_DOUBLE_EQ(r.stream.samples[0].y_px, 540);
  EXPECT_TRUE(r.stream.samples[40].valid);  // one eye lost: the average still comes from the other
  EXPECT_FALSE(r.stream.samples[150].valid);
  EXPECT_TRUE(std::isnan(r.stream.samples[150].x_px));
}

TEST(GazeReaders, TobiiStudioSampleFile) {
  auto r = load("tobii_studio.tsv");
  EXPECT_EQ(r.report.format, gz::Format::tobii_studio);
  ASSERT_EQ(r.stream.samples.size(), 120u);
  EXPECT_EQ(valid_count(r.stream), 108u);  // 9 blink rows (code 4) + 3 rows with code 2 on both eyes
  // Millisecond timestamps of a 60 Hz tracker step 16, 17, 17 ...: still 60 Hz.
  EXPECT_NEAR(gz::estimate_rate_hz(r.stream), 60.0, 0.05);
  EXPECT_EQ(r.stream.samples.back().t_us, 1983000);
  // Rows 10..12: right eye code 4, position -1 -> left eye alone, valid.
  EXPECT_TRUE(r.stream.samples[10].valid);
  EXPECT_GT(r.stream.samples[10].x_px, 600);
  EXPECT_FALSE(r.stream.samples[30].valid);
  EXPECT_FALSE(r.stream.samples[60].valid);
}

TEST(GazeReaders, EyeLinkMonocularSampleFile) {
  auto r = load("eyelink_mono.asc");
  EXPECT_EQ(r.report.format, gz::Format::eyelink_asc);
  EXPECT_EQ(r.stream.format, "eyelink");
  ASSERT_EQ(r.stream.samples.size(), 300u);  // EFIX/ESACC/SBLINK/MSG lines are not samples
  EXPECT_EQ(valid_count(r.stream), 280u);    // 20 blink samples with '.'
  EXPECT_EQ(r.stream.screen_width_px, 1920);
  EXPECT_EQ(r.stream.screen_height_px, 1080);
  EXPECT_DOUBLE_EQ(r.stream.nominal_rate_hz, 1000.0);
  EXPECT_NEAR(gz::estimate_rate_hz(r.stream), 1000.0, 1e-9);
  EXPECT_EQ(r.stream.origin_us, 2252663000);
  EXPECT_DOUBLE_EQ(r.stream.samples[0].x_px, 961.0);
  EXPECT_FALSE(r.stream.samples[205].valid);
  EXPECT_TRUE(r.report.warnings.empty());
}

TEST(GazeReaders, EyeLinkBinocularTwoBlocks) {
  auto r = load("eyelink_bino.asc");
  ASSERT_EQ(r.stream.samples.size(), 200u);
  EXPECT_EQ(valid_count(r.stream), 190u);  // 10 samples with both eyes '.', 6 with one eye
  EXPECT_EQ(r.stream.screen_width_px, 1280);
  EXPECT_EQ(r.stream.screen_height_px, 1024);
  auto sum = gz::summarize(r.stream, {.pixels_per_degree = 30});
  EXPECT_NEAR(sum.rate_hz, 500.0, 1e-9);        // the 1 s gap between the blocks is not a step
  EXPECT_NEAR(sum.duration_s, 1.396, 1e-9);     // first to last sample: 1396 ms, the gap included
  // Row 60: right eye missing, so the position is the left eye's (x - 1), not the average.
  const auto& g = r.stream.samples[60];
  EXPECT_TRUE(g.valid);
  EXPECT_NEAR(g.x_px, 640 + 0.5 * std::sin(60.0) - 1, 0.06);
  // Both eyes averaged elsewhere, or one chosen.
  EXPECT_NEAR(r.stream.samples[0].x_px, 640.0, 0.06);
  gz::ReadOptions right;
  right.eye = gz::EyeChoice::right;
  auto rr = load("eyelink_bino.asc", right);
  EXPECT_EQ(valid_count(rr.stream), 184u);  // right eye alone: 16 samples without it
  EXPECT_NEAR(rr.stream.samples[0].x_px, 641.0, 0.06);
}

TEST(GazeReaders, PupilGazePositionsNeedScreenSize) {
  auto no_size = gz::read_recording(data("gaze_positions.csv"));
  ASSERT_FALSE(no_size);
  EXPECT_NE(no_size.error().find("gaze_positions.csv:1:"), std::string::npos) << no_size.error();
  EXPECT_NE(no_size.error().find("screen size"), std::string::npos) << no_size.error();

  auto r = load("gaze_positions.csv", screen(1920, 1080));
  EXPECT_EQ(r.report.format, gz::Format::pupil_gaze);
  ASSERT_EQ(r.stream.samples.size(), 200u);
  EXPECT_EQ(valid_count(r.stream), 184u);  // 16 rows below confidence 0.6
  EXPECT_EQ(r.report.reordered, 1u);       // rows 70 and 71 are swapped in the file
  EXPECT_NEAR(gz::estimate_rate_hz(r.stream), 200.0, 0.01);
  for (std::size_t i = 1; i < r.stream.samples.size(); ++i) EXPECT_LT(r.stream.samples[i - 1].t_us, r.stream.samples[i].t_us);
  // norm_pos has its origin bottom-left: (0.25, 0.75) is in the upper-left quarter.
  const auto& late = r.stream.samples[150 + 10];
  EXPECT_NEAR(late.x_px, 0.25 * 1920, 5);
  EXPECT_NEAR(late.y_px, 0.25 * 1080, 5);

  gz::ReadOptions strict_conf = screen(1920, 1080);
  strict_conf.pupil_min_confidence = 0.965;  // rows alternate 0.97, 0.96, 0.95
  auto r2 = load("gaze_positions.csv", strict_conf);
  EXPECT_LT(valid_count(r2.stream), 80u);
}

TEST(GazeReaders, PupilSurfaceFile) {
  auto r = load("gaze_positions_on_surface_Screen.csv", screen(1920, 1080));
  EXPECT_EQ(r.report.format, gz::Format::pupil_surface);
  ASSERT_EQ(r.stream.samples.size(), 100u);
  EXPECT_EQ(valid_count(r.stream), 85u);  // 10 off the surface, 5 low confidence
  EXPECT_NEAR(gz::estimate_rate_hz(r.stream), 120.0, 0.05);
}

TEST(GazeReaders, PlainCsvFile) {
  auto r = load("plain.csv");
  EXPECT_EQ(r.report.format, gz::Format::csv);
  ASSERT_EQ(r.stream.samples.size(), 100u);
  EXPECT_EQ(valid_count(r.stream), 95u);
  EXPECT_EQ(r.stream.screen_width_px, 1920);  // from the comment line
  EXPECT_DOUBLE_EQ(r.stream.nominal_rate_hz, 250);
  auto sum = gz::summarize(r.stream, {.pixels_per_degree = 40});
  EXPECT_NEAR(sum.rate_hz, 250.0, 1e-9);
  EXPECT_NEAR(sum.duration_s, 0.396, 1e-9);  // 100 samples at 4 ms: 99 steps, first to last
  EXPECT_NEAR(sum.valid_fraction, 0.95, 1e-12);
}

TEST(GazeReaders, CsvRoundTripKeepsHeadPositions) {
  gz::GazeStream s;
  s.source = "test";
  s.format = "simulated";
  s.screen_width_px = 640;
  s.screen_height_px = 480;
  s.samples = {{0, 10.5, 20.25, true, gz::HeadPosition{1.0, 1.7, 2.5}},
               {16667, std::nan(""), std::nan(""), false, gz::HeadPosition{1.1, 1.7, 2.4}},
               {33333, 30, 40, true, std::nullopt}};
  auto r = gz::parse_recording(gz::format_csv(s), "roundtrip");
  ASSERT_TRUE(r) << r.error();
  ASSERT_EQ(r->stream.samples.size(), 3u);
  EXPECT_EQ(r->stream.screen_width_px, 640);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].x_px, 10.5);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].y_px, 20.25);
  ASSERT_TRUE(r->stream.samples[0].head);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].head->z_m, 2.5);
  EXPECT_FALSE(r->stream.samples[1].valid);
  EXPECT_FALSE(r->stream.samples[2].head);
  EXPECT_EQ(r->stream.samples[2].t_us, 33333);
}

TEST(GazeReaders, DetectionIsByContentNotName) {
  // An EyeLink file called .csv and a Tobii export called .asc are still read as what they are.
  auto asc = gz::parse_recording(slurp(data("eyelink_mono.asc")), "misnamed.csv");
  ASSERT_TRUE(asc) << asc.error();
  EXPECT_EQ(asc->report.format, gz::Format::eyelink_asc);
  auto tsv = gz::parse_recording(slurp(data("tobii_studio.tsv")), "misnamed.asc");
  ASSERT_TRUE(tsv) << tsv.error();
  EXPECT_EQ(tsv->report.format, gz::Format::tobii_studio);
  EXPECT_EQ(gz::detect_format("t_us,x,y\n0,1,2\n"), gz::Format::csv);
  EXPECT_EQ(gz::detect_format("0,1,2,1\n"), gz::Format::csv);
  EXPECT_EQ(gz::detect_format("hello world\n"), gz::Format::unknown);
  EXPECT_EQ(gz::detect_format(""), gz::Format::unknown);
}

TEST(GazeReaders, TobiiProLabCommaDecimalsAndMillisecondTimestamps) {
  std::string tsv =
      "Recording timestamp\tSensor\tGaze point X\tGaze point Y\tValidity left\tValidity right\n"
      "0\tEye Tracker\t100,5\t200,25\tValid\tValid\n"
      "8,333\tEye Tracker\t101\t201\tValid\tInvalid\n"
      "16,667\tEye Tracker\t\t\tInvalid\tInvalid\n"
      "25\tEye Tracker\t102\t202\tValid\tValid\n";
  auto r = gz::parse_recording(tsv, "comma.tsv");
  ASSERT_TRUE(r) << r.error();
  ASSERT_EQ(r->stream.samples.size(), 4u);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].x_px, 100.5);
  EXPECT_EQ(r->stream.samples[1].t_us, 8333);  // no unit in the header: small steps mean ms
  EXPECT_FALSE(r->stream.samples[2].valid);
  EXPECT_NEAR(gz::estimate_rate_hz(r->stream), 120.0, 0.1);
}

TEST(GazeReaders, TobiiStudioNormalisedPositionsAreScaled) {
  std::string tsv =
      "Timestamp\tLGazePos2dx\tLGazePos2dy\tLValidity\tRGazePos2dx\tRGazePos2dy\tRValidity\n"
      "0\t0.5\t0.5\t0\t0.5\t0.5\t0\n"
      "17\t0.25\t0.75\t0\t-1\t-1\t4\n";
  EXPECT_FALSE(gz::parse_recording(tsv, "norm.tsv"));
  gz::ReadOptions o = screen(1000, 800);
  auto r = gz::parse_recording(tsv, "norm.tsv", o);
  ASSERT_TRUE(r) << r.error();
  EXPECT_DOUBLE_EQ(r->stream.samples[1].x_px, 250);
  EXPECT_DOUBLE_EQ(r->stream.samples[1].y_px, 600);
}

// Cuts every sample file in the middle of a line: never a crash; strict mode names the line.
TEST(GazeReadersBadInput, TruncatedFilesGiveLineNumbers) {
  struct Case {
    const char* file;
    std::size_t keep;  // bytes kept
  };
  for (const auto& c : {Case{"tobii_pro_lab.tsv", 15000}, Case{"tobii_studio.tsv", 3000}, Case{"eyelink_mono.asc", 5000},
                        Case{"eyelink_bino.asc", 6000}, Case{"gaze_positions.csv", 9000},
                        Case{"gaze_positions_on_surface_Screen.csv", 3000}, Case{"plain.csv", 1200}}) {
    std::string text = slurp(data(c.file));
    ASSERT_GT(text.size(), c.keep) << c.file;
    std::string cut = text.substr(0, c.keep);
    // Step back to a sample line (they start with a digit), then cut it after its first field.
    std::size_t last_nl;
    while (true) {
      last_nl = cut.rfind('\n');
      ASSERT_NE(last_nl, std::string::npos) << c.file;
      if (last_nl + 1 < cut.size() && std::isdigit(static_cast<unsigned char>(cut[last_nl + 1]))) break;
      cut.resize(last_nl);
    }
    std::size_t line = static_cast<std::size_t>(std::count(cut.begin(), cut.end(), '\n')) + 1;
    std::size_t cut_at = cut.find_first_of("\t, ", last_nl + 1);
    ASSERT_NE(cut_at, std::string::npos) << c.file;
    cut.resize(std::min(cut.size(), cut_at + 2));  // the timestamp and one more character

    gz::ReadOptions strict = screen(1920, 1080);
    strict.strict = true;
    auto bad = gz::parse_recording(cut, c.file, strict);
    ASSERT_FALSE(bad) << c.file;
    const std::string where = std::string(c.file) + ":" + std::to_string(line) + ":";
    EXPECT_NE(bad.error().find(where), std::string::npos) << c.file << ": " << bad.error();
    EXPECT_NE(bad.error().find("expected"), std::string::npos) << bad.error();

    gz::ReadOptions lenient = screen(1920, 1080);
    auto ok = gz::parse_recording(cut, c.file, lenient);
    ASSERT_TRUE(ok) << c.file << ": " << ok.error();
    EXPECT_EQ(ok->report.skipped_rows, 1u) << c.file;
    ASSERT_FALSE(ok->report.warnings.empty());
    EXPECT_NE(ok->report.warnings.front().find(where), std::string::npos) << ok->report.warnings.front();
  }
}

TEST(GazeReadersBadInput, EyeLinkWithoutEndIsReportedAsTruncated) {
  std::string text = slurp(data("eyelink_mono.asc"));
  text = text.substr(0, text.rfind("EFIX L"));  // drop the last EFIX and END
  gz::ReadOptions strict;
  strict.strict = true;
  auto bad = gz::parse_recording(text, "cut.asc", strict);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("START"), std::string::npos) << bad.error();
  EXPECT_NE(bad.error().find("line 18"), std::string::npos) << bad.error();  // where START is
  auto lenient = gz::parse_recording(text, "cut.asc");
  ASSERT_TRUE(lenient) << lenient.error();
  EXPECT_EQ(lenient->stream.samples.size(), 300u);
  EXPECT_FALSE(lenient->report.warnings.empty());
}

TEST(GazeReadersBadInput, GarbageAndEmptyFilesAreErrors) {
  auto empty = gz::parse_recording("", "empty.tsv");
  ASSERT_FALSE(empty);
  EXPECT_NE(empty.error().find("empty.tsv:1:"), std::string::npos) << empty.error();
  std::string junk;
  for (int i = 0; i < 5000; ++i) junk.push_back(static_cast<char>((i * 7919 + 13) % 256));
  auto bin = gz::parse_recording(junk, "junk.bin");
  ASSERT_FALSE(bin);
  EXPECT_NE(bin.error().find("not a gaze recording"), std::string::npos) << bin.error();
  auto text = gz::parse_recording("\n\nthis is a shopping list\nmilk\n", "list.txt");
  ASSERT_FALSE(text);
  EXPECT_NE(text.error().find("list.txt:3:"), std::string::npos) << text.error();
  auto missing = gz::read_recording(data("does_not_exist.tsv"));
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().find("cannot open"), std::string::npos);
}

TEST(GazeReadersBadInput, GarbageRowsInsideAFile) {
  std::string csv = "t_us,x,y,valid\n0,1,2,1\n1000,abc,2,1\n2000,3,4,maybe\n3000,5,6,1\n";
  auto lenient = gz::parse_recording(csv, "rows.csv");
  ASSERT_TRUE(lenient) << lenient.error();
  EXPECT_EQ(lenient->stream.samples.size(), 2u);
  EXPECT_EQ(lenient->report.skipped_rows, 2u);
  EXPECT_NE(lenient->report.warnings.at(0).find("rows.csv:3:"), std::string::npos);
  EXPECT_NE(lenient->report.warnings.at(1).find("rows.csv:4:"), std::string::npos);
  gz::ReadOptions strict;
  strict.strict = true;
  auto bad = gz::parse_recording(csv, "rows.csv", strict);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().find("rows.csv:3: expected numbers for x and y"), std::string::npos) << bad.error();
  // A file whose every row is bad is an error even in lenient mode.
  auto none = gz::parse_recording("t_us,x,y\nfoo,bar,baz\n", "none.csv");
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().find("no gaze samples"), std::string::npos) << none.error();
}

// Every prefix of every sample file (in steps of 61 bytes): a result or an error, never a crash.
TEST(GazeReadersBadInput, EveryPrefixIsHandled) {
  for (const char* f : {"tobii_pro_lab.tsv", "tobii_studio.tsv", "eyelink_mono.asc", "eyelink_bino.asc", "gaze_positions.csv",
                        "gaze_positions_on_surface_Screen.csv", "plain.csv"}) {
    const std::string text = slurp(data(f));
    std::size_t errors = 0, results = 0;
    for (std::size_t n = 0; n < text.size(); n += 61) {
      for (bool strict : {false, true}) {
        gz::ReadOptions o = screen(1920, 1080);
        o.strict = strict;
        auto r = gz::parse_recording(std::string_view(text).substr(0, n), f, o);
        if (r) {
          ++results;
          EXPECT_FALSE(r->stream.samples.empty());
        } else {
          ++errors;
          EXPECT_NE(r.error().find(f), std::string::npos) << r.error();
        }
      }
    }
    EXPECT_GT(results, 0u) << f;
    EXPECT_GT(errors, 0u) << f;
  }
}

// EyeLink ASC as edf2asc writes it (EyeLink 1000 Plus User Manual, "ASC file format"): a
// calibration before each recording block (">>>>>>> CALIBRATION" and indented numeric rows between
// "MSG ... !CAL" lines), two START..END blocks, and a gap of 3 missing samples in the second one.
// Expected values worked out from the text below, not from the reader.
std::string eyelink_with_calibration() {
  std::string t =
      "** CONVERTED FROM test.edf using edfapi 4.2.1 Linux\n"
      "** DATE: Thu Dec 17 12:00:00 2026\n"
      "**\n"
      "\n"
      "MSG\t1000 DISPLAY_COORDS 0 0 1279 1023\n"
      "MSG\t1500 !CAL\n"
      ">>>>>>> CALIBRATION (HV9,P-CR) FOR LEFT: <<<<<<<<<\n"
      "MSG\t1500 !CAL Calibration points:\n"
      "MSG\t1500 !CAL -32.6, -47.7        -0,    227\n"
      "MSG\t1500 !CAL eye check box: (L,R,T,B)\n"
      "\t  -65     6   -72     7\n"
      "MSG\t1500 !CAL href cal range: (L,R,T,B)\n"
      "\t-5037  5037 -3489  3847\n"
      "MSG\t1500 !CAL Cal coeff:(X=a+bx+cy+dxx+eyy,Y=f+gx+goaly+ixx+jyy)\n"
      "  -0.00043008  131.07  1.437  0.051949 -0.1007\n"
      "   227.35 -1.5024  153.47 -0.1679 -0.22845\n"
      "MSG\t1500 !CAL Corner correction:\n"
      "   9.5364e-06,  3.4194e-05\n"
      "MSG\t1501 !CAL CALIBRATION HV9 L LEFT    GOOD\n"
      "MSG\t1502 !CAL VALIDATION HV9 L LEFT  GOOD ERROR 0.27 avg. 0.83 max  OFFSET 0.11 deg. 3.7,2.4 pix.\n"
      "START\t10000 \tLEFT\tSAMPLES\tEVENTS\n"
      "PRESCALER\t1\n"
      "EVENTS\tGAZE\tLEFT\tRATE\t 500.00\tTRACKING\tCR\tFILTER\t2\n"
      "SAMPLES\tGAZE\tLEFT\tRATE\t 500.00\tTRACKING\tCR\tFILTER\t2\n";
  for (int i = 0; i < 10; ++i)  // 10000 .. 10018 ms
    t += std::to_string(10000 + 2 * i) + "\t  " + std::to_string(600 + i) + ".0\t  500.0\t  800.0\t...\n";
  t += "END\t10020 \tSAMPLES\tEVENTS\tRES\t  37.17\t  37.75\n"
       "MSG\t15000 !CAL\n"
       ">>>>>>> CALIBRATION (HV9,P-CR) FOR LEFT: <<<<<<<<<\n"
       "MSG\t15000 !CAL eye check box: (L,R,T,B)\n"
       "\t  -60     6   -70     7\n"
       "MSG\t15001 !CAL CALIBRATION HV9 L LEFT    GOOD\n"
       "START\t20000 \tLEFT\tSAMPLES\tEVENTS\n"
       "SAMPLES\tGAZE\tLEFT\tRATE\t 500.00\tTRACKING\tCR\tFILTER\t2\n"
       "SFIX L   20000\n";
  for (int i = 0; i < 10; ++i) {  // 20000 .. 20018 ms without 20006, 20008, 20010 (tracker gap)
    if (i >= 3 && i <= 5) continue;
    t += std::to_string(20000 + 2 * i) + "\t  " + std::to_string(700 + i) + ".0\t  400.0\t  810.0\t...\n";
  }
  t += "EFIX L   20000\t20018\t20\t  703.0\t  400.0\t    810\n"
       "END\t20020 \tSAMPLES\tEVENTS\tRES\t  37.17\t  37.75\n";
  return t;
}

TEST(GazeReaders, EyeLinkCalibrationRowsAreNotSamples) {
  for (bool strict : {false, true}) {
    gz::ReadOptions o;
    o.strict = strict;
    auto r = gz::parse_recording(eyelink_with_calibration(), "cal.asc", o);
    ASSERT_TRUE(r) << r.error();
    // 10 samples in the first block, 7 in the second; nothing else.
    ASSERT_EQ(r->stream.samples.size(), 17u);
    EXPECT_EQ(r->report.skipped_rows, 0u);
    EXPECT_TRUE(r->report.warnings.empty()) << r->report.warnings.front();
    // 5 indented rows in the first calibration, 1 in the second.
    EXPECT_EQ(r->report.calibration_rows, 6u);
    EXPECT_EQ(r->stream.origin_us, 10000 * 1000);
    EXPECT_EQ(r->stream.samples.back().t_us, (20018 - 10000) * 1000);
    EXPECT_DOUBLE_EQ(r->stream.samples[0].x_px, 600.0);
    EXPECT_DOUBLE_EQ(r->stream.samples[10].x_px, 700.0);
    EXPECT_DOUBLE_EQ(r->stream.samples[13].x_px, 706.0);  // after the gap
    EXPECT_EQ(r->stream.screen_width_px, 1280);
    auto sum = gz::summarize(r->stream, {.pixels_per_degree = 30});
    // First to last sample, 10000 to 20018 ms; the gap between the blocks and inside the second
    // one are part of the recording's span but not of its rate.
    EXPECT_NEAR(sum.duration_s, 10.018, 1e-9);
    EXPECT_NEAR(sum.rate_hz, 500.0, 1e-9);
    EXPECT_EQ(sum.valid_samples, 17u);
  }
}

TEST(GazeReaders, EyeLinkRowAtColumnZeroUnderACalibrationHeaderIsNotASample) {
  // Not every converter indents calibration rows: under a calibration header and before START
  // a numeric row is calibration data wherever it starts.
  std::string t = eyelink_with_calibration();
  t.insert(t.find("MSG\t1500 !CAL Calibration points:"), "5.0 3.0 2.0 1.0\n");
  auto r = gz::parse_recording(t, "cal0.asc");
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ(r->stream.samples.size(), 17u);
  EXPECT_EQ(r->report.calibration_rows, 7u);
}

// Tobii Studio with normalised positions and no screen size anywhere: scaled to the assumed
// display when the caller names one (gazecast-gaze passes 1920x1080), and flagged as assumed.
TEST(GazeReaders, TobiiNormalisedPositionsUseTheAssumedScreen) {
  std::string tsv = "Timestamp\tLGazePos2dx\tLGazePos2dy\tLValidity\tRGazePos2dx\tRGazePos2dy\tRValidity\n";
  // 60 Hz in milliseconds (0, 17, 33, 50 ...), rows 5..7 missing (a gap), then on to row 11.
  for (int i = 0; i < 12; ++i) {
    if (i >= 5 && i <= 7) continue;
    tsv += std::to_string((i * 1000 + 30) / 60) + "\t0.25\t0.5\t0\t0.75\t0.5\t0\n";
  }
  gz::ReadOptions o;
  o.normalised_screen_width_px = 1920;
  o.normalised_screen_height_px = 1080;
  auto r = gz::parse_recording(tsv, "norm.tsv", o);
  ASSERT_TRUE(r) << r.error();
  EXPECT_TRUE(r->report.screen_assumed);
  EXPECT_EQ(r->stream.screen_width_px, 1920);
  EXPECT_EQ(r->stream.screen_height_px, 1080);
  ASSERT_EQ(r->stream.samples.size(), 9u);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].x_px, 0.5 * (0.25 + 0.75) * 1920);  // 960
  EXPECT_DOUBLE_EQ(r->stream.samples[0].y_px, 540.0);
  auto sum = gz::summarize(r->stream, {.pixels_per_degree = 30});
  EXPECT_NEAR(sum.duration_s, 0.183, 1e-9);  // rows 0 and 11: 0 and (11000 + 30) / 60 = 183 ms
  EXPECT_NEAR(sum.rate_hz, 60.0, 0.5);       // the gap's 67 ms step is not an ordinary step
  // A size from the caller wins and is not "assumed".
  o.screen_width_px = 1000;
  o.screen_height_px = 800;
  auto given = gz::parse_recording(tsv, "norm.tsv", o);
  ASSERT_TRUE(given) << given.error();
  EXPECT_FALSE(given->report.screen_assumed);
  EXPECT_DOUBLE_EQ(given->stream.samples[0].x_px, 500.0);
  EXPECT_EQ(given->stream.screen_width_px, 1000);
}

TEST(GazeReaders, TobiiProLabNormalisedColumnsUseTheAssumedScreen) {
  // Pro Lab's "(MCSnorm)" columns: positions in 0..1 of the media.
  std::string tsv =
      "Recording timestamp [ms]\tGaze point X (MCSnorm)\tGaze point Y (MCSnorm)\tValidity left\tValidity right\n"
      "0\t0.5\t0.25\tValid\tValid\n"
      "8\t0.5\t0.75\tValid\tValid\n"
      "17\t\t\tInvalid\tInvalid\n"
      "25\t0.1\t0.9\tValid\tInvalid\n";
  gz::ReadOptions o;
  o.normalised_screen_width_px = 1920;
  o.normalised_screen_height_px = 1080;
  auto r = gz::parse_recording(tsv, "prolab-norm.tsv", o);
  ASSERT_TRUE(r) << r.error();
  EXPECT_TRUE(r->report.screen_assumed);
  ASSERT_EQ(r->stream.samples.size(), 4u);
  EXPECT_DOUBLE_EQ(r->stream.samples[0].x_px, 960.0);
  EXPECT_DOUBLE_EQ(r->stream.samples[1].y_px, 810.0);
  EXPECT_FALSE(r->stream.samples[2].valid);
  EXPECT_NEAR(r->stream.samples[3].x_px, 192.0, 1e-9);
  EXPECT_FALSE(gz::parse_recording(tsv, "prolab-norm.tsv"));  // no size at all: refused, as before
}

// The real EyeLink exports in the shared data folder (pymovements' test files, MIT). A user's
// clone has no such folder: the test says so and skips. Expected counts come from the files'
// text (sample lines start with a digit in column 0: `grep -c '^[0-9]'`), not from the reader.
TEST(GazeReaders, RealEyeLinkExports) {
  std::filesystem::path dir;
  if (const char* e = std::getenv("GAZECAST_GAZE_EXPORTS")) dir = e;
  else dir = std::filesystem::path(GAZECAST_SOURCE_DIR) / ".." / "shared" / "data" / "gaze" / "eyelink-pymovements";
  if (!std::filesystem::exists(dir / "eyelink_binocular_example.asc"))
    GTEST_SKIP() << "no real exports at " << dir << " (set GAZECAST_GAZE_EXPORTS to the eyelink-pymovements folder)";
  struct Want {
    const char* file;
    std::size_t samples;
    double first_ms, last_ms;
  };
  for (const auto& w : {Want{"eyelink_binocular_example.asc", 368, 1408660, 1409027},
                        Want{"eyelink_monocular_example.asc", 16, 2154556, 2339291},
                        Want{"eyelink_monocular_2khz_example.asc", 16, 2154556.5, 2339291.0},
                        Want{"eyelink_monocular_no_dummy_example.asc", 297, 643197, 651287}}) {
    auto r = gz::read_recording(dir / w.file);
    ASSERT_TRUE(r) << r.error();
    EXPECT_EQ(r->stream.samples.size(), w.samples) << w.file;
    EXPECT_GT(r->report.calibration_rows, 0u) << w.file;
    auto sum = gz::summarize(r->stream, {.pixels_per_degree = 30});
    EXPECT_NEAR(sum.duration_s, (w.last_ms - w.first_ms) / 1000.0, 1e-6) << w.file;
    EXPECT_NEAR(static_cast<double>(r->stream.origin_us), w.first_ms * 1000.0, 1.0) << w.file;
  }
}

// fuzz/gaze.cpp's round trip found it: integer microsecond times beyond 2^53 came back from the
// gazecast CSV rounded to a double's precision. They are read as integers now.
TEST(GazeReaders, CsvTimesBeyondDoublePrecisionReadBackExactly) {
  const std::int64_t big = (std::int64_t{1} << 53) + 1;  // 9007199254740993: no double holds it
  std::string csv = "t_us,x_px,y_px,valid\n0,1.00,2.00,1\n" + std::to_string(big) + ",3.00,4.00,1\n";
  auto r = gz::parse_recording(csv, "big.csv");
  ASSERT_TRUE(r) << r.error();
  ASSERT_EQ(r->stream.samples.size(), 2u);
  EXPECT_EQ(r->stream.samples[1].t_us, big);
  auto again = gz::parse_recording(gz::format_csv(r->stream), "again.csv");
  ASSERT_TRUE(again) << again.error();
  EXPECT_EQ(again->stream.samples[1].t_us, big);
}
