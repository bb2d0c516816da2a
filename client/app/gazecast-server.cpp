// gazecast-server: streams a wall's frames to its display nodes as RTP/H.264 over UDP. Started
// by mpirun (mpirun -np K gazecast-server ...), the ranks split the nodes among themselves.
#include <cstring>
#include <optional>

#include "gazecast/client/mpi_barrier.hpp"
#include "gazecast/client/remote_session.hpp"
#include "gazecast/client/server.hpp"
#include "gazecast/client/server_group.hpp"
#include "gazecast/common/app.hpp"
#include "gazecast/common/log.hpp"

namespace {

// gazecast-server --remote (issue 16): one remote viewer, foveated samples instead of pixels.
int remote_main(int argc, char** argv) {
  using namespace gazecast;
  client::RemoteServeConfig c;
  bool remote = false;
  std::string send_to, coder = "x264-levels", mask, report;
  CLI::App app{"gazecast-server --remote: render the sampling mask's rays for a remote viewer's gaze and send their "
               "colours (docs/PROTOCOL.md, Samples payload) to gazecast-client",
               "gazecast-server --remote"};
  add_log_level_option(app);
  app.add_flag("--remote", remote, "the remote session (this mode)")->required();
  app.add_option("--volume", c.volume, "a volume file (.nii, .nii.gz, .mhd, .mha, .dat) or synthetic:<kind>[:<size>]")
      ->required();
  app.add_option("--mask", mask, "the sampling mask file (gazecast-stipple; the client needs the same file)")
      ->required()->check(CLI::ExistingFile);
  app.add_option("--tf", c.transfer_function, "transfer function preset or file")->capture_default_str();
  app.add_option("--address", c.address, "address to listen on")->capture_default_str();
  app.add_option("--port", c.port, "UDP port for the client's gaze and NACKs")->capture_default_str()->check(CLI::Range(0, 65535));
  app.add_option("--send-to", send_to, "HOST:PORT the stream goes to (default: where the gaze comes from; a relay in tests)");
  app.add_option("--frames", c.frames, "stop after serving this many frames (0: no limit)")->check(CLI::NonNegativeNumber);
  app.add_option("--idle-exit-s", c.idle_exit_s, "stop this long after the last gaze (0: never)")->check(CLI::NonNegativeNumber);
  app.add_option("--orbit-deg-per-frame", c.orbit_deg_per_frame, "camera orbit per frame served")->capture_default_str();
  app.add_option("--rate-mbps", c.rate_mbps, "pacing rate")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--coder", coder,
                 "samples coder: x264-levels (the level-packed picture as H.264) | zstd-delta | raw (lossless)")
      ->capture_default_str()->check(CLI::IsMember({"x264-levels", "zstd-delta", "raw"}));
  app.add_option("--device", c.device, "Vulkan device: auto | gpu | cpu | index | name")->capture_default_str();
  app.add_option("--report", report, "JSON summary of the session");
  return run_app(app, argc, argv, [&] {
    c.mask_file = mask;
    c.report = report;
    c.coder = coder == "raw"          ? client::SamplesCoder::raw
              : coder == "zstd-delta" ? client::SamplesCoder::zstd_delta
                                      : client::SamplesCoder::x264_levels;
    if (!send_to.empty()) c.send_to = client::parse_endpoint(send_to).value();
    log::set_prefix("server");
    client::serve_remote(c).value();
    return kExitOk;
  });
}

}  // namespace

