// gazecast-wall: one display node per MPI rank (mpirun -np N gazecast-wall ...). Rank k shows
// stream k; the tracking rank sends the foveal regions. All ranks swap in lockstep.
#include <filesystem>

#include "gazecast/client/mpi_barrier.hpp"
#include "gazecast/client/wall_node.hpp"
#include "gazecast/common/app.hpp"
#include "gazecast/common/log.hpp"

int main(int argc, char** argv) {
  using namespace gazecast;
  client::MpiEnvironment mpi(argc, argv);
  client::WallNodeConfig c;
  int node_width = 320, node_height = 240, columns = 0, deadline_ms = 40, reorder_ms = 5, idle_ms = 2000, start_ms = 15000, outage_ms = 250;
  int tracking_rank = 0;
  std::filesystem::path json_dir;
  CLI::App app{"gazecast-wall: a display node per MPI rank, synchronised swaps", "gazecast-wall"};
  add_log_level_option(app);
  app.add_option("--address", c.address, "server and node address (loopback in tests)");
  app.add_option("--base-port", c.base_port, "rank k listens on base-port + 2k")->check(CLI::Range(1024, 65000));
  app.add_option("--back-port", c.back_port, "the server's back-channel port")->check(CLI::Range(1024, 65535));
  app.add_option("--frames", c.frames, "frames the server sends (0: run until idle)")->check(CLI::NonNegativeNumber);
  app.add_option("--fps", c.fps, "display rate")->check(CLI::Range(1, 240));
  app.add_option("--deadline-ms", deadline_ms, "drop a frame still incomplete after this")->check(CLI::Range(1, 10000));
  app.add_option("--reorder-ms", reorder_ms, "...or this long after a later frame completed (0: deadline only)")
      ->check(CLI::Range(0, 10000));
  app.add_option("--idle-timeout-ms", idle_ms, "done after this long without a datagram")->check(CLI::Range(10, 600000));
  app.add_option("--start-timeout-ms", start_ms, "give up if nothing arrives in this time")->check(CLI::Range(10, 600000));
  app.add_option("--nack-requests", c.nack_requests, "retransmission requests per missing packet (0: no NACK)")
      ->check(CLI::Range(0, 16));
  app.add_option("--outage-ms", outage_ms, "report a silence this long as a server outage")->check(CLI::Range(1, 600000));
  app.add_option("--max-lag", c.max_lag, "frames of backlog shown in order before skipping")->check(CLI::Range(0, 63));
  app.add_option("--loss", c.loss, "injected drop probability of incoming datagrams")->check(CLI::Range(0.0, 1.0));
  app.add_option("--loss-seed", c.loss_seed, "seed of the injected loss");
  app.add_option("--node-width", node_width, "pixels per node")->check(CLI::Range(16, 8192));
  app.add_option("--node-height", node_height, "pixels per node")->check(CLI::Range(16, 8192));
  app.add_option("--columns", columns, "nodes per wall row (default: all ranks in one row)")->check(CLI::Range(0, 64));
  app.add_option("--wall-width-m", c.wall_width_m, "physical wall width")->check(CLI::PositiveNumber);
  app.add_option("--wall-height-m", c.wall_height_m, "physical wall height")->check(CLI::PositiveNumber);
  app.add_option("--tracking-rank", tracking_rank, "the rank that tracks heads (-1: none)")->check(CLI::Range(-1, 4096));
  app.add_option("--users", c.users, "simulated users walking in front of the wall")->check(CLI::Range(0, 16));
  app.add_option("--heads", c.heads, "head tracking: walkers (always moving) | gaze_sim (the gaze module's wall users)")
      ->check(CLI::IsMember({"walkers", "gaze_sim"}));
  app.add_option("--heads-seed", c.heads_seed, "seed of the gaze_sim wall users");
  app.add_flag("--window", c.window, "show a GLFW window per rank (needs DISPLAY)");
  app.add_option("--dump-dir", c.dump_dir, "write shown frames as PNG here");
  app.add_option("--dump-every", c.dump_every, "every n-th shown frame")->check(CLI::NonNegativeNumber);
  app.add_option("--save-frames", c.save_dir,
                 "write each node's shown frames as DIR/node<k>_<frame>.png and, on rank 0, the stitched DIR/wall_<frame>.png");
  app.add_option("--save-every", c.save_every, "--save-frames: the first shown frame and those whose index is a multiple of N")
      ->check(CLI::Range(1, 1000000));
  app.add_flag("--export-qp", c.export_qp, "report the decoded per-macroblock QP of shown frames");
  app.add_option("--json-dir", json_dir, "write wall_rank<k>.json here");
  app.add_option("--key-file", c.key_file, "back-channel session key: the server's session.key (waited for, re-read when replaced)");
  app.add_flag("--insecure", c.insecure, "send plain, unauthenticated back-channel messages (a server run with --insecure)");
  return run_app(app, argc, argv, [&] {
    client::MpiCommunicator comm;
    log::set_prefix("rank " + std::to_string(comm.rank()));
    client::MpiSwapBarrier barrier(comm);
    c.node = comm.rank();
    const int cols = columns > 0 ? columns : comm.size();
    const int rows = (comm.size() + cols - 1) / cols;
    c.node_width = node_width;
    c.node_height = node_height;
    c.wall_width_px = cols * node_width;
    c.wall_height_px = rows * node_height;
    c.window_x = (c.node % cols) * node_width;
    c.window_y = (c.node / cols) * node_height;
    c.deadline = std::chrono::milliseconds(deadline_ms);
    c.reorder_window = std::chrono::milliseconds(reorder_ms);
    c.idle_timeout = std::chrono::milliseconds(idle_ms);
    c.start_timeout = std::chrono::milliseconds(start_ms);
    c.outage_after = std::chrono::milliseconds(outage_ms);
    c.tracking = tracking_rank == comm.rank();
    if (!json_dir.empty()) c.report = json_dir / ("wall_rank" + std::to_string(comm.rank()) + ".json");
    auto r = client::run_wall_node(c, barrier);
    if (!r) throw ErrorException(r.error());  // run_app: one "gazecast-wall: error: ..." line, exit 1
    const auto& swaps = (*r)["swaps"];
    log::info("shown ", swaps.size(), " frames; dropped ", (*r)["assembler"]["frames_dropped"].get<std::uint64_t>());
    return kExitOk;
  });
}
