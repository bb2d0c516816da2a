// gazecast-bench adapt: holding a frame-time target (issue 15; thesis chapter 4.5, figures 4.4
// and 4.6). One interaction sequence (camera path with transfer-function switches) is replayed
// at fixed sequence times in all four modes - none, predictive, last-frame, two-pass - one after
// the other in one process, each with a fresh predictor and controller (the thesis resets its
// model per sequence). Per mode: frame times against the target, mean step factor, prediction
// error, image quality against the no-adaption frame of the same sequence time, and the
// predictor's own cost; a frame-time plot of the four modes like figure 4.4.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>
#include <unistd.h>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "build_commit.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"
#include "gazecast/renderer/adapt.hpp"
#include "gazecast/renderer/adaptive.hpp"
#include "gazecast/renderer/camera_path.hpp"
#include "gazecast/renderer/foveated.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/realtime.hpp"
#include "gazecast/renderer/renderer.hpp"
#include "gazecast/renderer/transfer_function.hpp"
#include "gazecast/renderer/volume.hpp"
#include "gazecast/renderer/vulkan_context.hpp"
#include "gazecast/stippling/stipple.hpp"

#ifndef GAZECAST_SEQUENCES_DIR
#define GAZECAST_SEQUENCES_DIR "renderer/sequences"
#endif