int main(int argc, char** argv) {
  using namespace gazecast;
  for (int i = 1; i < argc; ++i)
    if (std::strcmp(argv[i], "--remote") == 0) return remote_main(argc, argv);
  // MPI only under mpirun: a plain `gazecast-server` is one rank and needs no MPI runtime.
  std::optional<client::MpiEnvironment> mpi;
  if (client::launched_by_mpirun()) mpi.emplace(argc, argv);
  client::ServerConfig c;
  client::ServerEncoding& e = c.encoding;
  CLI::App app{"gazecast-server: encode every display node's region and stream it as RTP/H.264 (RFC 6184); "
               "with --remote, one remote viewer's foveated samples instead (gazecast-server --remote --help)",
               "gazecast-server"};
  add_log_level_option(app);
  app.add_option("--columns", c.columns, "wall nodes per row")->check(CLI::Range(1, 64));
  app.add_option("--rows", c.rows, "rows of wall nodes")->check(CLI::Range(1, 64));
  app.add_option("--nodes", c.columns, "shorthand: a row of N nodes")->check(CLI::Range(1, 64));
  // Odd sizes would only fail later, in the encoder, without naming the option.
  const CLI::Validator even(
      [](std::string& v) { return (v.empty() || (v.back() - '0') % 2 == 0) ? std::string() : "value " + v + " is odd (YUV 4:2:0 needs even sizes)"; },
      "EVEN");
  app.add_option("--node-width", c.node_width, "pixels per node (even)")->check(CLI::Range(16, 8192))->check(even);
  app.add_option("--node-height", c.node_height, "pixels per node (even)")->check(CLI::Range(16, 8192))->check(even);
  app.add_option("--wall-width-m", c.wall_width_m, "physical wall width")->check(CLI::PositiveNumber);
  app.add_option("--wall-height-m", c.wall_height_m, "physical wall height")->check(CLI::PositiveNumber);
  app.add_option("--fps", c.fps, "frame rate")->check(CLI::Range(1, 240));
  app.add_option("--frames", c.frames, "frames to send (0: until SIGINT)")->check(CLI::NonNegativeNumber);
  app.add_option("--address", c.address, "node and back-channel address (loopback in tests)");
  app.add_option("--base-port", c.base_port, "node k listens on base-port + 2k")->check(CLI::Range(1024, 65000));
  app.add_option("--back-port", c.back_port, "back-channel port of this server")->check(CLI::Range(1024, 65535));
  app.add_option("--max-payload", c.max_payload, "RTP payload bytes per datagram")->check(CLI::Range(100, 8000));
  app.add_option("--rate-mbps", c.rate_mbps, "pacing rate")->check(CLI::PositiveNumber);
  app.add_option("--mode", e.mode, "QP policy: foveated | fixed | low | medium | high | budgeted")
      ->check(CLI::IsMember({"foveated", "fixed", "low", "medium", "high", "budgeted"}));
  app.add_option("--budget-mbps", e.budget_mbps, "budgeted: cap for all nodes together")->check(CLI::PositiveNumber);
  app.add_option("--best-qp", e.best_qp, "foveated: QP in the foveal core")->check(CLI::Range(0, 51));
  app.add_option("--worst-qp", e.worst_qp, "foveated: QP outside every region")->check(CLI::Range(0, 51));
  app.add_option("--qp", e.fixed_qp, "fixed: QP of every macroblock")->check(CLI::Range(0, 51));
  app.add_option("--regions", e.regions,
                 "foveated / budgeted: thesis (a 50 x 50 deg region per user) | acuity (per macroblock the coarsest QP "
                 "no viewer resolves, from the eyes and gaze points the wall sends; within --best-qp..--worst-qp)")
      ->check(CLI::IsMember({"thesis", "acuity"}));
  app.add_option("--acuity-threshold", e.acuity_threshold,
                 "--regions acuity: visibility threshold: foveal (CT0 everywhere) | eccentric (Geisler-Perry's rise with eccentricity)")
      ->check(CLI::IsMember({"foveal", "eccentric"}));
  app.add_option("--acuity-floor-deg", e.acuity_floor_deg, "--regions acuity: within this eccentricity at most --acuity-floor-qp (0: none)")
      ->check(CLI::Range(0.0, 90.0));
  app.add_option("--acuity-floor-qp", e.acuity_floor_qp, "--regions acuity: the floor's QP")->check(CLI::Range(0, 51));
  bool no_prefilter = false;
  app.add_flag("--no-prefilter", no_prefilter,
               "--regions acuity: no foveation prefilter (by default each macroblock is low-passed to the finest detail any viewer resolves there)");
  app.add_flag("--refine", e.refine, "foveated: refine a still picture step by step to --refine-qp (docs/ENCODER.md)");
  app.add_option("--refine-qp", e.refine_qp, "--refine: QP every macroblock reaches while the picture is still")
      ->check(CLI::Range(0, 51));
  app.add_option("--refine-step", e.refine_step, "--refine: QP lowered per still frame")->check(CLI::Range(1, 51));
  client::ContentConfig& content = c.content;
  app.add_option("--content", content.kind, "what the wall shows: volume (the Vulkan raycaster) | synthetic (no renderer)")
      ->check(CLI::IsMember({"synthetic", "volume"}));
  app.add_option("--volume", content.volume, "volume content: a volume file (.nii, .nii.gz, .mhd, .mha, .dat) or synthetic:<kind>[:<size>]");
  app.add_option("--tf", content.transfer_function, "volume content: transfer function preset or file");
  app.add_option("--camera", content.camera, "volume content: orbit, or a camera path file (docs/FORMATS.md)");
  app.add_option("--orbit-deg-per-s", content.orbit_deg_per_s, "orbit camera speed")->check(CLI::Range(-3600.0, 3600.0));
  app.add_option("--zoom", content.zoom, "orbit camera: distance = whole-volume framing / zoom")->check(CLI::PositiveNumber);
  app.add_option("--balance", c.balance,
                 "volume content with several ranks: strips (each rank renders a full-height strip of the wall, "
                 "borders moved every frame towards equal render time, pixels sent to each node's rank) | nodes "
                 "(each rank renders its own nodes)")
      ->check(CLI::IsMember({"strips", "nodes"}));
  app.add_option("--device", content.device, "Vulkan device: auto | gpu | cpu | index | name");
  bool idr_only = false;
  app.add_flag("--periodic-idr", idr_only, "an IDR every keyframe interval instead of intra refresh");
  app.add_option("--keyframe-interval", e.keyframe_interval, "frames per intra refresh / IDR period")->check(CLI::Range(1, 10000));
  app.add_option("--wait-nodes", c.wait_nodes, "wait for a hello from this many nodes first")->check(CLI::Range(0, 4096));
  int wait_ms = static_cast<int>(c.wait_timeout.count());
  app.add_option("--wait-timeout-ms", wait_ms, "how long to wait for them")->check(CLI::Range(1, 600000));
  app.add_option("--sdp-dir", c.sdp_dir, "write node<k>.sdp (and session.key, unless --key-file) here");
  app.add_option("--report", c.report, "JSON report of the session");
  app.add_option("--key-file", c.key_file, "back-channel session key (64 hex digits, mode 0600); default: a new one in --sdp-dir");
  app.add_flag("--insecure", c.insecure, "accept unauthenticated back-channel messages from anyone (stock tools)");
  int min_idr_ms = static_cast<int>(c.min_idr_interval.count());
  app.add_option("--min-idr-interval", min_idr_ms, "ms: at most one key frame per node this often")->check(CLI::Range(0, 60000));
  app.add_option("--retransmit-share", c.retransmit_share, "retransmission per node: at most this share of its own bit rate")
      ->check(CLI::Range(0.0, 10.0));
  app.add_flag("--fec", c.fec, "XOR parity (FlexFEC-style, docs/PROTOCOL.md) with every node's stream");
  app.add_option("--fec-columns", c.fec_columns, "FEC: packets per parity row (L)")->check(CLI::Range(1, 64));
  app.add_option("--fec-rows", c.fec_rows, "FEC: rows per block (D; 2 or more adds column parity)")->check(CLI::Range(1, 64));
  app.add_option("--fec-block-frames", c.fec_block_frames, "FEC: a block closes after this many frames")->check(CLI::Range(1, 60));
  return run_app(app, argc, argv, [&] {
    c.min_idr_interval = std::chrono::milliseconds(min_idr_ms);
    if (!c.insecure && c.key_file.empty() && c.sdp_dir.empty())
      throw CLI::ValidationError("--key-file", "the back channel needs a session key: give --key-file, or --sdp-dir "
                                               "(session.key is written there), or --insecure");
    e.intra_refresh = !idr_only;
    e.prefilter = !no_prefilter;
    if (no_prefilter && e.regions != "acuity") throw CLI::ValidationError("--no-prefilter", "needs --regions acuity");
    c.wait_timeout = std::chrono::milliseconds(wait_ms);
    if (e.best_qp > e.worst_qp) throw CLI::ValidationError("--best-qp", "must not exceed --worst-qp");
    if (e.refine && e.mode != "foveated") throw CLI::ValidationError("--refine", "needs --mode foveated");
    if ((app.count("--refine-qp") || app.count("--refine-step")) && !e.refine)
      throw CLI::ValidationError("--refine-qp", "--refine-qp and --refine-step need --refine");
    // --volume alone means volume content.
    if (!content.volume.empty() && app.count("--content") == 0) content.kind = "volume";
    if (content.kind == "volume" && content.volume.empty())
      throw CLI::ValidationError("--volume", "volume content needs --volume FILE (or synthetic:<kind>[:<size>])");
    std::optional<client::MpiCommunicator> comm;
    std::unique_ptr<client::ServerGroup> group;
    if (mpi) {
      comm.emplace();
      group = client::mpi_server_group(*comm);
      log::set_prefix("server rank " + std::to_string(comm->rank()));
    } else {
      group = client::solo_server_group();
      log::set_prefix("server");
    }
    auto r = client::run_server(c, *group);
    if (!r) {
      // Empty: another rank failed and said why.
      if (!r.error().message.empty()) log::error(r.error().message);
      return kExitFailure;
    }
    return kExitOk;
  });
}
