// Integration: the built gazecast-bench (render, stream, wall) at tiny sizes, and the invariants
// its reports must satisfy whatever the machine's speed: every ratio is the quotient of the two
// figures of the same run it is made of, fractions lie in 0..1, the byte counts are those of the
// dumped streams and the server's log, the latency stages add up to the latency. The figures are
// recomputed here from the raw parts of each report (per-configuration CSV, dumped .264 files,
// the server's and every rank's own JSON), never taken from the figure under test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "gazecast_test/cli.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kBench = std::string(GAZECAST_BIN_DIR) + "/gazecast-bench";

gazecast::test::CommandResult run(const std::string& args) { return gazecast::test::run_command(kBench + " " + args); }

fs::path work_dir(const std::string& name) { return gazecast::test::scratch_dir("gazecast-bench-invariants", name); }

json load(const fs::path& p) {
  std::ifstream in(p);
  if (!in) {
    ADD_FAILURE() << "missing " << p;
    return json::object();
  }
  return json::parse(in);
}

// A CSV with a header row, as name -> column of strings.
std::vector<std::map<std::string, std::string>> read_csv(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::map<std::string, std::string>> rows;
  std::string line;
  std::vector<std::string> head;
  auto split = [](const std::string& s) {
    std::vector<std::string> f;
    std::stringstream ss(s);
    std::string x;
    while (std::getline(ss, x, ',')) f.push_back(x);
    return f;
  };
  if (!std::getline(in, line)) return rows;
  head = split(line);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    auto f = split(line);
    std::map<std::string, std::string> r;
    for (std::size_t i = 0; i < head.size() && i < f.size(); ++i) r[head[i]] = f[i];
    rows.push_back(r);
  }
  return rows;
}

double num(const std::map<std::string, std::string>& r, const std::string& k) {
  auto it = r.find(k);
  return it == r.end() ? std::nan("") : std::stod(it->second);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Relative closeness; the CSVs print 6 significant digits.
::testing::AssertionResult close_rel(double a, double b, double rel) {
  if (std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b))) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << a << " vs " << b << " (relative tolerance " << rel << ")";
}

}  // namespace