namespace gazecast::bench {
namespace {

namespace gr = gazecast::renderer;
namespace fs = std::filesystem;

struct AdaptBenchConfig {
  std::string volume;      // default: the sequence's `volume` line
  std::string sequence;    // default: the shipped Mandelbulb sequence
  std::string resolution = "512x512";
  double target_ms = 0;    // 0: chosen from the no-adaption run
  double fps = 2;          // sequence times sampled per second of the sequence (61 frames per mode)
  bool foveated = false;
  std::string foveation_scales = "0.7,1,1.4";
  std::string predictor = "combined";
  std::string tf = "default";  // before the sequence's first switch
  double max_step = 8;
  int probes = 24;
  bool count_samples = false;
  bool prime = true;  // the warm start (AdaptiveRenderer::prime) before each mode's replay
  // The predictive margin (AdaptConfig::margin_z / margin_window): for paired A/B runs of a rule
  // without a scratch build.
  double margin_z = gr::AdaptConfig{}.margin_z;
  int margin_window = gr::AdaptConfig{}.margin_window;
  std::string evidence = "work";  // AdaptConfig::work_evidence: "work" or "step" (the rule before session 10)
  double drop_margin = gr::AdaptConfig{}.drop_margin;  // AdaptConfig::drop_margin (1: the damping holds)
  double start_aim = gr::AdaptConfig{}.start_aim;      // AdaptConfig::start_aim (0.85 before session 11)
  double max_aim = gr::AdaptConfig{}.max_aim;          // AdaptConfig::max_aim (1 before session 11)
  std::string device = "auto";
  // --realtime: every mode (and the noise floor) under SCHED_FIFO at this priority, set before the
  // Vulkan device so that lavapipe's worker threads inherit it (renderer/realtime.hpp).
  bool realtime = false;
  int realtime_priority = 1;
  double realtime_breather = 0.10;  // sleep this fraction of the time since the last frame (RealtimeBreather)
  std::string json_path = "adapt.json";
  std::string mask_cache;
  std::string out_dir;     // plot and per-frame CSV; default: <json stem>-plots beside the JSON
  bool plots = true;
  // --noise-floor: what no predictor can remove (see noise_floor()).
  bool noise_floor = false;
  int noise_frames = 40;   // renders of one fixed frame
  int noise_passes = 3;    // no-adaption passes over the sequence
  double noise_time_s = 0; // sequence time of the fixed frame
  double noise_gap_ms = 0;  // idle time between the fixed frame's renders (the idle-wake test)
};

struct FrameRecord {
  double t_s = 0;
  double ms = 0;
  double predicted = -1, alternative = -1;
  double predictor_ms = 0;
  gr::Knobs knobs;
  int passes = 1;
  double est_samples = 0, est_shaded = 0, est_jumps = 0, measured_samples = -1;
  double psnr = 0, ssim = 0;
  bool tf_change = false;
  double gpu_ms = -1;
  std::array<double, 4> by{-1, -1, -1, -1};  // krls, linear, combined, geometric
  double cpu_run_ms = -1, cpu_wait_ms = -1;  // the scheduler's view over the frame (sched_sample())
  // The machine's view over the same interval (/proc/stat): its CPUs' idle time, and the busy
  // time not this process's (another process, the kernel, interrupts). A frame whose thread
  // waited for a CPU while a CPU sat idle was placed badly by the guest's scheduler; one whose
  // thread waited while other work ran lost the CPU to that work.
  double sys_idle_ms = -1, sys_other_ms = -1;
  long minor_faults = -1, minor_faults_host = -1;  // AdaptiveFrame's (timed passes; the rest before the readback)
};

struct ModeRun {
  gr::AdaptMode mode;
  std::vector<FrameRecord> frames;
  double mean_step = 0, mean_res = 0, mean_fov = 0;
  int prime_frames = 0;  // the warm start's frames (AdaptiveRenderer::prime: one more where the first plan moves mask)
};

std::vector<double> parse_scales(const std::string& text) {
  std::vector<double> out;
  std::stringstream in(text);
  std::string tok;
  while (std::getline(in, tok, ',')) {
    char* end = nullptr;
    double v = std::strtod(tok.c_str(), &end);
    if (tok.empty() || *end != '\0' || !(v > 0.1 && v < 10)) {
      throw ErrorException(Error{"--foveation-scales: '" + tok + "' is not a density scale in (0.1, 10)"});
    }
    out.push_back(v);
  }
  std::sort(out.begin(), out.end());
  if (std::find(out.begin(), out.end(), 1.0) == out.end()) {
    throw ErrorException(Error{"--foveation-scales must include 1 (the mask 'none' uses)"});
  }
  return out;
}

nlohmann::json dist_json(const std::vector<double>& v) {
  auto d = summarize(v);
  return {{"min", d.min}, {"p5", d.p5}, {"median", d.median}, {"p95", d.p95}, {"max", d.max}};
}

Status write_plot(const fs::path& dir, const fs::path& csv, double target, const std::string& title) {
  std::ostringstream gp;
  gp << "set terminal pngcairo size 1000,720 font ',10'\n"
     << "set datafile separator ','\n"
     << "set output '" << (dir / "frame_times.png").string() << "'\n"
     << "set multiplot layout 2,1 title \"" << title << "\"\n"
     << "set grid\nset key outside right\nset xlabel 'sequence time (s)'\n"
     << "set ylabel 'frame time (ms)'\nset yrange [0:*]\n"
     << "plot " << target << " with lines lc rgb 'black' lw 2 title 'target', ";
  const char* colours[] = {"#3366cc", "#dc3912", "#109618", "#ff9900"};
  const char* modes[] = {"none", "predictive", "last-frame", "two-pass"};
  for (int m = 0; m < 4; ++m) {
    gp << (m ? ", " : "") << "'" << csv.string() << "' skip 1 using (strcol(1) eq '" << modes[m]
       << "' ? $3 : 1/0):4 with linespoints pt 7 ps 0.4 lc rgb '" << colours[m] << "' title '" << modes[m] << "'";
  }
  gp << "\nset ylabel 'step factor (x half voxel)'\nset yrange [0:*]\nplot ";
  for (int m = 0; m < 4; ++m) {
    gp << (m ? ", " : "") << "'" << csv.string() << "' skip 1 using (strcol(1) eq '" << modes[m]
       << "' ? $3 : 1/0):7 with linespoints pt 7 ps 0.4 lc rgb '" << colours[m] << "' title '" << modes[m] << "'";
  }
  gp << "\nunset multiplot\n";
  fs::path script = dir / "frame_times.gp";
  if (auto s = write_text_atomic(script, gp.str()); !s) return s;
  std::string cmd = "gnuplot '" + script.string() + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    return Error{"gnuplot failed or is not installed (Debian package gnuplot-nox); script left at " + script.string()};
  }
  return ok_status();
}

// The scheduling the run was measured under (read when the report is written: the main thread's,
// which lavapipe's workers inherited at device creation).
nlohmann::json scheduling_json(const AdaptBenchConfig& cfg, const gr::RealtimeBreather& breather) {
  const gr::SchedulingInfo s = gr::current_scheduling();
  return {{"realtime", cfg.realtime},
          {"policy", s.policy},
          {"priority", s.priority},
          // Under a real-time policy: the untimed sleep between frames that keeps the process
          // below the kernel's RT share (RealtimeBreather), as a fraction of the time since the last.
          {"breather_fraction", breather.active() ? cfg.realtime_breather : 0.0},
          {"breather_slept_ms", breather.slept_ms()},
          {"sched_rt_runtime_us", s.rt_runtime_us},
          {"sched_rt_period_us", s.rt_period_us}};
}

// What the noise-floor measurement renders with (run()'s set-up).
struct NoiseSetup {
  const gr::VulkanContext& ctx;
  const gr::Volume& vol;
  gr::Renderer& renderer;
  const gr::CameraPath& path;
  std::function<const gr::TransferFunction&(const std::string&)> tf_of;
  std::string first_tf;
  int w, h, frames;
  gr::RealtimeBreather& breather;
};

nlohmann::json log_dist_json(const std::vector<double>& ms) {
  nlohmann::json j = dist_json(ms);
  std::vector<double> logs;
  for (double v : ms) logs.push_back(std::log(v));
  j["sd_log"] = gr::sample_sd(logs);
  return j;
}

// The scheduler's view of this process: summed over its threads, CPU time run and time spent
// runnable but waiting for a CPU (/proc/self/task/*/schedstat, ns), and the machine's steal time
// (/proc/stat, ticks). Read between renders, outside the timed interval: a slow render whose
// threads waited tells another process took the cores; one that ran longer at the same work
// tells the cores themselves were slower (the host, not the guest).
struct SchedSample {
  double run_ms = 0, wait_ms = 0, steal_ticks = 0;
  double idle_ticks = 0, busy_ticks = 0;  // all CPUs: idle + iowait, and the rest
};

double ms_per_tick() {
  static const double v = 1000.0 / static_cast<double>(std::max(1L, sysconf(_SC_CLK_TCK)));
  return v;
}

SchedSample sched_sample() {
  SchedSample s;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/proc/self/task", ec)) {
    std::ifstream in(e.path() / "schedstat");
    double run = 0, wait = 0;
    if (in >> run >> wait) s.run_ms += run * 1e-6, s.wait_ms += wait * 1e-6;
  }
  std::ifstream st("/proc/stat");
  std::string cpu;
  double v[8] = {};
  if (st >> cpu) {
    for (double& x : v) st >> x;
    s.steal_ticks = v[7];
    // user nice system idle iowait irq softirq steal
    s.idle_ticks = v[3] + v[4];
    s.busy_ticks = v[0] + v[1] + v[2] + v[5] + v[6] + v[7];
  }
  return s;
}

