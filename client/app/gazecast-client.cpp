// gazecast-client: the remote viewer (issue 16). Sends its gaze to gazecast-server --remote every
// frame, receives the samples the server cast for it, reconstructs and smooths them on its own
// Vulkan device and shows them (a GLFW window, or headless with --save-frames).
#include "gazecast/client/remote_session.hpp"
#include "gazecast/common/app.hpp"

int main(int argc, char** argv) {
  using namespace gazecast;
  client::RemoteViewerConfig c;
  std::string server, save;
  CLI::App app{"gazecast-client: remote eye-tracked viewer; reconstructs the foveated samples gazecast-server --remote "
               "sends for its gaze",
               "gazecast-client"};
  add_log_level_option(app);
  app.add_option("--server", server, "gazecast-server --remote's HOST:PORT")->required();
  app.add_option("--mask", c.mask_file, "the sampling mask file (the server's own; checked by content hash)")
      ->required()->check(CLI::ExistingFile);
  app.add_option("--gaze", c.gaze, "FILE (a recording: Tobii, EyeLink ASC, Pupil, gazecast CSV) | simulate | mouse")
      ->capture_default_str();
  app.add_flag("--headless", c.headless, "no window (needs --frames)");
  app.add_option("--frames", c.frames, "frames to request (0: until the window closes)")->check(CLI::NonNegativeNumber);
  app.add_option("--save-frames", save, "write every shown picture as frame_NNNN.png here");
  app.add_option("--address", c.address, "local address to receive on")->capture_default_str();
  app.add_option("--port", c.port, "local port the stream arrives on (0: any)")->check(CLI::Range(0, 65535));
  app.add_option("--deadline-ms", c.deadline_ms, "after a frame's first datagram, show what arrived")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--timeout-s", c.timeout_s, "stop with an error after this long without a frame")
      ->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--seed", c.seed, "gaze simulator seed")->capture_default_str();
  app.add_option("--device", c.device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  std::string report;
  app.add_option("--report", report, "write a JSON summary (frames shown, latency, bytes) here");
  return run_app(app, argc, argv, [&] {
    c.server = client::parse_endpoint(server).value();
    c.save_frames = save;
    c.report = report;
    client::run_remote_viewer(c).value();
    return kExitOk;
  });
}