TEST(BenchInvariants, RenderSpeedupIsRegularOverFoveatedOfTheSameConfiguration) {
  ASSERT_TRUE(fs::exists(kBench)) << kBench;
  const fs::path dir = work_dir("render");
  const int cameras = 2, gazes = 2, w = 128, h = 128;
  auto r = run("render --resolution 128x128 --volume synthetic:mandelbulb:48 --cameras 2 --gazes 2 --frames 1 --no-plots"
               " --json " + (dir / "render.json").string() + " --mask-cache " + (dir / "masks").string());
  ASSERT_EQ(r.code, 0) << r.output;
  json j = load(dir / "render.json");
  ASSERT_TRUE(j.contains("datasets")) << j.dump().substr(0, 400);
  ASSERT_EQ(j["datasets"].size(), 1u);
  // The commit the binary was built from (bench/build_commit.hpp, shared with bench adapt).
  ASSERT_TRUE(j["commit"].is_string());
  EXPECT_TRUE(j["commit"].get<std::string>() == "unknown" || j["commit"].get<std::string>().size() == 40u) << j["commit"];
  EXPECT_TRUE(j["commit_dirty"].is_boolean());
  // The early-termination settings the foveated rays ran with (the defaults: 0.95 beyond the fovea,
  // 0.98 in its outer band from 1 deg).
  EXPECT_EQ(j["config"]["termination_alpha"].get<double>(), 0.99);
  EXPECT_EQ(j["config"]["coarse_termination_alpha"].get<double>(), 0.95);
  EXPECT_EQ(j["config"]["mid_termination_alpha"].get<double>(), 0.98);  // factor-1 rays from 1 deg
  EXPECT_EQ(j["config"]["mid_termination_from_deg"].get<double>(), 1.0);
  const json& d = j["datasets"][0];
  auto rows = read_csv(j["csv"].get<std::string>());
  ASSERT_EQ(rows.size(), static_cast<std::size_t>(cameras * gazes));
  EXPECT_EQ(d["configurations"].get<int>(), cameras * gazes);
  std::vector<double> speedups, fractions;
  for (const auto& row : rows) {
    const double reg = num(row, "regular_ms"), fov = num(row, "foveated_ms"), sp = num(row, "speedup");
    ASSERT_GT(reg, 0);
    ASSERT_GT(fov, 0);
    EXPECT_TRUE(close_rel(sp, reg / fov, 2e-5)) << "configuration camera " << row.at("camera") << " gaze "
                                                << row.at("gaze_x") << "," << row.at("gaze_y");
    const double frac = num(row, "ray_fraction");
    EXPECT_GT(frac, 0);
    EXPECT_LE(frac, 1);
    EXPECT_TRUE(close_rel(frac, num(row, "rays_cast") / (double(w) * h), 2e-5));
    EXPECT_LE(num(row, "foveal_psnr_db"), 99.0);
    EXPECT_LE(num(row, "foveal_ssim"), 1.0 + 1e-9);
    EXPECT_LE(num(row, "peripheral_ssim"), 1.0 + 1e-9);
    speedups.push_back(sp);
    fractions.push_back(frac);
  }
  // The report's distribution is the distribution of these per-configuration ratios.
  const json& sp = d["speedup"];
  EXPECT_TRUE(close_rel(sp["min"].get<double>(), *std::min_element(speedups.begin(), speedups.end()), 2e-5));
  EXPECT_TRUE(close_rel(sp["max"].get<double>(), *std::max_element(speedups.begin(), speedups.end()), 2e-5));
  EXPECT_TRUE(close_rel(sp["median"].get<double>(), median(speedups), 2e-5));
  EXPECT_LE(sp["min"].get<double>(), sp["p5"].get<double>());
  EXPECT_LE(sp["p95"].get<double>(), sp["max"].get<double>());
  EXPECT_TRUE(close_rel(d["ray_fraction"].get<double>(), median(fractions), 2e-5));
  for (const char* k : {"ray_fraction", "recon_share_median"}) {
    EXPECT_GE(d[k].get<double>(), 0) << k;
    EXPECT_LE(d[k].get<double>(), 1) << k;
  }
  EXPECT_GE(d["ray_fraction_range"][0].get<double>(), 0);
  EXPECT_LE(d["ray_fraction_range"][1].get<double>(), 1);
  EXPECT_LE(d["foveal_psnr_db"].get<double>(), 99.0);
  EXPECT_LE(d["fwqi"].get<double>(), 1.0 + 1e-9);

  // The sample census (mean per frame by eccentricity band, rays placed on the host from the mask)
  // adds up to what the renderer counted: its rays cast and samples per ray, per configuration.
  double rays = 0, samples = 0, regular = 0;
  for (const auto& row : rows) {
    rays += num(row, "rays_cast") / rows.size();
    samples += num(row, "rays_cast") * num(row, "samples_per_ray") / rows.size();
    regular += num(row, "samples_per_ray_regular") * w * h / rows.size();
  }
  ASSERT_TRUE(d.contains("samples_by_eccentricity"));
  const json& bands = d["samples_by_eccentricity"];
  ASSERT_EQ(bands.size(), 5u);
  double band_rays = 0, band_samples = 0, band_pixels = 0, band_regular = 0, share = 0;
  for (std::size_t i = 0; i < bands.size(); ++i) {
    const json& b = bands[i];
    if (i > 0) {
      EXPECT_EQ(b["ecc_from_deg"].get<double>(), bands[i - 1]["ecc_to_deg"].get<double>());
    }
    EXPECT_LE(b["rays"].get<double>(), b["pixels"].get<double>() + 1e-9);
    band_rays += b["rays"].get<double>();
    band_samples += b["samples"].get<double>();
    band_pixels += b["pixels"].get<double>();
    band_regular += b["regular_samples"].get<double>();
    share += b["sample_share"].get<double>();
    if (b["samples"].get<double>() > 0) {  // else no lane did any work: null
      EXPECT_GT(b["lane_efficiency"].get<double>(), 0);
      EXPECT_LE(b["lane_efficiency"].get<double>(), 1.0 + 1e-9);
    }
  }
  EXPECT_TRUE(bands.back()["ecc_to_deg"].is_null());
  EXPECT_TRUE(close_rel(band_rays, rays, 1e-6)) << band_rays << " vs " << rays;
  EXPECT_TRUE(close_rel(band_samples, samples, 1e-4)) << band_samples << " vs " << samples;
  EXPECT_TRUE(close_rel(band_pixels, double(w) * h, 1e-9));
  EXPECT_TRUE(close_rel(band_regular, regular, 1e-4)) << band_regular << " vs " << regular;
  EXPECT_TRUE(close_rel(share, 1.0, 1e-9));
}