// The frame-time noise floor: what no predictor of this frame's cost can remove on this machine,
// because the same work does not take the same time twice. (1) One fixed frame (the sequence's
// camera at --noise-time, its transfer function there, step 1, full resolution) rendered
// --noise-frames times back to back; (2) --noise-passes no-adaption passes over the whole
// sequence (each a fresh predictor in mode none, as gazecast-bench adapt's first mode), so each
// sequence time is rendered once per pass with the same work: the pooled within-frame sd of log
// frame time is the path's noise; the prediction error's log sd minus it (in variance) is model
// error. Both with the host's submit -> fence time (what the adaption holds) and the queue's
// timestamps around the dispatch (lavapipe writes them on the CPU when the command runs).
int noise_floor(const AdaptBenchConfig& cfg, NoiseSetup& ns, const fs::path& seq_path, const std::string& volume_spec,
                const std::string& load_at_start, const fs::path& json_path) {
  gr::RenderOptions ro;
  const char* lp_threads = std::getenv("LP_NUM_THREADS");
  log::info("adapt noise floor: LP_NUM_THREADS=", lp_threads ? lp_threads : "(unset)");
  // (1) the fixed frame.
  const double t_fixed = std::clamp(cfg.noise_time_s, 0.0, ns.path.duration_s());
  const std::string tf_fixed = ns.path.transfer_function_at(t_fixed).value_or(ns.first_tf);
  if (auto s = ns.renderer.set_transfer_function(ns.tf_of(tf_fixed)); !s) throw ErrorException(s.error());
  const gr::Camera cam = ns.path.camera_at(t_fixed);
  for (int i = 0; i < 2; ++i) (void)ns.renderer.render(cam, ns.w, ns.h, ro).value();  // warm-up
  std::vector<double> fixed_host, fixed_gpu, fixed_run, fixed_wait, fixed_steal;
  for (int i = 0; i < cfg.noise_frames; ++i) {
    if (cfg.noise_gap_ms > 0) std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(cfg.noise_gap_ms));
    ns.breather.pause();
    const SchedSample before = sched_sample();
    auto f = ns.renderer.render(cam, ns.w, ns.h, ro).value();
    const SchedSample after = sched_sample();
    fixed_host.push_back(f.stats.cpu_ms);
    fixed_run.push_back(after.run_ms - before.run_ms);
    fixed_wait.push_back(after.wait_ms - before.wait_ms);
    fixed_steal.push_back(after.steal_ticks - before.steal_ticks);
    if (f.stats.raycast_gpu_ms > 0) fixed_gpu.push_back(f.stats.raycast_gpu_ms);
    if ((i + 1) % 20 == 0) log::info("adapt noise floor: fixed frame ", i + 1, "/", cfg.noise_frames);
  }

  // (2) passes over the sequence at step 1, predicted as mode none predicts.
  const int passes = cfg.noise_passes;
  const auto n = static_cast<std::size_t>(ns.frames);
  std::vector<std::vector<double>> host(n), gpu(n), run_ms(n), wait_ms(n);
  std::vector<std::vector<double>> pred(4);  // krls, linear, combined, geometric: pass after pass
  std::vector<double> measured;              // the same order
  for (int pass = 0; pass < passes; ++pass) {
    gr::AdaptiveOptions ao;
    ao.mode = gr::AdaptMode::none;
    ao.config.target_ms = 1000.0;  // none ignores it
    ao.probes = cfg.probes;
    ao.render = ro;
    if (auto s = ns.renderer.set_transfer_function(ns.tf_of(ns.first_tf)); !s) throw ErrorException(s.error());
    auto adaptive = gr::AdaptiveRenderer::create(ns.ctx, ns.renderer, ns.vol, ns.w, ns.h, {}, 0, ao).value();
    int tf_key = ns.path.transfer_function_key_at(0);
    for (std::size_t i = 0; i < n; ++i) {
      const double t = std::min(ns.path.duration_s(), static_cast<double>(i) / cfg.fps);
      if (int key = ns.path.transfer_function_key_at(t); key != tf_key) {
        tf_key = key;
        const auto& tf = ns.tf_of(ns.path.keys[static_cast<std::size_t>(key)].transfer_function);
        if (auto s = ns.renderer.set_transfer_function(tf); !s) throw ErrorException(s.error());
        adaptive.set_transfer_function(tf);
      }
      ns.breather.pause();
      const SchedSample before = sched_sample();
      auto f = adaptive.render(ns.path.camera_at(t), gr::GazeInput{ns.w / 2.0, ns.h / 2.0, i == 0}, false).value();
      const SchedSample after = sched_sample();
      run_ms[i].push_back(after.run_ms - before.run_ms);
      wait_ms[i].push_back(after.wait_ms - before.wait_ms);
      host[i].push_back(f.frame_ms);
      if (f.gpu_ms > 0) gpu[i].push_back(f.gpu_ms);
      if (f.predicted_by[0] > 0) {
        measured.push_back(f.frame_ms);
        for (std::size_t k = 0; k < pred.size(); ++k) pred[k].push_back(f.predicted_by[k]);
      }
    }
    log::info("adapt noise floor: pass ", pass + 1, "/", passes, " over ", n, " sequence times");
  }
  std::vector<std::vector<double>> gpu_full;  // frames with a timestamp in every pass
  for (const auto& g : gpu)
    if (static_cast<int>(g.size()) == passes) gpu_full.push_back(g);
  std::vector<double> host_all, gpu_all;
  for (const auto& v : host) host_all.insert(host_all.end(), v.begin(), v.end());
  for (const auto& v : gpu_full) gpu_all.insert(gpu_all.end(), v.begin(), v.end());
  const double path_noise = gr::pooled_log_sd(host);
  const double path_noise_gpu = gr::pooled_log_sd(gpu_full);

  nlohmann::json predictors = nlohmann::json::array();
  const char* names[] = {"krls", "linear", "combined", "geometric"};
  for (int k = 0; k < 4; ++k) {
    const auto& p = pred[static_cast<std::size_t>(k)];
    std::vector<double> err;
    for (std::size_t i = 0; i < p.size(); ++i) err.push_back(std::fabs(p[i] - measured[i]) / measured[i]);
    const double total = gr::log_ratio_sd(measured, p);
    predictors.push_back({{"predictor", names[k]},
                          {"frames", p.size()},
                          {"sd_log_error", total},
                          {"model_sd_log", gr::model_error_sd(total, path_noise)},
                          {"prediction_error", {{"median", err.empty() ? -1.0 : percentile(err, 50)},
                                                {"p95", err.empty() ? -1.0 : percentile(err, 95)}}}});
  }
  // With noise of sd s alone, a perfect model's median |error| is about 0.674 s (half-normal), and
  // holding <= 5% of frames over T puts the aim near exp(-1.75 s) T with an RMSE near 2 s T.
  nlohmann::json doc = {
      {"benchmark", "adapt-noise-floor"},
      {"commit", build_commit()},
      {"commit_dirty", build_commit_dirty()},
      {"sequence", seq_path.string()},
      {"volume", volume_spec},
      {"resolution", std::to_string(ns.w) + "x" + std::to_string(ns.h)},
      {"lp_num_threads", lp_threads ? lp_threads : "unset"},
      {"scheduling", scheduling_json(cfg, ns.breather)},
      {"fps", cfg.fps},
      {"machine", to_json(describe_machine())},
      {"device", ns.ctx.info().name},
      {"load_average_start", load_at_start},
      {"load_average_end", load_average()},
      {"timing", {{"host", "host wall time submit -> fence (what the adaption measures and holds)"},
                  {"timestamps", "vkCmdWriteTimestamp before and after the raycast dispatch"}}},
      {"fixed_frame", {{"sequence_time_s", t_fixed},
                       {"transfer_function", tf_fixed},
                       {"renders", cfg.noise_frames},
                       {"gap_ms", cfg.noise_gap_ms},
                       {"host_ms", log_dist_json(fixed_host)},
                       {"per_render_host_ms", fixed_host},
                       // Per render, summed over the process's threads (render() includes the
                       // image read-back after the fence, so run/wait cover a little more than host_ms).
                       {"per_render_cpu_run_ms", fixed_run},
                       {"per_render_cpu_wait_ms", fixed_wait},
                       {"per_render_steal_ticks", fixed_steal},
                       {"timestamp_ms", fixed_gpu.empty() ? nlohmann::json() : log_dist_json(fixed_gpu)}}},
      {"path", {{"passes", passes},
                {"frames_per_pass", n},
                {"step_factor", 1.0},
                {"host_ms", dist_json(host_all)},
                {"timestamp_ms", gpu_all.empty() ? nlohmann::json() : dist_json(gpu_all)},
                {"noise_sd_log", path_noise},
                {"noise_robust_sd_log", gr::pairwise_robust_log_sd(host)},
                {"noise_sd_log_pass_corrected", gr::pass_corrected_log_sd(host)},
                {"noise_robust_sd_log_timestamps", gr::pairwise_robust_log_sd(gpu_full)},
                {"noise_sd_log_timestamps", gpu_full.empty() ? nlohmann::json() : nlohmann::json(path_noise_gpu)},
                {"noise_median_error_floor", 0.6745 * path_noise},
                {"noise_rmse_floor_fraction_of_T", 2.0 * path_noise},
                {"predictors", predictors},
                {"per_frame_host_ms", host},
                {"per_frame_timestamp_ms", gpu},
                // Over each frame's whole adaptive render (cost estimate, prediction, frame, training).
                {"per_frame_cpu_run_ms", run_ms},
                {"per_frame_cpu_wait_ms", wait_ms}}},
  };
  if (auto s = write_json_atomic(json_path, doc); !s) throw ErrorException(s.error());
  std::printf("noise floor (LP_NUM_THREADS=%s): fixed frame host sd(log) %.4f (median %.1f ms)", lp_threads ? lp_threads : "unset",
              gr::sample_sd([&] { std::vector<double> l; for (double v : fixed_host) l.push_back(std::log(v)); return l; }()),
              percentile(fixed_host, 50));
  if (!fixed_gpu.empty()) {
    std::printf(", timestamps sd(log) %.4f", doc["fixed_frame"]["timestamp_ms"]["sd_log"].get<double>());
  }
  std::printf("\npath (%d passes x %zu frames, step 1): noise sd(log) host %.4f (robust %.4f, without the passes' "
              "own shifts %.4f), timestamps %.4f\n",
              passes, n, path_noise, gr::pairwise_robust_log_sd(host), gr::pass_corrected_log_sd(host), path_noise_gpu);
  for (const auto& p : predictors) {
    std::printf("  %-8s prediction error sd(log) %.4f -> model %.4f; median %.1f%%\n",
                p["predictor"].get<std::string>().c_str(), p["sd_log_error"].get<double>(),
                p["model_sd_log"].get<double>(), 100 * p["prediction_error"]["median"].get<double>());
  }
  std::printf("JSON: %s\n", json_path.string().c_str());
  return 0;
}

