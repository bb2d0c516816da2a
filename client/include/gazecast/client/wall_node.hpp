#pragma once
// One display node of the wall (one MPI rank): receives its stream (Asio, large receive
// buffer), reorders and reassembles it (FrameAssembler), decodes on a thread of its own, and
// shows frames in lockstep with the other nodes (SwapBarrier). The node whose `tracking` flag
// is set also simulates head tracking and sends the foveal regions to the server.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "gazecast/client/back_channel_auth.hpp"
#include "gazecast/client/swap_barrier.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

struct WallNodeConfig {
  int node = 0;                        // this node's index (= its stream)
  std::string address = "127.0.0.1";  // where to listen / where the server is
  int base_port = 5004;                // node k listens on base_port + 2k
  int back_port = 5000;                // the server's back channel
  int receive_buffer = 8 << 20;        // SO_RCVBUF asked for (the kernel may cap it)
  std::int64_t frames = 0;             // frames the server sends (0: until idle)
  int fps = 60;                        // display pace; also the swap wait
  std::chrono::milliseconds deadline{40};       // incomplete frames dropped after this
  std::chrono::milliseconds reorder_window{5};  // ...or this long after a later frame completed
  std::chrono::milliseconds idle_timeout{2000};  // no datagram this long after the first: done
  std::chrono::milliseconds start_timeout{15000};  // nothing arrived this long: an error
  // A silence this long in the middle of the stream is reported as an outage of the server (log
  // and JSON); the node keeps its last picture and takes the stream again when it comes back.
  std::chrono::milliseconds outage_after{250};
  std::chrono::milliseconds keyframe_retry{50};
  // Retransmission requests (NACK) per missing packet; 0: none, a loss costs its frame and the
  // frames until the next IDR (docs/PROTOCOL.md).
  int nack_requests = 4;
  std::chrono::milliseconds nack_delay{2};
  std::chrono::milliseconds nack_retry{8};
  int max_lag = 6;                     // swap rule: backlog shown in order up to this (swap_barrier.hpp)
  double loss = 0;                     // injected drop probability of incoming datagrams
  std::uint64_t loss_seed = 1;
  // Head tracking (the tracking node only): simulated users in front of a wall of this size.
  bool tracking = false;
  int users = 1;
  // "walkers": client/scene.hpp (always moving, what the tests use); "gaze_sim": the gaze
  // module's wall-user simulator (walks, pauses, looks around; head and look-at point).
  std::string heads = "walkers";
  std::uint64_t heads_seed = 1;
  int wall_width_px = 960, wall_height_px = 240;
  double wall_width_m = 6.0, wall_height_m = 2.25;
  // Display: a GLFW window, or headless (statistics and optional PNG dumps).
  bool window = false;
  int node_width = 320, node_height = 240;  // window size
  int window_x = 0, window_y = 0;
  std::filesystem::path dump_dir;      // every dump_every-th shown frame as PNG; empty: none
  int dump_every = 0;
  // Every node's shown frame as DIR/node<k>_<frame>.png and, on rank 0, the stitched wall
  // picture DIR/wall_<frame>.png: the first shown frame and then those whose index is a
  // multiple of save_every (so runs can be compared frame by frame). Empty: none.
  std::filesystem::path save_dir;
  int save_every = 1;
  bool export_qp = false;              // decoder exports per-macroblock QP (in the report)
  std::filesystem::path report;        // JSON report of this node
  // Back channel: sealed with the session key in key_file (the server's session.key; waited
  // for up to start_timeout, re-read when the server replaces it), or plain with insecure.
  bool insecure = false;
  std::filesystem::path key_file;
};

// Runs until every node is done (stream end or idle) and returns this node's report. An error
// when no datagram arrived within the start timeout (no server: a clear failure, not a report
// of zero frames).
Result<nlohmann::json> run_wall_node(const WallNodeConfig& config, SwapBarrier& barrier);

}  // namespace gazecast::client
