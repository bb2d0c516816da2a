#pragma once
// gazecast-server: makes the wall's frames (the Vulkan raycaster's volume rendering, or
// synthetic content; client/wall_content.hpp), encodes each node's region foveated, packetises
// every node's stream as RTP/H.264 and sends it paced over UDP; takes foveal regions and
// key-frame requests from the back channel. Writes one SDP file per node and a JSON report of
// every frame (sizes, stage timings, which foveal regions shaped its QP map).
//
// As an MPI program (`mpirun -np K gazecast-server`) the nodes are split among the ranks
// (sort-first, server_group.hpp): each rank makes, encodes and sends only its nodes, all ranks
// the same frame index with the same camera. Rank 0 owns the back channel: it passes the foveal
// regions and key-frame requests to every rank with each frame, and forwards a NACK to the rank
// that holds the node's retransmission history. The report (rank 0's) covers every node.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "gazecast/client/wall_content.hpp"
#include "gazecast/common/result.hpp"

namespace gazecast::client {

class ServerGroup;

// How the nodes' streams are encoded: a plain struct that the command line fills and that
// becomes the encoder library's SessionConfig.
struct ServerEncoding {
  // QP policy: foveated (best_qp in the foveal core, falling off to worst_qp), fixed (medium),
  // low | medium | high | budgeted (encoder/wall_encoder.hpp).
  std::string mode = "foveated";
  double budget_mbps = 20;    // budgeted: cap for all nodes together (each rank takes its share)
  int best_qp = 22;
  int worst_qp = 40;
  int fixed_qp = 30;
  // foveated / budgeted: thesis (50 x 50 deg region per user, best_qp in its core) or acuity
  // (per macroblock the coarsest QP no viewer resolves, from the eyes and gaze points on the back
  // channel; within best_qp..worst_qp). encoder::Regions.
  std::string regions = "thesis";
  // acuity: the relation's visibility threshold (foveal: CT0 everywhere | eccentric: Geisler-
  // Perry's rise with eccentricity) and a floor (at most acuity_floor_qp within acuity_floor_deg
  // of a gaze; 0: none), foveation::AcuityQpParams. gazecast-bench stream's acuity row uses
  // eccentric, 2.5 deg, QP 29.
  std::string acuity_threshold = "foveal";
  double acuity_floor_deg = 0;
  int acuity_floor_qp = 51;
  // acuity: the foveation prefilter (encoder::PrefilterParams): each macroblock low-passed to the
  // finest detail any viewer resolves there before x264 sees it; --no-prefilter turns it off.
  bool prefilter = true;
  // foveated: refine still pictures step by step to refine_qp (encoder::RefineParams).
  bool refine = false;
  int refine_qp = 31;
  int refine_step = 4;
  bool intra_refresh = true;
  int keyframe_interval = 60;
};

struct ServerConfig {
  int columns = 3;           // wall = columns x rows nodes of node_width x node_height pixels
  int rows = 1;
  int node_width = 320;
  int node_height = 240;
  double wall_width_m = 6.0;  // physical wall size (foveal regions)
  double wall_height_m = 2.25;
  int fps = 60;
  std::int64_t frames = 300;  // 0: until stopped
  std::string address = "127.0.0.1";  // where the nodes listen (loopback only in tests)
  int base_port = 5004;       // node k listens on base_port + 2k
  int back_port = 5000;       // the server's back-channel port
  std::size_t max_payload = 1200;
  double rate_mbps = 400;     // pacing: token bucket rate...
  int burst_packets = 8;      // ...and depth
  ServerEncoding encoding;
  ContentConfig content;      // its fps is taken from `fps`
  // How the ranks divide the rendering (volume content; synthetic content draws whole frames):
  // "strips" (balanced full-height strips whose borders follow the measured cost, the pixels
  // then sent to each node's rank: strips.hpp) or "nodes" (each rank renders its own nodes).
  std::string balance = "strips";
  // Wait for a hello from this many nodes before the first frame (0: start at once).
  int wait_nodes = 0;
  std::chrono::milliseconds wait_timeout{15000};
  // Key-frame requests: one sent before the node's last IDR was sent is answered by it
  // (docs/PROTOCOL.md); any request is honoured once the last IDR is this old.
  std::chrono::milliseconds max_idr_wait{100};
  // After the last frame the back channel stays open this long, so NACKs for the last frames'
  // packets are still answered (longer than the nodes' 40 ms reassembly deadline).
  std::chrono::milliseconds linger{100};
  // Back channel (docs/PROTOCOL.md, Authentication): messages are sealed with a session key,
  // read from key_file or, without one, made at start and written to sdp_dir/session.key
  // (mode 0600). insecure: plain messages as before (stock tools), no source checks; logged.
  bool insecure = false;
  std::filesystem::path key_file;
  // Budgets: key frames at most one per node per min_idr_interval; retransmission per node at
  // most retransmit_share of the node's own media bytes (plus retransmit_depth_bytes).
  std::chrono::milliseconds min_idr_interval{50};
  double retransmit_share = 0.5;
  double retransmit_depth_bytes = 64 * 1024;
  // FEC (fec.hpp): XOR parity with every node's stream, announced in its SDP.
  bool fec = false;
  int fec_columns = 8;
  int fec_rows = 1;
  int fec_block_frames = 4;
  std::filesystem::path sdp_dir;  // node<k>.sdp; empty: none
  std::filesystem::path report;   // JSON report; empty: none
};

// Runs the session to its end; the report is also returned (on rank 0; the others return an
// empty object). A failed start on some rank fails every rank: that rank's error carries the
// message, the others return an Error with an empty message (nothing more to say).
Result<nlohmann::json> run_server(const ServerConfig& config, ServerGroup& group);
Result<nlohmann::json> run_server(const ServerConfig& config);  // a group of one

}  // namespace gazecast::client
