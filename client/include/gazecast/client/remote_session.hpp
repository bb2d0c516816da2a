#pragma once
// The two programs of the remote session (issue 16): gazecast-server --remote (render the rays
// for the client's gaze, send the samples) and gazecast-client (send the gaze, reconstruct,
// show). The sockets and timing are in remote.hpp; the wire in docs/PROTOCOL.md.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

#include "gazecast/client/remote.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

struct RemoteServeConfig {
  std::string volume;                 // file or synthetic:<kind>[:<size>]
  std::string transfer_function = "default";
  std::filesystem::path mask_file;    // the session's mask (the client needs the same file)
  std::string address = "127.0.0.1";
  int port = 5700;                    // gaze and NACKs in
  std::optional<Endpoint> send_to;    // the stream's destination (default: the gaze's sender)
  int frames = 0;                     // serve this many frames, then stop (0: no limit)
  double idle_exit_s = 0;             // stop after this long without a gaze once one came (0: never)
  double orbit_deg_per_frame = 0.0;   // camera orbit per frame served
  double rate_mbps = 400;
  SamplesCoder coder = SamplesCoder::x264_levels;  // zstd-delta / raw: lossless, every chunk on its own
  std::string device = "auto";
  std::filesystem::path report;       // JSON summary (optional)
};
Status serve_remote(const RemoteServeConfig& config);

struct RemoteViewerConfig {
  Endpoint server;
  std::filesystem::path mask_file;
  std::string gaze = "simulate";      // a recording, simulate or mouse
  std::string address = "127.0.0.1";
  int port = 0;                       // the stream arrives here
  int frames = 0;                     // 0: until the window closes (headless needs > 0)
  bool headless = false;
  std::filesystem::path save_frames;  // frame_NNNN.png here (headless or not)
  double deadline_ms = 60;
  double timeout_s = 10;              // no frame at all for this long: stop with an error
  std::uint64_t seed = 1;             // simulator
  std::string device = "auto";
  std::filesystem::path report;       // JSON summary: frames shown, latency, bits (optional)
};
Status run_remote_viewer(const RemoteViewerConfig& config);

}  // namespace gazecast::client