int run(const AdaptBenchConfig& cfg) {
  const std::string load_at_start = load_average();
  int w = 0, h = 0;
  {
    char x = 0;
    std::istringstream in(cfg.resolution);
    if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || w < 16 || h < 16 || w > 8192 || h > 8192) {
      throw ErrorException(Error{"--resolution: '" + cfg.resolution + "' is not WIDTHxHEIGHT (16..8192)"});
    }
  }
  if (!(cfg.fps > 0 && cfg.fps <= 120)) throw ErrorException(Error{"--fps must be in (0, 120]"});
  const fs::path seq_path = cfg.sequence.empty() ? fs::path(GAZECAST_SEQUENCES_DIR) / "mandelbulb.seq" : fs::path(cfg.sequence);
  auto path = gr::load_camera_path(seq_path).value();
  const std::string volume_spec = !cfg.volume.empty() ? cfg.volume : !path.volume.empty() ? path.volume : gr::kDefaultVolume;
  if (volume_spec.rfind("synthetic:", 0) != 0 && !fs::is_regular_file(volume_spec)) {
    throw ErrorException(Error{"--volume: " + volume_spec + ": no such file"});
  }
  const auto predictor = gr::parse_predictor_kind(cfg.predictor).value();
  if (cfg.noise_floor && cfg.foveated) throw ErrorException(Error{"--noise-floor measures dense frames: drop --foveated"});
  const std::vector<double> scales = cfg.foveated ? parse_scales(cfg.foveation_scales) : std::vector<double>{};
  fs::path json_path = cfg.json_path;
  fs::path base_dir = json_path.has_parent_path() ? json_path.parent_path() : fs::path(".");
  fs::path out_dir = cfg.out_dir.empty() ? base_dir / (json_path.stem().string() + "-plots") : fs::path(cfg.out_dir);

  if (cfg.realtime) {
    if (auto s = gr::request_realtime_scheduling(cfg.realtime_priority); !s) throw ErrorException(s.error());
  }
  gr::RealtimeBreather breather(cfg.realtime_breather);  // a no-op unless under a real-time policy
  const gr::SchedulingInfo sched = gr::current_scheduling();
  log::info("adapt bench: scheduling ", sched.policy, " priority ", sched.priority, " (kernel.sched_rt_runtime_us ",
            sched.rt_runtime_us, " of ", sched.rt_period_us, ")");
  gr::ContextOptions co;
  co.device = cfg.device;
  auto ctx = gr::VulkanContext::create(co).value();
  log::info("adapt bench: device ", ctx.info().name);
  auto vol = gr::load_volume(volume_spec).value();
  log::info("adapt bench: ", vol.name, " ", vol.dims[0], "x", vol.dims[1], "x", vol.dims[2], ", sequence ",
            seq_path.string(), " (", path.keys.size(), " keys, ", path.duration_s(), " s)");
  std::map<std::string, gr::TransferFunction> tfs;
  auto tf_of = [&](const std::string& spec) -> const gr::TransferFunction& {
    auto it = tfs.find(spec);
    if (it == tfs.end()) it = tfs.emplace(spec, gr::transfer_function_from_spec(spec).value()).first;
    return it->second;
  };
  const std::string first_tf = path.transfer_function_at(0).value_or(cfg.tf);
  auto renderer = gr::Renderer::create(ctx, vol, tf_of(first_tf)).value();

  // Foveated: one mask and renderer per density scale (built once, then cached).
  std::vector<stippling::SamplingMask> masks;
  std::vector<gr::FoveatedRenderer> fov;
  fs::path cache = cfg.mask_cache.empty() ? gr::default_mask_cache_dir() : fs::path(cfg.mask_cache);
  int default_level = 0;
  for (std::size_t i = 0; i < scales.size(); ++i) {
    stippling::StippleConfig sc;
    // The foveated renderer's tuned mask, as gazecast-view builds it (docs/FOVEATED.md): density
    // capped by acuity and floored; the density scale multiplies the acuity on top.
    sc.acuity.mar_samples = gr::kDefaultMarSamples;
    sc.acuity.density_floor = gr::kDefaultDensityFloor;
    sc.screen_width = w;
    sc.screen_height = h;
    sc.acuity.user_scale = scales[i];
    sc.progress = false;
    bool built = false;
    auto t0 = std::chrono::steady_clock::now();
    masks.push_back(gr::cached_sampling_mask(sc, cache, &built).value());
    log::info("adapt bench: mask at density scale ", scales[i], ": ", masks.back().ray_count(), " rays, ",
              built ? "built" : "loaded", " in ",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), " s");
    if (scales[i] == 1.0) default_level = static_cast<int>(i);
  }
  for (auto& m : masks) fov.push_back(gr::FoveatedRenderer::create(ctx, renderer, m).value());

  const int frames = static_cast<int>(std::floor(path.duration_s() * cfg.fps + 1e-9)) + 1;
  const gr::GazeInput centre{w / 2.0, h / 2.0, false};
  gr::RenderOptions ro;  // early termination, empty-space skipping, shading: the defaults
  if (cfg.noise_floor) {
    NoiseSetup ns{ctx, vol, renderer, path, tf_of, first_tf, w, h, frames, breather};
    return noise_floor(cfg, ns, seq_path, volume_spec, load_at_start, json_path);
  }
  // Warm-up (pipelines, first-touch allocations), untimed.
  {
    gr::Camera c0 = path.camera_at(0);
    for (int i = 0; i < 2; ++i) (void)renderer.render(c0, w, h, ro).value();
    for (auto& f : fov) {
      gr::FoveatedOptions fo;
      (void)f.render(c0, centre, fo).value();
    }
  }

  double target = cfg.target_ms;
  int prime_frames = 0;
  std::vector<ImageRGBA8> reference;  // the no-adaption frames
  std::vector<ModeRun> runs;
  for (gr::AdaptMode mode : {gr::AdaptMode::none, gr::AdaptMode::predictive, gr::AdaptMode::last_frame, gr::AdaptMode::two_pass}) {
    gr::AdaptiveOptions ao;
    ao.mode = mode;
    ao.config.target_ms = target > 0 ? target : 1000.0;  // none ignores it
    ao.config.max_step = cfg.max_step;
    ao.config.margin_z = cfg.margin_z;
    ao.config.margin_window = cfg.margin_window;
    ao.config.work_evidence = cfg.evidence == "work";
    ao.config.drop_margin = cfg.drop_margin;
    ao.config.start_aim = cfg.start_aim;
    ao.config.max_aim = cfg.max_aim;
    ao.predictor = predictor;
    ao.probes = cfg.probes;
    ao.count_samples = cfg.count_samples;
    ao.render = ro;
    std::vector<gr::FoveationLevel> levels;
    for (std::size_t i = 0; i < fov.size(); ++i) levels.push_back({&fov[i], &masks[i], scales[i]});
    if (auto s = renderer.set_transfer_function(tf_of(first_tf)); !s) throw ErrorException(s.error());
    for (auto& f : fov) f.reset_history();
    auto adaptive = gr::AdaptiveRenderer::create(ctx, renderer, vol, w, h, levels, default_level, ao).value();
    if (cfg.prime) {
      // The warm start: the first view at the same knobs in every mode, untimed for the report;
      // then the foveated renderers forget those frames, so each mode's images start alike.
      prime_frames = adaptive.prime(path.camera_at(0), {centre.x_px, centre.y_px, true}).value();
      for (auto& f : fov) f.reset_history();
    }
    ModeRun run{mode, {}, 0, 0, 0, prime_frames};
    int tf_key = path.transfer_function_key_at(0);
    log::info("adapt bench: mode ", gr::to_string(mode), ", ", frames, " frames", target > 0 ? "" : " (choosing T)");
    for (int i = 0; i < frames; ++i) {
      FrameRecord r;
      r.t_s = std::min(path.duration_s(), i / cfg.fps);
      int key = path.transfer_function_key_at(r.t_s);
      if (key != tf_key) {
        tf_key = key;
        const auto& tf = tf_of(path.keys[static_cast<std::size_t>(key)].transfer_function);
        if (auto s = renderer.set_transfer_function(tf); !s) throw ErrorException(s.error());
        adaptive.set_transfer_function(tf);
        r.tf_change = true;
      }
      gr::GazeInput gaze = centre;
      gaze.saccade = i == 0;
      breather.pause();
      const SchedSample before = sched_sample();
      auto f = adaptive.render(path.camera_at(r.t_s), gaze, true).value();
      const SchedSample after = sched_sample();
      r.cpu_run_ms = after.run_ms - before.run_ms;
      r.cpu_wait_ms = after.wait_ms - before.wait_ms;
      r.sys_idle_ms = (after.idle_ticks - before.idle_ticks) * ms_per_tick();
      r.sys_other_ms = (after.busy_ticks - before.busy_ticks) * ms_per_tick() - r.cpu_run_ms;
      r.ms = f.frame_ms;
      r.predicted = f.predicted_ms.value_or(-1);
      r.alternative = f.alternative_ms.value_or(-1);
      r.predictor_ms = f.predictor_ms;
      r.knobs = f.knobs;
      r.passes = f.passes;
      r.est_samples = f.estimated_samples_per_ray;
      r.est_shaded = f.estimated_shaded_per_ray;
      r.est_jumps = f.estimated_jumps_per_ray;
      r.measured_samples = f.measured_samples_per_ray;
      r.gpu_ms = f.gpu_ms;
      r.by = f.predicted_by;
      r.minor_faults = f.minor_faults;
      r.minor_faults_host = f.minor_faults_host;
      if (mode == gr::AdaptMode::none) {
        reference.push_back(std::move(f.image));
        r.psnr = quality::kPsnrCapDb;
        r.ssim = 1.0;
      } else {
        auto q = quality::measure(f.image, reference[static_cast<std::size_t>(i)]).value();
        r.psnr = q.psnr_db();
        r.ssim = q.ssim();
      }
      run.frames.push_back(r);
      if ((i + 1) % 20 == 0) log::info("adapt bench: ", gr::to_string(mode), " frame ", i + 1, "/", frames, " ", r.ms, " ms");
    }
    if (mode == gr::AdaptMode::none && target <= 0) {
      // T such that no adaption misses it by 2x or more somewhere: the median no-adaption frame,
      // or 95% of half the slowest if that is lower; whole ms.
      std::vector<double> none_ms;
      for (const auto& r : run.frames) none_ms.push_back(r.ms);
      const double slowest = *std::max_element(none_ms.begin(), none_ms.end());
      const double median = percentile(none_ms, 50);
      target = std::max(1.0, std::floor(std::min(median, 0.95 * slowest / 2.0)));
      std::printf("chose target T = %.0f ms (no adaption: median %.1f ms, slowest %.1f ms = %.2f T)\n", target, median,
                  slowest, slowest / target);
    }
    runs.push_back(std::move(run));
  }

  // Report.
  nlohmann::json modes = nlohmann::json::array();
  std::ostringstream csv;
  csv << "mode,frame,t_s,frame_ms,predicted_ms,alternative_ms,step_factor,resolution_scale,foveation_scale,passes,"
         "estimated_samples_per_ray,predictor_ms,psnr_db,ssim,tf_change,estimated_shaded_per_ray,estimated_jumps_per_ray,"
         "measured_samples_per_ray,timestamp_ms,krls_ms,linear_ms,combined_ms,cpu_run_ms,cpu_wait_ms,geometric_ms,"
         "sys_idle_ms,sys_other_ms,minor_faults,minor_faults_host\n";
  std::printf("\n%-11s %8s %8s %8s %8s %8s | %7s %8s %6s | %6s %6s %6s | %7s %6s %8s\n", "mode", "min", "p5", "median",
              "p95", "max", "rmse", "max_over", "over", "step", "res", "fov", "err_med", "p95", "pred_ms");
  for (auto& run : runs) {
    std::vector<double> ms, err, err_alt, pred_ms, psnr, ssim;
    double se = 0, max_over = 0, step = 0, res = 0, fovs = 0;
    int over = 0;
    for (std::size_t i = 0; i < run.frames.size(); ++i) {
      const auto& r = run.frames[i];
      ms.push_back(r.ms);
      se += (r.ms - target) * (r.ms - target);
      max_over = std::max(max_over, r.ms - target);
      over += r.ms > target;
      step += r.knobs.step_factor;
      res += r.knobs.resolution_scale;
      double fs_ = scales.empty() ? 1.0 : scales[static_cast<std::size_t>(std::clamp(r.knobs.foveation_level, 0, static_cast<int>(scales.size()) - 1))];
      fovs += fs_;
      if (r.predicted > 0) err.push_back(std::fabs(r.predicted - r.ms) / r.ms);
      if (r.alternative > 0) err_alt.push_back(std::fabs(r.alternative - r.ms) / r.ms);
      pred_ms.push_back(r.predictor_ms);
      if (run.mode != gr::AdaptMode::none) {
        psnr.push_back(r.psnr);
        ssim.push_back(r.ssim);
      }
      csv << gr::to_string(run.mode) << ',' << i << ',' << r.t_s << ',' << r.ms << ',' << r.predicted << ','
          << r.alternative << ',' << r.knobs.step_factor << ',' << r.knobs.resolution_scale << ',' << fs_ << ','
          << r.passes << ',' << r.est_samples << ',' << r.predictor_ms << ',' << r.psnr << ',' << r.ssim << ','
          << r.tf_change << ',' << r.est_shaded << ',' << r.est_jumps << ',' << r.measured_samples << ',' << r.gpu_ms
          << ',' << r.by[0] << ',' << r.by[1] << ',' << r.by[2] << ',' << r.cpu_run_ms << ',' << r.cpu_wait_ms << ','
          << r.by[3] << ',' << r.sys_idle_ms << ',' << r.sys_other_ms << ',' << r.minor_faults << ','
          << r.minor_faults_host << '\n';
    }
    const double n = static_cast<double>(run.frames.size());
    auto med = [](std::vector<double> v) { return v.empty() ? -1.0 : percentile(std::move(v), 50); };
    auto p95 = [](std::vector<double> v) { return v.empty() ? -1.0 : percentile(std::move(v), 95); };
    double mean_psnr = 0, mean_ssim = 0;
    for (double v : psnr) mean_psnr += v;
    for (double v : ssim) mean_ssim += v;
    if (!psnr.empty()) mean_psnr /= psnr.size(), mean_ssim /= ssim.size();
    if (run.mode == gr::AdaptMode::none) mean_psnr = quality::kPsnrCapDb, mean_ssim = 1.0;
    nlohmann::json j = {
        {"mode", gr::to_string(run.mode)},
        {"frames", run.frames.size()},
        {"frame_ms", dist_json(ms)},
        {"rmse_ms", std::sqrt(se / n)},
        {"max_over_ms", max_over},
        {"over_fraction", over / n},
        {"mean_step_factor", step / n},
        {"mean_resolution_scale", res / n},
        {"prediction_error", {{"median", med(err)}, {"p95", p95(err)}}},
        {"prediction_error_alternative",
         {{"predictor", predictor == gr::PredictorKind::krls ? "linear" : "krls"}, {"median", med(err_alt)}, {"p95", p95(err_alt)}}},
        {"psnr_db", mean_psnr},
        {"ssim", mean_ssim},
        {"predictor_ms", med(pred_ms)},
        {"predictor_ms_distribution", dist_json(pred_ms)},
    };
    if (cfg.foveated) j["mean_foveation_scale"] = fovs / n;
    j["prime_frames"] = run.prime_frames;
    {
      // Host work that varies per frame: page faults inside the timed passes are time the frame
      // pays and no feature predicts; the steady state (after the first 3 frames, not at a
      // transfer-function switch, whose new tables are fresh memory) should have none.
      std::vector<double> timed, host;
      long steady_timed = 0, steady_host = 0;
      int steady = 0;
      for (std::size_t i = 0; i < run.frames.size(); ++i) {
        const auto& r = run.frames[i];
        timed.push_back(static_cast<double>(r.minor_faults));
        host.push_back(static_cast<double>(r.minor_faults_host));
        if (i >= 3 && !r.tf_change) steady_timed += r.minor_faults, steady_host += r.minor_faults_host, ++steady;
      }
      j["minor_faults"] = {{"timed", dist_json(timed)},
                           {"host", dist_json(host)},
                           {"steady_state_frames", steady},
                           {"steady_state_timed_total", steady_timed},
                           {"steady_state_host_total", steady_host}};
    }
    // Every predictor's error on the same frames (only the active one chose the knobs), with the
    // sd of its log error: the quantity the margin and so the RMSE follow (docs/benchmarks/adapt.md).
    nlohmann::json by = nlohmann::json::object();
    const char* names[] = {"krls", "linear", "combined", "geometric"};
    for (std::size_t k = 0; k < 4; ++k) {
      std::vector<double> e, meas, pr;
      for (const auto& r : run.frames) {
        if (r.by[k] <= 0) continue;
        e.push_back(std::fabs(r.by[k] - r.ms) / r.ms);
        meas.push_back(r.ms);
        pr.push_back(r.by[k]);
      }
      by[names[k]] = {{"median", med(e)}, {"p95", p95(e)}, {"sd_log", gr::log_ratio_sd(meas, pr)}};
    }
    j["prediction_error_by_predictor"] = by;
    {
      std::vector<double> meas, pr;
      for (const auto& r : run.frames)
        if (r.predicted > 0) meas.push_back(r.ms), pr.push_back(r.predicted);
      j["prediction_error"]["sd_log"] = gr::log_ratio_sd(meas, pr);
    }
    modes.push_back(j);
    auto d = summarize(ms);
    std::printf("%-11s %8.1f %8.1f %8.1f %8.1f %8.1f | %7.1f %8.1f %5.1f%% | %6.2f %6.3f %6.2f | %6.1f%% %5.1f%% %8.3f\n",
                gr::to_string(run.mode), d.min, d.p5, d.median, d.p95, d.max, std::sqrt(se / n), max_over,
                100.0 * over / n, step / n, res / n, fovs / n, 100 * med(err), 100 * p95(err), med(pred_ms));
  }
  fs::create_directories(out_dir);
  fs::path csv_path = out_dir / "frames.csv";
  if (auto s = write_text_atomic(csv_path, csv.str()); !s) throw ErrorException(s.error());
  if (cfg.plots) {
    char title[256];
    std::snprintf(title, sizeof title, "%s, %s, %dx%d%s, T = %.0f ms", vol.name.c_str(), seq_path.filename().c_str(), w,
                  h, cfg.foveated ? " foveated" : "", target);
    if (auto s = write_plot(out_dir, csv_path, target, title); !s) log::warn("adapt bench: plot: ", s.error().message);
  }
  nlohmann::json doc = {
      {"benchmark", "adapt"},
      {"commit", build_commit()},
      {"commit_dirty", build_commit_dirty()},
      {"target_ms", target},
      {"target_chosen", cfg.target_ms <= 0},
      {"sequence", seq_path.string()},
      {"volume", volume_spec},
      {"resolution", std::to_string(w) + "x" + std::to_string(h)},
      {"foveated", cfg.foveated},
      {"foveation_scales", scales},
      {"mask_mar_samples", gr::kDefaultMarSamples},
      {"mask_density_floor", gr::kDefaultDensityFloor},
      {"predictor", gr::to_string(predictor)},
      {"primed", cfg.prime},
      {"margin", {{"z", cfg.margin_z}, {"window", cfg.margin_window}}},
      {"evidence", cfg.evidence},
      {"drop_margin", cfg.drop_margin},
      {"start_aim", cfg.start_aim},
      {"max_aim", cfg.max_aim},
      {"prime_frames", prime_frames},
      {"scheduling", scheduling_json(cfg, breather)},
      {"fps", cfg.fps},
      {"frames_per_mode", frames},
      {"max_step_factor", cfg.max_step},
      {"count_samples", cfg.count_samples},
      {"machine", to_json(describe_machine())},
      {"device", ctx.info().name},
      {"load_average_start", load_at_start},
      {"load_average_end", load_average()},
      {"timing", "host wall time submit -> fence of every pass of a frame (two-pass: both), no readback in it; "
                 "the shown image is read back afterwards, untimed, for the quality columns"},
      {"quality", "luma PSNR / SSIM (common/image_quality.hpp) of each frame against the no-adaption frame of the "
                  "same sequence time (scaled up bilinearly when cast at a lower resolution), mean over frames"},
      {"modes", modes},
      {"csv", csv_path.string()},
      {"plot", (out_dir / "frame_times.png").string()},
  };
  if (auto s = write_json_atomic(json_path, doc); !s) throw ErrorException(s.error());
  std::printf("target T = %.0f ms%s; JSON: %s; plot: %s\n", target, cfg.target_ms <= 0 ? " (chosen)" : "",
              json_path.string().c_str(), (out_dir / "frame_times.png").string().c_str());
  return 0;
}

}  // namespace

