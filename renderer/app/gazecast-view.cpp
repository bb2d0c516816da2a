// gazecast-view: a desktop session with the foveated renderer. The gaze comes from a recording
// (any format gaze_sim reads; real time or locked to frames), the simulator or the mouse; a
// window shows the frame, or --headless records every frame to PNG and the frame times to CSV.
#include <cstdio>
#include <memory>
#include <string>

#include "gazecast/common/app.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/gaze_sim/read.hpp"
#include "gazecast/gaze_sim/simulate.hpp"
#include "gazecast/gaze_sim/source.hpp"
#include "gazecast/renderer/adapt.hpp"
#include "gazecast/renderer/foveated_mask.hpp"
#include "gazecast/renderer/foveated_session.hpp"
#include "gazecast/renderer/realtime.hpp"
#include "gazecast/stippling/mask.hpp"
#include "gazecast/stippling/stipple.hpp"

namespace gr = gazecast::renderer;
namespace gz = gazecast::gaze;
using gazecast::ErrorException;

namespace {

struct Config {
  std::string volume = gr::kDefaultVolume;
  std::string tf = "default";
  int width = 1024, height = 1024;
  std::string gaze_file;
  std::string gaze_clock = "real";  // real | frames
  double frame_rate = 60;
  bool loop = false;
  bool simulate = false;
  bool mouse = false;
  std::uint64_t sim_seed = 1;
  bool headless = false;
  int frames = 0;
  std::string record_dir;
  bool no_png = false;
  bool regular = false, sparse = false, no_fixation = false, no_temporal = false, no_step_factors = false;
  bool spin = false;
  std::string mask_file;
  std::string mask_cache;
  std::uint64_t mask_seed = 1;
  std::string device = "auto";
  double target_ms = 0;
  std::string adapt = "predictive";
  std::string record_sequence;
  bool realtime = false;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gazecast-view: foveated volume rendering driven by a gaze recording, the simulator or the mouse",
               "gazecast-view"};
  gazecast::add_log_level_option(app);
  Config c;
  app.add_option("--volume", c.volume, "volume file or synthetic:<kind>[:<size>]")->capture_default_str();
  app.add_option("--tf", c.tf, "transfer function preset or file")->capture_default_str();
  app.add_option("--width", c.width, "viewport width (the mask is built for it)")->capture_default_str()->check(CLI::Range(16, 8192));
  app.add_option("--height", c.height, "viewport height")->capture_default_str()->check(CLI::Range(16, 8192));
  app.add_option("--gaze", c.gaze_file, "gaze recording (Tobii, EyeLink ASC, Pupil, gazecast CSV)");
  app.add_option("--gaze-clock", c.gaze_clock, "real: play in real time; frames: one frame = 1/--frame-rate s")
      ->check(CLI::IsMember({"real", "frames"}))->capture_default_str();
  app.add_option("--frame-rate", c.frame_rate, "frames clock: stream seconds per frame = 1/rate")->capture_default_str();
  app.add_flag("--loop", c.loop, "start the recording over at its end");
  app.add_flag("--simulate", c.simulate, "gaze from the viewing simulator (default without --gaze/--mouse)");
  app.add_option("--sim-seed", c.sim_seed, "simulator seed")->capture_default_str();
  app.add_flag("--mouse", c.mouse, "the mouse cursor is the gaze (window only; default in a window without --gaze)");
  app.add_flag("--headless", c.headless, "no window: record PNG frames and frames.csv");
  app.add_option("--frames", c.frames, "stop after this many frames (headless: required)");
  app.add_option("--record", c.record_dir, "headless: folder for frame_NNNNN.png and frames.csv");
  app.add_flag("--no-png", c.no_png, "headless: frame times only");
  app.add_flag("--regular", c.regular, "start with the regular (dense) renderer (F toggles)");
  app.add_flag("--sparse", c.sparse, "show the sparse samples without reconstruction (P toggles)");
  app.add_flag("--no-fixation", c.no_fixation, "hide the fixation point (G toggles)");
  app.add_flag("--no-temporal", c.no_temporal, "no temporal smoothing of the periphery (T toggles)");
  app.add_flag("--no-step-factors", c.no_step_factors, "base step on every ray");
  app.add_flag("--spin", c.spin, "turn the camera every frame (the temporal filter stays off)");
  app.add_option("--mask", c.mask_file, "a prebuilt mask (gazecast-stipple) instead of building one");
  app.add_option("--mask-cache", c.mask_cache, "mask cache folder (default: $XDG_CACHE_HOME/gazecast/masks)");
  app.add_option("--mask-seed", c.mask_seed, "seed of a built mask")->capture_default_str();
  app.add_option("--device", c.device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  app.add_option("--target-ms", c.target_ms,
                 "hold this frame time (ms): step factor (and resolution for regular frames) chosen per frame")
      ->check(CLI::Range(0.1, 100000.0));
  app.add_option("--adapt", c.adapt, "with --target-ms: predictive | last-frame | two-pass | none")
      ->check(CLI::IsMember({"predictive", "last-frame", "two-pass", "none"}))
      ->capture_default_str();
  app.add_option("--record-sequence", c.record_sequence,
                 "write the camera and transfer-function changes as a camera path (docs/FORMATS.md) at the end");
  app.add_flag("--realtime", c.realtime,
               "render under SCHED_FIFO priority 1 (set before the Vulkan device, so lavapipe's threads inherit it; "
               "needs root or CAP_SYS_NICE): another process cannot take a core from a frame");

  return gazecast::run_app(app, argc, argv, [&] {
    if (!c.gaze_file.empty() + c.simulate + c.mouse > 1) {
      throw ErrorException({"choose one gaze source: --gaze, --simulate or --mouse"});
    }
    if (c.headless && c.mouse) throw ErrorException({"--mouse needs a window (drop --headless)"});
    if (c.headless && c.frames <= 0) throw ErrorException({"--headless needs --frames N"});
    if (app.count("--adapt") && c.target_ms <= 0) throw ErrorException({"--adapt needs --target-ms T"});
    auto volume = gr::load_volume(c.volume).value();
    auto tf = gr::transfer_function_from_spec(c.tf).value();

    // A prebuilt mask loads in about a second and names the display; a mask to build (seconds
    // to a minute) waits until the gaze recording has been read, so a bad recording fails first.
    gazecast::stippling::SamplingMask mask;
    gazecast::stippling::StippleConfig sc;
    // The foveated renderer's tuned mask (docs/FOVEATED.md): density capped by acuity, floor.
    sc.acuity.mar_samples = gr::kDefaultMarSamples;
    sc.acuity.density_floor = gr::kDefaultDensityFloor;
    sc.screen_width = c.width;
    sc.screen_height = c.height;
    sc.seed = c.mask_seed;
    if (!c.mask_file.empty()) mask = gazecast::stippling::load_sampling_mask(c.mask_file, {c.width, c.height}).value();
    const auto display = c.mask_file.empty() ? sc.display : mask.view.display;

    gr::SessionOptions o;
    o.headless = c.headless;
    o.max_frames = c.frames;
    o.record_dir = c.record_dir;
    o.record_png = !c.no_png;
    o.foveated = !c.regular;
    o.sparse_only = c.sparse;
    o.show_fixation = !c.no_fixation;
    o.spin = c.spin;
    o.foveated_options.temporal = !c.no_temporal;
    o.foveated_options.step_factors = !c.no_step_factors;
    o.context.device = c.device;
    o.target_ms = c.target_ms;
    o.adapt = gr::parse_adapt_mode(c.adapt).value();
    o.record_sequence = c.record_sequence;
    o.volume_name = c.volume;
    o.tf_spec = c.tf;
    const auto clock = c.gaze_clock == "frames" ? gz::PlaybackClock::frame_locked : gz::PlaybackClock::real_time;
    std::unique_ptr<gz::GazeSource> source;
    if (!c.gaze_file.empty()) {
      gz::ReadOptions ro;
      ro.screen_width_px = display.width_px;
      ro.screen_height_px = display.height_px;
      auto rec = gz::read_recording(c.gaze_file, ro);
      if (!rec) throw ErrorException({rec.error()});
      o.gaze_display_width = rec->stream.screen_width_px;
      o.gaze_display_height = rec->stream.screen_height_px;
      gazecast::log::info("view: ", rec->stream.samples.size(), " gaze samples from ", c.gaze_file, " (",
                          gz::to_string(rec->report.format), ")");
      gz::PlaybackOptions po;
      po.clock = clock;
      po.frame_rate_hz = c.frame_rate;
      po.loop = c.loop;
      po.hold_last_valid = true;
      source = std::make_unique<gz::PlaybackSource>(std::move(rec->stream), po);
    } else if (c.mouse || (!c.simulate && !c.headless)) {
      o.mouse_gaze = true;  // a window without a recording or --simulate: the mouse
    } else {
      // The simulated viewer looks at the rendered viewport, not elsewhere on the monitor.
      gz::ViewingParams vp;
      vp.seed = c.sim_seed;
      vp.width_px = c.width;
      vp.height_px = c.height;
      o.gaze_in_viewport = true;
      vp.pixels_per_degree = display.pixels_per_degree();
      source = std::make_unique<gz::SimulatedSource>(vp, clock, c.frame_rate);
    }
    if (c.mask_file.empty()) {
      mask = gr::cached_sampling_mask(sc, c.mask_cache.empty() ? gr::default_mask_cache_dir() : std::filesystem::path(c.mask_cache))
                 .value();
    }
    auto cam = gr::frame_box(volume.half_extent(), static_cast<float>(c.width) / static_cast<float>(c.height));
    // After the mask build (its threads stay normal), before run_session creates the device.
    if (c.realtime) {
      if (auto s = gr::request_realtime_scheduling(1); !s) throw ErrorException(s.error());
    }
    auto report = gr::run_session(o, volume, tf, cam, mask, source.get()).value();
    std::printf("%d frames, mean %.1f ms/frame, %d saccades\n", report.frames, report.mean_frame_ms, report.saccades);
    if (c.headless && !c.record_dir.empty()) std::printf("recorded to %s (frames.csv)\n", c.record_dir.c_str());
    return gazecast::kExitOk;
  });
}