TEST(BenchInvariants, StreamRatesRatiosAndBytesMatchTheDumpedStreams) {
  ASSERT_TRUE(fs::exists(kBench)) << kBench;
  const fs::path dir = work_dir("stream");
  const int frames = 6, fps = 60, wall_w = 1920, wall_h = 720;
  auto r = run("stream --frames 6 --fps 60 --speed-frames 0 --json " + (dir / "stream.json").string() + " --dump " +
               (dir / "dump").string());
  ASSERT_EQ(r.code, 0) << r.output;
  json j = load(dir / "stream.json");
  ASSERT_TRUE(j.contains("modes"));
  auto csv = read_csv(j["csv"].get<std::string>());
  std::map<std::string, const json*> by;
  for (const json& m : j["modes"]) {
    const std::string name = m["mode"].get<std::string>();
    by[name] = &m;
    // Bits: the dumped Annex B streams of every node, 8 bits a byte, and the per-frame CSV.
    std::uintmax_t bytes = 0;
    int nodes = 0;
    for (const auto& e : fs::directory_iterator(dir / "dump" / name)) {
      bytes += fs::file_size(e.path());
      ++nodes;
    }
    EXPECT_EQ(nodes, 3) << name;
    double csv_bits = 0;
    int csv_frames = 0;
    for (const auto& row : csv)
      if (row.at("mode") == name) csv_bits += num(row, "bits"), ++csv_frames;
    EXPECT_EQ(csv_frames, frames) << name;
    EXPECT_DOUBLE_EQ(csv_bits, 8.0 * static_cast<double>(bytes)) << name;
    const json& bpf = m["bits_per_frame"];
    EXPECT_EQ(bpf["count"].get<int>(), frames) << name;
    EXPECT_TRUE(close_rel(bpf["mean"].get<double>() * frames, 8.0 * static_cast<double>(bytes), 1e-9)) << name;
    EXPECT_TRUE(close_rel(m["avg_mbps"].get<double>(), 8.0 * static_cast<double>(bytes) / frames * fps / 1e6, 1e-9)) << name;
    // Quality: region and periphery split every measured pixel of the wall; the fovea is inside the region.
    const json& q = m["quality"];
    const double region = q["region"]["pixels"].get<double>(), periphery = q["periphery"]["pixels"].get<double>();
    EXPECT_DOUBLE_EQ(region + periphery, double(frames) * wall_w * wall_h) << name;
    EXPECT_LE(q["fovea"]["pixels"].get<double>(), region) << name;
    for (const char* part : {"fovea", "region", "periphery"}) {
      if (q[part]["psnr_db"].is_null()) continue;
      EXPECT_LE(q[part]["psnr_db"].get<double>(), 99.0) << name << " " << part;
      EXPECT_LE(q[part]["ssim"].get<double>(), 1.0 + 1e-9) << name << " " << part;
    }
  }
  for (const char* m : {"low", "medium", "high", "foveated", "budgeted"}) ASSERT_TRUE(by.count(m)) << m;
  const json& t = j["targets"];
  auto avg = [&](const char* m) { return (*by[m])["avg_mbps"].get<double>(); };
  EXPECT_TRUE(close_rel(t["foveated_over_medium"].get<double>(), avg("foveated") / avg("medium"), 1e-12));
  EXPECT_TRUE(close_rel(t["foveated_over_high"].get<double>(), avg("foveated") / avg("high"), 1e-12));
  EXPECT_TRUE(close_rel(t["foveated_over_low"].get<double>(), avg("foveated") / avg("low"), 1e-12));
  EXPECT_NEAR(t["foveal_psnr_vs_medium_db"].get<double>(),
              (*by["foveated"])["foveal_psnr_db"].get<double>() - (*by["medium"])["foveal_psnr_db"].get<double>(), 1e-9);
  EXPECT_EQ(t["foveated_over_medium_ok"].get<bool>(), t["foveated_over_medium"].get<double>() <= 0.14);
}