Body add_adapt(CLI::App& app) {
  auto* cmd = app.add_subcommand("adapt", "frame-time target: none / predictive / last-frame / two-pass on a sequence");
  auto cfg = std::make_shared<AdaptBenchConfig>();
  cmd->add_option("--volume", cfg->volume, "volume file or synthetic:<kind>[:<size>] (default: the sequence's)");
  cmd->add_option("--sequence", cfg->sequence, "camera path / interaction sequence (default: the shipped Mandelbulb one)");
  cmd->add_option("--resolution", cfg->resolution, "WIDTHxHEIGHT")->capture_default_str();
  cmd->add_option("--target-ms", cfg->target_ms, "target frame time (default: the median no-adaption frame or 95% of half the slowest, the lower)")
      ->check(CLI::Range(0.0, 100000.0));
  cmd->add_option("--fps", cfg->fps, "sequence times per second of the sequence")->capture_default_str();
  cmd->add_flag("--foveated", cfg->foveated, "foveated frames (masks at --foveation-scales, gaze at the centre)");
  cmd->add_option("--foveation-scales", cfg->foveation_scales, "mask density scales, comma-separated, including 1")
      ->capture_default_str();
  cmd->add_option("--predictor", cfg->predictor,
                  "krls | linear | combined (the two's geometric mean weighted by their recent errors) | geometric "
                  "(unweighted); every one's error is reported")
      ->capture_default_str();
  cmd->add_flag("!--no-prime", cfg->prime,
                "no warm start: each mode's predictor starts untrained at the first frame (the earlier behaviour)");
  cmd->add_option("--margin-z", cfg->margin_z,
                  "predictive: aim at T / exp(median + z x robust deviation) of the recent log errors")
      ->capture_default_str()->check(CLI::Range(0.0, 10.0));
  cmd->add_option("--margin-window", cfg->margin_window, "predictive: the margin's recent log errors (frames)")
      ->capture_default_str()->check(CLI::Range(4, 1000));
  cmd->add_option("--evidence", cfg->evidence,
                  "predictive: beyond the damping, the last frame's time extrapolated along the cost model's work "
                  "(work) or as 1 / step (step, the rule before session 10)")
      ->capture_default_str()->check(CLI::IsMember({"work", "step"}));
  cmd->add_option("--drop-margin", cfg->drop_margin,
                  "predictive: when the work falls by > 1.5x, follow the model past the damping at aim / this (1: the "
                  "damping holds)")
      ->capture_default_str()->check(CLI::Range(1.0, 4.0));
  cmd->add_option("--start-aim", cfg->start_aim,
                  "predictive: the aim (x T) until the margin has its first ratios (0.85 before session 11)")
      ->capture_default_str()->check(CLI::Range(0.5, 1.0));
  cmd->add_option("--max-aim", cfg->max_aim, "predictive: the margin's aim is at most this x T (1 before session 11)")
      ->capture_default_str()->check(CLI::Range(0.6, 1.0));
  cmd->add_option("--tf", cfg->tf, "transfer function before the sequence's first switch")->capture_default_str();
  cmd->add_option("--max-step", cfg->max_step, "coarsest step factor the controller may use")->capture_default_str()
      ->check(CLI::Range(1.0, 64.0));
  cmd->add_option("--probes", cfg->probes, "cost-model probe rays per side")->capture_default_str()->check(CLI::Range(2, 256));
  cmd->add_flag("--count-samples", cfg->count_samples,
                "diagnostic: the renderer counts its samples (CSV measured_samples_per_ray; a store per ray)");
  cmd->add_option("--device", cfg->device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  cmd->add_flag("--realtime", cfg->realtime,
                "run every mode under SCHED_FIFO (set before the Vulkan device, so lavapipe's threads inherit it; "
                "needs root or CAP_SYS_NICE; recorded in the JSON's scheduling)");
  cmd->add_option("--realtime-priority", cfg->realtime_priority, "--realtime: SCHED_FIFO priority")
      ->capture_default_str()->check(CLI::Range(1, 99));
  cmd->add_option("--realtime-breather", cfg->realtime_breather,
                  "--realtime: untimed sleep before each frame, as a fraction of the time since the last one (keeps "
                  "the process below kernel.sched_rt_runtime_us, which otherwise stops it ~50 ms a second)")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--json", cfg->json_path, "JSON report (plot and per-frame CSV in <stem>-plots/ beside it)")
      ->capture_default_str();
  cmd->add_option("--mask-cache", cfg->mask_cache, "sampling mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  cmd->add_option("--out-dir", cfg->out_dir, "plot and per-frame CSV (default: <json stem>-plots beside the JSON)");
  cmd->add_flag("!--no-plots", cfg->plots, "skip the gnuplot PNG");
  cmd->add_flag("--noise-floor", cfg->noise_floor,
                "measure the frame-time noise no predictor can remove instead: one fixed frame rendered "
                "--noise-frames times, and --noise-passes no-adaption passes over the sequence (host and "
                "timestamp times; LP_NUM_THREADS is recorded)");
  cmd->add_option("--noise-frames", cfg->noise_frames, "--noise-floor: renders of the fixed frame")
      ->capture_default_str()->check(CLI::Range(3, 10000));
  cmd->add_option("--noise-passes", cfg->noise_passes, "--noise-floor: no-adaption passes over the sequence")
      ->capture_default_str()->check(CLI::Range(2, 100));
  cmd->add_option("--noise-time", cfg->noise_time_s, "--noise-floor: sequence time (s) of the fixed frame")
      ->capture_default_str()->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--noise-gap-ms", cfg->noise_gap_ms,
                  "--noise-floor: sleep this long before each render of the fixed frame (cores idle between frames)")
      ->capture_default_str()->check(CLI::Range(0.0, 10000.0));
  return [cfg] { return run(*cfg); };
}

}  // namespace gazecast::bench