TEST(BenchInvariants, WallStagesAddUpAndCountsMatchTheProcessesOwnReports) {
  ASSERT_TRUE(fs::exists(kBench)) << kBench;
  const fs::path dir = work_dir("wall");
  const int nodes = 2, frames = 30;
  auto r = run("--log-level warn wall --nodes 2 --frames 30 --node-width 64 --node-height 64 --json " +
               (dir / "wall.json").string() + " --work-dir " + (dir / "work").string());
  ASSERT_EQ(r.code, 0) << r.output;
  json j = load(dir / "wall.json");
  ASSERT_TRUE(j.contains("stages_ms")) << j.dump().substr(0, 400);
  fs::path run_dir = dir / "work" / "run";
  json server = load(run_dir / "server.json");
  std::vector<json> ranks;
  for (int k = 0; k < nodes; ++k) ranks.push_back(load(run_dir / ("wall_rank" + std::to_string(k) + ".json")));

  // Throughput: the server's RTP bytes over its session time.
  EXPECT_EQ(server["frames_sent"].get<int>(), frames);
  EXPECT_TRUE(close_rel(j["avg_mbps"].get<double>(),
                        8.0 * server["bytes"].get<double>() / server["seconds"].get<double>() / 1e6, 1e-9));

  // Shown fraction: the swaps every rank logged over the frames sent; lockstep means the same count.
  const std::size_t swaps0 = ranks[0]["swaps"].size();
  for (const json& rk : ranks) EXPECT_EQ(rk["swaps"].size(), swaps0);
  const double shown = j["frames_shown_fraction"].get<double>();
  EXPECT_GE(shown, 0);
  EXPECT_LE(shown, 1);
  EXPECT_DOUBLE_EQ(shown, static_cast<double>(swaps0) / frames);

  // Stages, recomputed from every rank's swap log (capture, first packet, complete, decoded,
  // display in microseconds): each stage's mean, and their sum, which is the latency.
  std::vector<std::string> cols;
  for (const auto& c : ranks[0]["swaps_columns"]) cols.push_back(c.get<std::string>());
  auto col = [&](const char* name) {
    return static_cast<std::size_t>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  const std::size_t c_cap = col("capture_us"), c_first = col("first_packet_us"), c_done = col("complete_us"),
                    c_dec = col("decoded_us"), c_disp = col("display_us");
  ASSERT_LT(c_disp, cols.size());
  double sum_first = 0, sum_reasm = 0, sum_dec = 0, sum_disp = 0, sum_total = 0;
  std::size_t n = 0;
  for (const json& rk : ranks) {
    for (const json& s : rk["swaps"]) {
      const double cap = s[c_cap].get<double>(), first = s[c_first].get<double>(), done = s[c_done].get<double>(),
                   dec = s[c_dec].get<double>(), disp = s[c_disp].get<double>();
      EXPECT_LE(cap, first);
      EXPECT_LE(first, done);
      EXPECT_LE(done, dec);
      EXPECT_LE(dec, disp);
      sum_first += first - cap, sum_reasm += done - first, sum_dec += dec - done, sum_disp += disp - dec;
      sum_total += disp - cap;
      ++n;
    }
  }
  ASSERT_GT(n, 0u);
  const json& st = j["stages_ms"];
  auto mean_ms = [&](double us_sum) { return us_sum / static_cast<double>(n) / 1000.0; };
  for (const char* k : {"capture_to_display", "capture_to_first_packet", "reassembly", "decode", "decoded_to_display"})
    EXPECT_EQ(st[k]["count"].get<std::size_t>(), n) << k;
  EXPECT_NEAR(st["capture_to_first_packet"]["mean"].get<double>(), mean_ms(sum_first), 1e-3);
  EXPECT_NEAR(st["reassembly"]["mean"].get<double>(), mean_ms(sum_reasm), 1e-3);
  EXPECT_NEAR(st["decode"]["mean"].get<double>(), mean_ms(sum_dec), 1e-3);
  EXPECT_NEAR(st["decoded_to_display"]["mean"].get<double>(), mean_ms(sum_disp), 1e-3);
  EXPECT_NEAR(st["capture_to_display"]["mean"].get<double>(), mean_ms(sum_total), 1e-3);
  const double parts = st["capture_to_first_packet"]["mean"].get<double>() + st["reassembly"]["mean"].get<double>() +
                       st["decode"]["mean"].get<double>() + st["decoded_to_display"]["mean"].get<double>();
  EXPECT_NEAR(parts, st["capture_to_display"]["mean"].get<double>(), 1e-3);
  EXPECT_DOUBLE_EQ(j["latency_ms"]["p50"].get<double>(), st["capture_to_display"]["p50"].get<double>());
  EXPECT_DOUBLE_EQ(j["latency_ms"]["max"].get<double>(), st["capture_to_display"]["max"].get<double>());

  // What each node fed its decoder is what the server sent (CRC of every node's frame).
  std::map<std::pair<int, int>, std::uint32_t> sent;
  for (const json& f : server["frames"])
    for (std::size_t k = 0; k < f["nodes"].size(); ++k)
      sent[{f["index"].get<int>(), static_cast<int>(k)}] = f["nodes"][k]["crc"].get<std::uint32_t>();
  for (int k = 0; k < nodes; ++k) {
    std::vector<std::string> fc;
    for (const auto& c : ranks[k]["decoder_fed_columns"]) fc.push_back(c.get<std::string>());
    const auto c_frame = static_cast<std::size_t>(std::find(fc.begin(), fc.end(), "frame") - fc.begin());
    const auto c_crc = static_cast<std::size_t>(std::find(fc.begin(), fc.end(), "crc") - fc.begin());
    ASSERT_LT(c_crc, fc.size());
    for (const json& f : ranks[k]["decoder_fed"]) {
      const std::pair<int, int> key(f[c_frame].get<int>(), k);
      EXPECT_EQ(f[c_crc].get<std::uint32_t>(), sent[key]) << "node " << k << " frame " << key.first;
    }
  }
  // No loss was injected: the counts of loss must be zero.
  EXPECT_EQ(j["counts"]["injected_datagram_drops"].get<int>(), 0);
  EXPECT_LE(j["counts"]["nacked_packets_recovered"].get<int>(), j["counts"]["packets_nacked"].get<int>());
}
