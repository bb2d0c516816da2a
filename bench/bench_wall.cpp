// gazecast-bench wall: a server and an N-node wall on loopback, as real processes
// (gazecast-server, or mpirun -np K gazecast-server with --server-ranks K; mpirun -np N
// gazecast-wall). Content: synthetic, or a volume rendered by the server's ranks with the Vulkan
// raycaster (--content volume --volume FILE). Reports the share of frames shown on every node,
// the rate the server sustained, capture-to-display latency and the cost of every stage,
// throughput, swaps out of sync, the recovery time after injected loss bursts and, for rendered
// content, the stitched wall picture's PSNR against the same frame rendered once at full size;
// JSON plus a plot. --compare-mode M and --compare-server-ranks K run the same session again
// right after with that one change, and report both with their ratios.
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "benches.hpp"
#include "gazecast/client/process.hpp"
#include "gazecast/client/wall_content.hpp"
#include "gazecast/common/image_quality.hpp"
#include "gazecast/common/app.hpp"
#include "gazecast/common/files.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/log.hpp"
#include "gazecast/common/machine.hpp"
#include "gazecast/common/stats.hpp"

namespace gazecast::bench {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using client::ChildProcess;

struct WallBenchConfig {
  int nodes = 4;
  int frames = 600;
  double loss = 0;
  std::uint64_t loss_seed = 1;
  int node_width = 320;
  int node_height = 240;
  int fps = 60;
  int deadline_ms = 40;
  int nack_requests = 4;        // gazecast-wall --nack-requests (0: no retransmission)
  bool compare_no_nack = false;  // also run the same session without NACK, report both
  int users = 2;
  std::string heads = "gaze_sim";
  std::string mode = "foveated";
  // Content: synthetic (encoder's SyntheticScene) or volume (the server's ranks render it).
  std::string content = "synthetic";
  std::string volume;
  std::string tf = "default";
  std::string camera = "orbit";
  double zoom = 1;
  int server_ranks = 1;         // mpirun -np K gazecast-server (1: no mpirun)
  // The server's processes run at this nice value (-1: 10 with volume content, else 0). Here the
  // wall and the server share two cores, where in use they are separate machines: a rendering
  // rank that keeps both cores busy delays every hop of the wall's swap agreement by a
  // scheduler slice (measured: capture-to-swap p95 33-146 ms at nice 0, 19 ms at +10 on the
  // same code). A lower priority for the throughput work keeps the display's latency its own.
  int server_nice = -1;
  int psnr_frames = 4;          // volume: stitched wall frames compared with the single render
  std::string compare_mode;     // also run with this --mode; both in the report, with ratios
  int compare_server_ranks = 0; // also run with this many server ranks
  int base_port = 0;  // 0: derived from the process id
  std::string mpirun = "mpirun";
  std::string json_path = "wall.json";
  std::string plot_path;  // default: beside the JSON
  std::string work_dir;   // default: a fresh temporary folder
  bool window = false;
  // Links with delay (issue 17): with --rtt-ms or --burst, gazecast-relay sits between server
  // and wall and does the loss (random, or Gilbert-Elliott bursts of mean length `burst`), the
  // delay (all of the round trip on the way to the wall; the back channel goes direct, so a
  // NACK's answer comes one round trip after the NACK) and a jitter.
  double burst = 0;   // mean burst length in datagrams (0: random loss)
  int rtt_ms = 0;
  int jitter_ms = 1;
  bool fec = false;
  int fec_columns = 8, fec_rows = 1, fec_block_frames = 4;
  bool insecure = false;
};

std::string tail_of(const fs::path& p) {
  std::ifstream in(p);
  std::string s((std::istreambuf_iterator<char>(in)), {});
  return s.size() > 2000 ? s.substr(s.size() - 2000) : s;
}

int effective_server_nice(const WallBenchConfig& c) {
  if (c.server_nice >= 0) return c.server_nice;
  return c.content == "volume" ? 10 : 0;
}

Result<json> load_json(const fs::path& p) {
  auto text = read_text_file(p);
  if (!text) return text.error();
  try {
    return json::parse(*text);
  } catch (const std::exception& e) {
    return Error{p.string() + ": " + e.what()};
  }
}

// gnuplot when it is there; otherwise a plain scatter drawn by hand (common/image.hpp).
void plot(const fs::path& png, const fs::path& data, int nodes, const std::vector<std::vector<std::pair<double, double>>>& series) {
  const fs::path script = data.string() + ".gp";
  {
    std::ofstream g(script);
    g << "set terminal pngcairo size 1000,500\nset output '" << png.string() << "'\n"
      << "set title 'gazecast wall: capture-to-display latency per shown frame'\n"
      << "set xlabel 'frame'\nset ylabel 'ms'\nset grid\nset key outside right\n"
      << "plot ";
    for (int r = 0; r < nodes; ++r)
      g << (r ? ", " : "") << "'" << data.string() << "' using 1:" << (r + 2) << " with points pt 7 ps 0.4 title 'node " << r << "'";
    g << "\n";
  }
  auto gp = ChildProcess::start({"gnuplot", script.string()}, data.string() + ".gnuplot.log");
  if (gp) {
    auto rc = gp->wait(std::chrono::seconds(30));
    if (rc && *rc == 0 && fs::exists(png)) return;
  }
  log::warn("gnuplot failed; drawing a plain scatter instead");
  const int w = 1000, h = 500;
  ImageRGBA8 img(w, h);
  for (auto& p : img.pixels) p = 255;
  double xmax = 1, ymax = 1;
  for (const auto& s : series)
    for (auto [x, y] : s) {
      xmax = std::max(xmax, x);
      ymax = std::max(ymax, y);
    }
  for (std::size_t r = 0; r < series.size(); ++r) {
    std::uint8_t rgb[3];
    colormap_viridis(series.size() > 1 ? static_cast<double>(r) / (series.size() - 1) : 0.0, rgb);
    for (auto [x, y] : series[r]) {
      const int px = static_cast<int>(x / xmax * (w - 1)), py = h - 1 - static_cast<int>(y / ymax * (h - 1));
      if (px >= 0 && px < w && py >= 0 && py < h) img.set(px, py, rgb[0], rgb[1], rgb[2]);
    }
  }
  auto st = write_png(png, img);
  if (!st) log::warn(st.error().message);
}

double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) / 1e9;
}

// Where the two cores went during the session: every process of the server and of the wall
// (ranks, each wall rank's threads, mpirun) and this benchmark, in CPU seconds. Rank figures
// are the processes' own (taken at their report, start-up included); a launcher's is its own
// CPU from /proc while it was a zombie, and "all" its CPU with everything it reaped.
json cpu_breakdown(const json& srv, const std::vector<json>& wall_ranks, const ChildProcess& server, const ChildProcess& wall,
                   bool server_mpirun, double bench_s, double session_s, double frames) {
  auto own = [](const ChildProcess& p) { return p.cpu_times() ? json(p.cpu_times()->own_s) : json(nullptr); };
  auto all = [](const ChildProcess& p) {
    return p.cpu_times() ? json(p.cpu_times()->own_s + p.cpu_times()->children_s) : json(nullptr);
  };
  json server_ranks = json::array();
  double server_sum = 0;
  for (const auto& r : srv["ranks"]) {
    server_ranks.push_back(r["cpu_seconds"]);
    server_sum += r["cpu_seconds"].get<double>();
  }
  json wall_per_rank = json::array();
  double wall_sum = 0;
  std::map<std::string, double> threads;
  for (const auto& j : wall_ranks) {
    if (!j.contains("cpu")) continue;
    const json& c = j["cpu"];
    wall_per_rank.push_back(c["process"]["cpu_s"]);
    wall_sum += c["process"]["cpu_s"].get<double>();
    for (const char* t : {"receiver", "decoder", "swapper"}) threads[t] += c[t]["cpu_s"].get<double>();
    threads["other"] += c["other_threads_cpu_s"].get<double>();
    threads["receiver_wakeups"] += c["receiver"]["voluntary_switches"].get<double>();
    threads["swapper_wakeups"] += c["swapper"]["voluntary_switches"].get<double>();
    threads["wall_process_wakeups"] += c["process"]["voluntary_switches"].get<double>();
  }
  json out = {{"session_s", session_s},
              {"server_ranks", server_ranks},
              {"server_ranks_sum", server_sum},
              {"server_launcher", server_mpirun ? own(server) : json(nullptr)},
              {"server_all", all(server)},
              {"wall_ranks", wall_per_rank},
              {"wall_ranks_sum", wall_sum},
              {"wall_threads_sum", {{"receiver", threads["receiver"]}, {"decoder", threads["decoder"]},
                                    {"swapper", threads["swapper"]}, {"other", threads["other"]}}},
              {"wall_wakeups", {{"receiver", threads["receiver_wakeups"]}, {"swapper", threads["swapper_wakeups"]},
                                {"process", threads["wall_process_wakeups"]}}},
              {"wall_launcher", own(wall)},
              {"wall_all", all(wall)},
              {"bench", bench_s}};
  const json sa = out["server_all"], wa = out["wall_all"];
  if (sa.is_number() && wa.is_number() && session_s > 0) {
    const double total = sa.get<double>() + wa.get<double>() + bench_s;
    out["total"] = total;
    // Cores busy on average over the session (of 2 here), and the share that was not the
    // server's ranks: what K ranks could not have.
    out["cores_busy"] = total / session_s;
    out["cores_not_server_ranks"] = (total - server_sum) / session_s;
  }
  if (frames > 0) out["server_ranks_ms_per_frame"] = server_sum / frames * 1000;
  // While the server streamed (its frame loop; each wall rank from its first datagram to the
  // last frame): the cores each side used. The start-up (Vulkan, volume upload, shader
  // compilation) is in the totals above but not in the frame rate.
  double loop_cpu = 0, loop_s = 0;
  for (const auto& r : srv["ranks"])
    if (r.contains("cpu_seconds_frame_loop")) {
      loop_cpu += r["cpu_seconds_frame_loop"].get<double>();
      loop_s = std::max(loop_s, r["seconds"].get<double>());
    }
  double wall_stream_cpu = 0, wall_stream_cores = 0;
  bool wall_stream = true;
  for (const auto& j : wall_ranks) {
    if (!j.contains("stream_cpu") || !j["stream_cpu"].is_object()) {
      wall_stream = false;
      continue;
    }
    wall_stream_cpu += j["stream_cpu"]["cpu_s"].get<double>();
    const double s = j["stream_cpu"]["seconds"].get<double>();
    if (s > 0) wall_stream_cores += j["stream_cpu"]["cpu_s"].get<double>() / s;
  }
  out["frame_loop"] = {{"seconds", loop_s},
                       {"server_ranks_cpu_s", loop_cpu},
                       {"server_ranks_cores", loop_s > 0 ? json(loop_cpu / loop_s) : json(nullptr)},
                       {"server_ranks_ms_per_frame", frames > 0 ? json(loop_cpu / frames * 1000) : json(nullptr)},
                       {"wall_ranks_cpu_s", wall_stream ? json(wall_stream_cpu) : json(nullptr)},
                       {"wall_ranks_cores", wall_stream ? json(wall_stream_cores) : json(nullptr)}};
  return out;
}

double load1() {
  std::ifstream in("/proc/loadavg");
  double l = -1;
  in >> l;
  return l;
}

json p50_p95_max(const std::vector<double>& v) {
  if (v.empty()) return nullptr;
  const Distribution d = summarize(v);
  return {{"p50", d.median}, {"p95", d.p95}, {"max", d.max}};
}

// Frames the wall saved (frame index -> stitched picture file), compared with the same frames
// rendered once at the full wall size by an in-process renderer: luma PSNR pooled over them.
json wall_psnr(const WallBenchConfig& c, const fs::path& save_dir) {
  std::map<std::int64_t, fs::path> saved;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(save_dir, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("wall_", 0) == 0 && e.path().extension() == ".png") saved[std::stoll(n.substr(5))] = e.path();
  }
  if (saved.empty()) return {{"db", nullptr}, {"frames", json::array()}};
  client::ContentConfig cc;
  cc.kind = "volume";
  cc.volume = c.volume;
  cc.transfer_function = c.tf;
  cc.camera = c.camera;
  cc.zoom = c.zoom;
  cc.fps = c.fps;
  auto ref = client::ReferenceRenderer::create(cc, c.nodes * c.node_width, c.node_height);
  if (!ref) throw ErrorException(ref.error().wrap("reference render"));
  // An even sample over the saved frames.
  std::vector<std::int64_t> frames;
  for (const auto& [f, p] : saved) frames.push_back(f);
  std::vector<std::int64_t> pick;
  const int n = std::min<int>(c.psnr_frames, static_cast<int>(frames.size()));
  for (int i = 0; i < n; ++i) pick.push_back(frames[static_cast<std::size_t>(i * static_cast<int>(frames.size()) / n)]);
  quality::QualitySum pooled;
  json per = json::array();
  for (std::int64_t f : pick) {
    auto wall = read_png(saved[f]);
    if (!wall) throw ErrorException(wall.error());
    auto single = ref->render(f);
    if (!single) throw ErrorException(single.error());
    auto q = quality::measure(*wall, *single);
    if (!q) throw ErrorException(q.error());
    pooled.add(*q);
    per.push_back({{"frame", f}, {"psnr_db", q->psnr_db()}});
  }
  return {{"db", pooled.psnr_db()}, {"frames", per}};
}

// One session: server + wall, then the report. nullopt when a process failed (logged).
std::optional<json> run_session(const WallBenchConfig& c) {
  const double load_before = load1();
  const bool volume = c.content == "volume";
  const fs::path bin = client::executable_dir();
  fs::path work = c.work_dir.empty() ? fs::temp_directory_path() / ("gazecast-bench-wall-" + std::to_string(getpid()))
                                     : fs::path(c.work_dir);
  std::error_code ec;
  fs::remove_all(work / "run", ec);
  fs::create_directories(work / "run");
  const fs::path run_dir = work / "run";
  // Below Linux's ephemeral range (32768-60999), where automatic ports of other sockets live.
  const int back = c.base_port ? c.base_port : 20000 + static_cast<int>((getpid() * 16) % 12000);
  const int base = back + 4;  // where the server sends
  const bool relayed = c.rtt_ms > 0 || c.burst > 0;
  const int wall_base = relayed ? base + 2 * c.nodes + 2 : base;  // where the wall listens

  std::vector<std::string> wall = client::mpirun_prefix(c.mpirun, c.nodes);
  for (const std::string& a :
       {(bin / "gazecast-wall").string(), std::string("--base-port"), std::to_string(wall_base), std::string("--back-port"),
        std::to_string(back), std::string("--frames"), std::to_string(c.frames), std::string("--fps"), std::to_string(c.fps),
        std::string("--deadline-ms"), std::to_string(c.deadline_ms), std::string("--nack-requests"), std::to_string(c.nack_requests), std::string("--node-width"), std::to_string(c.node_width),
        std::string("--node-height"), std::to_string(c.node_height), std::string("--users"), std::to_string(c.users), std::string("--heads"), c.heads,
        std::string("--loss"), std::to_string(relayed ? 0.0 : c.loss), std::string("--loss-seed"), std::to_string(c.loss_seed),
        std::string("--json-dir"), run_dir.string()})
    wall.push_back(a);
  if (c.window) wall.push_back("--window");
  if (volume) {
    // The server may sustain far fewer frames per second than --fps on a CPU: a silence of a few
    // of its frames is not an outage. Every stitched frame is saved for the PSNR sample.
    for (const std::string& a : {std::string("--outage-ms"), std::string("3000"), std::string("--idle-timeout-ms"),
                                 std::string("6000"), std::string("--save-frames"), (run_dir / "save").string(),
                                 std::string("--save-every"), std::to_string(std::max(1, c.frames / std::max(1, c.psnr_frames)))})
      wall.push_back(a);
  }
  std::vector<std::string> server;
  if (c.server_ranks > 1) {
    server = client::mpirun_prefix(c.mpirun, c.server_ranks);
    // Not pinned to a core each: on a shared machine a rank pinned to the busier core cannot
    // move away (measured: the rank on core 1 rendered 4x slower than one unpinned process).
    server.insert(server.end(), {"--bind-to", "none"});
    if (std::getenv("LP_NUM_THREADS")) server.insert(server.end(), {"-x", "LP_NUM_THREADS"});
  }
  if (const int nice = effective_server_nice(c); nice > 0) server.insert(server.end(), {"nice", "-n", std::to_string(nice)});
  for (const std::string& a :
       {(bin / "gazecast-server").string(), std::string("--nodes"), std::to_string(c.nodes), std::string("--frames"),
        std::to_string(c.frames), std::string("--fps"), std::to_string(c.fps), std::string("--node-width"),
        std::to_string(c.node_width), std::string("--node-height"), std::to_string(c.node_height), std::string("--mode"),
        c.mode, std::string("--base-port"), std::to_string(base), std::string("--back-port"), std::to_string(back),
        std::string("--wait-nodes"), std::to_string(c.nodes), std::string("--sdp-dir"), run_dir.string(),
        std::string("--report"), (run_dir / "server.json").string(), std::string("--content"), c.content})
    server.push_back(a);
  if (volume)
    for (const std::string& a : {std::string("--volume"), c.volume, std::string("--tf"), c.tf, std::string("--camera"), c.camera,
                                 std::string("--zoom"), std::to_string(c.zoom)})
      server.push_back(a);
  if (c.insecure) wall.push_back("--insecure");
  else for (const std::string& a : {std::string("--key-file"), (run_dir / "session.key").string()}) wall.push_back(a);
  std::vector<std::string> server_cmd = server;
  if (c.insecure) server_cmd.push_back("--insecure");
  if (c.fec)
    for (const std::string& a : {std::string("--fec"), std::string("--fec-columns"), std::to_string(c.fec_columns),
                                 std::string("--fec-rows"), std::to_string(c.fec_rows), std::string("--fec-block-frames"),
                                 std::to_string(c.fec_block_frames)})
      server_cmd.push_back(a);
  std::optional<ChildProcess> relay;
  if (relayed) {
    std::vector<std::string> r = {(bin / "gazecast-relay").string(), "--nodes", std::to_string(c.nodes), "--listen-base",
                                  std::to_string(base), "--forward-base", std::to_string(wall_base), "--delay-us",
                                  std::to_string(c.rtt_ms * 1000), "--jitter-us", std::to_string(c.jitter_ms * 1000),
                                  "--seed", std::to_string(c.loss_seed), "--idle-exit-ms", "3000", "--json",
                                  (run_dir / "relay.json").string()};
    if (c.burst > 0) {
      // Gilbert-Elliott with every datagram of a burst lost: the loss rate is the share of time
      // in the burst state, enter / (enter + leave), and the mean burst is 1 / leave.
      const double leave = 1.0 / c.burst;
      const double enter = c.loss < 1 ? c.loss * leave / (1 - c.loss) : 1.0;
      for (const std::string& a : {std::string("--burst-enter"), std::to_string(enter), std::string("--burst-leave"), std::to_string(leave)})
        r.push_back(a);
    } else {
      for (const std::string& a : {std::string("--drop"), std::to_string(c.loss)}) r.push_back(a);
    }
    auto rp = ChildProcess::start(r, run_dir / "relay.log");
    if (!rp) throw ErrorException(rp.error());
    relay.emplace(std::move(rp.value()));
  }
  log::info("wall benchmark: ", c.nodes, " nodes of ", c.node_width, "x", c.node_height, ", ", c.frames, " frames at ",
            c.fps, " fps, ", c.content, " content, ", c.server_ranks, " server rank(s), mode ", c.mode, ", loss ", c.loss,
            "; logs in ", run_dir.string());
  const double bench_cpu0 = process_cpu_s();
  const auto session_t0 = std::chrono::steady_clock::now();
  auto w = ChildProcess::start(wall, run_dir / "wall.log");
  if (!w) throw ErrorException(w.error());
  auto s = ChildProcess::start(server_cmd, run_dir / "server.log");
  if (!s) throw ErrorException(s.error());
  // Rendered content may run far below --fps: allow up to 3 s per frame on a CPU device.
  const auto budget = std::chrono::milliseconds(30000 + static_cast<std::int64_t>(c.frames) * (volume ? 3000 : 3000 / c.fps));
  auto src = s->wait(budget);
  auto wrc = w->wait(std::chrono::seconds(30));
  std::optional<int> rrc = 0;
  if (relay) rrc = relay->wait(std::chrono::seconds(30));
  const double session_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - session_t0).count();
  const double bench_cpu_s = process_cpu_s() - bench_cpu0;
  if (src != 0 || wrc != 0 || rrc != 0) {
    log::error("server exit ", src ? std::to_string(*src) : "timeout", ", wall exit ", wrc ? std::to_string(*wrc) : "timeout");
    log::error("server log:\n", tail_of(run_dir / "server.log"), "\nwall log:\n", tail_of(run_dir / "wall.log"));
    return std::nullopt;
  }
  json srv = load_json(run_dir / "server.json").value();
  json relay_report = relay ? load_json(run_dir / "relay.json").value() : json(nullptr);
  std::vector<json> ranks;
  for (int r = 0; r < c.nodes; ++r) ranks.push_back(load_json(run_dir / ("wall_rank" + std::to_string(r) + ".json")).value());

  const double frames_sent = srv["frames_sent"].get<double>();
  std::vector<double> total, encode_send, reassembly, decode, swap_wait, server_encode, skew, decode_only;
  double shown_min = 1e300;
  std::uint64_t dropped = 0, skipped = 0, requests = 0, injected = 0, nacked = 0, nack_recovered = 0, probes = 0;
  std::uint64_t fec_recovered = 0, parity_received = 0, fec_useful = 0;
  double recovery = 0;
  int bursts = 0, unrecovered = 0;
  std::vector<std::vector<std::pair<double, double>>> series(static_cast<std::size_t>(c.nodes));
  for (int r = 0; r < c.nodes; ++r) {
    const json& j = ranks[static_cast<std::size_t>(r)];
    const auto& swaps = j["swaps"];
    shown_min = std::min(shown_min, static_cast<double>(swaps.size()));
    for (const auto& x : swaps) {
      const double cap = x[2].get<double>(), first = x[3].get<double>(), done = x[4].get<double>(),
                   dec = x[5].get<double>(), disp = x[6].get<double>();
      total.push_back((disp - cap) / 1000);
      encode_send.push_back((first - cap) / 1000);
      reassembly.push_back((done - first) / 1000);
      decode.push_back((dec - done) / 1000);
      swap_wait.push_back((disp - dec) / 1000);
      if (x.size() > 7) decode_only.push_back(x[7].get<double>() / 1000);
      series[static_cast<std::size_t>(r)].emplace_back(x[0].get<double>(), (disp - cap) / 1000);
    }
    dropped += j["assembler"]["frames_dropped"].get<std::uint64_t>();
    skipped += j["decoder"]["skipped_until_idr"].get<std::uint64_t>();
    requests += j["keyframe_requests_sent"].get<std::uint64_t>();
    injected += j["injected_loss"]["datagrams_dropped"].get<std::uint64_t>();
    nacked += j["assembler"]["nacked_packets"].get<std::uint64_t>();
    nack_recovered += j["assembler"]["nack_recovered"].get<std::uint64_t>();
    probes += j["assembler"]["nack_probes"].get<std::uint64_t>();
    if (j.contains("fec")) {
      fec_recovered += j["fec"]["recovered"].get<std::uint64_t>();
      parity_received += j["fec"]["parity_received"].get<std::uint64_t>();
      fec_useful += j["fec"]["useful"].get<std::uint64_t>();
    }
    // Recovery: from the end of a loss burst to the first shown frame received after it.
    for (const auto& b : j["injected_loss"]["bursts_us"]) {
      const double end = b[1].get<double>();
      ++bursts;
      bool found = false;
      for (const auto& x : swaps) {
        if (x[3].get<double>() >= end) {
          recovery = std::max(recovery, (x[6].get<double>() - end) / 1e6);
          found = true;
          break;
        }
      }
      if (!found) ++unrecovered;
    }
  }
  // Swaps out of sync: the k-th swap of some rank showed another frame (or RTP timestamp) than
  // rank 0's k-th swap, or a rank swapped a different number of times.
  int out_of_sync = 0;
  const auto& ref = ranks[0]["swaps"];
  std::size_t max_swaps = 0;
  for (const auto& j : ranks) max_swaps = std::max(max_swaps, j["swaps"].size());
  for (std::size_t i = 0; i < max_swaps; ++i) {
    bool bad = false;
    double lo = 1e300, hi = -1e300;
    for (const auto& j : ranks) {
      const auto& sw = j["swaps"];
      if (i >= sw.size() || i >= ref.size() || sw[i][0] != ref[i][0] || sw[i][1] != ref[i][1]) {
        bad = true;
        continue;
      }
      lo = std::min(lo, sw[i][6].get<double>());
      hi = std::max(hi, sw[i][6].get<double>());
    }
    if (bad) ++out_of_sync;
    else skew.push_back((hi - lo) / 1000);
  }
  std::vector<double> server_render;
  for (const auto& f : srv["frames"]) {
    if (f.contains("render_ms")) server_render.push_back(f["render_ms"].get<double>());
    for (const auto& n : f["nodes"]) server_encode.push_back(n["encode_ms"].get<double>());
  }

  const Distribution lat = summarize(total);
  json out;
  out["nodes"] = c.nodes;
  out["frames"] = frames_sent;
  out["frames_shown_fraction"] = frames_sent > 0 ? shown_min / frames_sent : 0.0;
  out["latency_ms"] = {{"p50", lat.median}, {"p95", lat.p95}, {"max", lat.max}};
  out["avg_mbps"] = srv["avg_mbps"];
  out["out_of_sync_swaps"] = out_of_sync;
  out["recovery_s"] = recovery;
  out["loss"] = c.loss;
  out["burst"] = c.burst;
  out["rtt_ms"] = c.rtt_ms;
  out["jitter_ms"] = relayed ? c.jitter_ms : 0;
  out["fec"] = c.fec;
  // Extra bits / media bits: parity bytes over the media RTP bytes the server sent.
  out["fec_overhead"] = srv.contains("fec") ? srv["fec"]["overhead"] : json(0.0);
  out["fec_counts"] = {{"parity_sent", srv.contains("fec") ? srv["fec"]["parity_packets"] : json(0)},
                       {"parity_received", parity_received}, {"recovered", fec_recovered},
                       {"recovered_before_the_original", fec_useful}};
  if (srv.contains("back_channel")) {
    const json& b = srv["back_channel"];
    out["back_channel"] = {{"accepted", b["accepted"]}, {"forged", b["forged"]}, {"replayed", b["replayed"]},
                           {"refused_budget", b["refused_budget"]}, {"wrong_source", b["wrong_source"]},
                           {"regions_rejected", b["regions_rejected"]}, {"authenticated", b["authenticated"]}};
  }
  if (relay) out["relay"] = relay_report["counters"];
  out["content"] = c.content;
  out["server_ranks"] = c.server_ranks;
  out["server_fps"] = srv["server_fps"];
  out["stages_ms"] = {{"render", srv["stages_ms"]["render"]},
                      {"readback", srv["stages_ms"]["readback"]},
                      {"convert", srv["stages_ms"]["convert"]},
                      {"encode", srv["stages_ms"]["encode"]},
                      {"send", srv["stages_ms"]["send"]},
                      // Complete to decoded (the decode queue and the decoder), as before.
                      {"decode", to_json(summarize(decode))},
                      {"decoder_call", p50_p95_max(decode_only)},
                      {"swap_wait", to_json(summarize(swap_wait))},
                      {"server_render_before_capture", to_json(summarize(server_render))},
                      {"capture_to_first_packet", to_json(summarize(encode_send))},
                      {"server_encode_per_node", to_json(summarize(server_encode))},
                      {"reassembly", to_json(summarize(reassembly))},
                      {"decoded_to_display", to_json(summarize(swap_wait))},
                      {"capture_to_display", to_json(lat)}};
  out["swap_skew_ms"] = to_json(summarize(skew));
  out["server_stages_per_rank"] = json::array();
  for (const auto& r : srv["ranks"])
    out["server_stages_per_rank"].push_back({{"rank", r["rank"]}, {"nodes", r["nodes"]}, {"cpu_seconds", r["cpu_seconds"]},
                                              {"cpu_seconds_frame_loop", r.value("cpu_seconds_frame_loop", json(nullptr))},
                                              {"context_switches", r.value("context_switches", json(nullptr))},
                                              {"stages_ms", r["stages_ms"]}});
  out["server_cpu_seconds"] = srv["cpu_seconds"];
  out["cpu_s"] = cpu_breakdown(srv, ranks, *s, *w, c.server_ranks > 1, bench_cpu_s, session_s, frames_sent);
  if (volume) {
    const json q = wall_psnr(c, run_dir / "save");
    out["wall_psnr_db"] = q["db"];
    out["wall_psnr_frames"] = q["frames"];
  } else {
    out["wall_psnr_db"] = nullptr;
  }
  out["server_content"] = srv["content"];
  out["counts"] = {{"frames_dropped_by_reassembly", dropped}, {"frames_skipped_until_idr", skipped},
                   {"keyframe_requests", requests}, {"server_idr_frames", srv["idr_frames"]},
                   {"injected_datagram_drops", injected}, {"loss_bursts", bursts},
                   {"bursts_without_a_later_frame", unrecovered}, {"packets_nacked", nacked},
                   {"nacked_packets_recovered", nack_recovered}, {"server_retransmitted", srv["retransmission"]["retransmitted"]},
                   {"nack_probes", probes}, {"server_not_in_history", srv["retransmission"]["not_in_history"]}};
  out["config"] = {{"nodes", c.nodes}, {"frames", c.frames}, {"fps", c.fps}, {"node_width", c.node_width},
                   {"node_height", c.node_height}, {"deadline_ms", c.deadline_ms}, {"nack_requests", c.nack_requests}, {"users", c.users}, {"heads", c.heads},
                   {"mode", c.mode}, {"loss", c.loss}, {"loss_seed", c.loss_seed}, {"window", c.window},
                   {"content", c.content}, {"volume", c.volume}, {"tf", c.tf}, {"camera", c.camera}, {"zoom", c.zoom},
                   {"server_ranks", c.server_ranks}, {"server_nice", effective_server_nice(c)}, {"lp_num_threads", std::getenv("LP_NUM_THREADS") ? std::getenv("LP_NUM_THREADS") : ""},
                   {"burst", c.burst}, {"rtt_ms", c.rtt_ms}, {"jitter_ms", c.jitter_ms}, {"fec", c.fec}, {"fec_columns", c.fec_columns},
                   {"fec_rows", c.fec_rows}, {"fec_block_frames", c.fec_block_frames}, {"insecure", c.insecure},
                   {"server", srv["config"]}};
  out["machine"] = to_json(describe_machine());
  // The machine is shared: say how busy it was (1-minute load average before and after).
  out["machine"]["loadavg_before"] = load_before;
  out["machine"]["loadavg_after"] = load1();
  out["definitions"] = {
      {"frames_shown_fraction", "frames swapped on every node / frames the server sent (lockstep: all nodes show the same set)"},
      {"server_fps", "frames the server completed (rendered, encoded and sent on every rank) per second of its frame loop"},
      {"stages_ms", "render (raycast: GPU timestamps, else host time), readback (rest of the render call: copy out, fence), convert (RGBA -> YUV 4:2:0, part of encode), encode (colour conversion + x264, all of a rank's nodes), send (packetise, pace, send) per rank and frame from the server; decode (complete to decoded: decode queue and decoder; decoder_call: the decoder alone) and swap_wait (decoded to display: peers, agreement, barrier; = decoded_to_display) per node and shown frame from the wall"},
      {"server_cpu_seconds", "CPU time (user + system, all threads) of every server rank together over the session, start-up included"},
      {"cpu_s", "CPU seconds per process over the session (from the processes starting to their exit): server_ranks and wall_ranks each rank's own (its report's getrusage / CPU clock, start-up included), wall_threads_sum the wall ranks' receive, decode and swap threads and the rest (MPI's threads), wall_wakeups their voluntary context switches (sleeps), *_launcher mpirun's own CPU (/proc, null without mpirun), *_all a launcher with everything it reaped, bench this process; cores_busy = total / session_s; frame_loop: the same while the server streamed (server ranks over their frame loop, wall ranks from their first datagram to the last frame), as CPU seconds and cores"},
      {"wall_psnr_db", "luma PSNR (common/image_quality.hpp), pooled over a sample of frames, of rank 0's stitched wall picture (gazecast-wall --save-frames) against the same frame rendered once at the full wall size with the plain camera by an in-process renderer"},
      {"latency_ms", "server capture stamp (rendered frame ready, before encoding) to the node's swap, steady clock shared by all processes, over every node and shown frame"},
      {"avg_mbps", "RTP bytes (headers included) the server sent per second of the session"},
      {"out_of_sync_swaps", "swap indices at which some node showed another frame or RTP timestamp than node 0"},
      {"recovery_s", "longest time from the end of an injected loss burst to the swap of the first frame whose first packet arrived after it"},
      {"rtt_ms", "round trip added by gazecast-relay (all of it on the way to the wall, plus jitter_ms uniform); 0: no relay"},
      {"fec_overhead", "FEC parity bytes / media RTP bytes the server sent"},
      {"back_channel", "the server's back-channel gate: accepted (obeyed before budgets), forged (bad tag), replayed, refused_budget (retransmissions and key frames the budgets refused)"}};

  if (c.work_dir.empty()) fs::remove_all(work, ec);
  out["latency_series"] = std::move(series);  // taken out again by the caller (for the plot)
  return out;
}

int run(const WallBenchConfig& c) {
  auto main_run = run_session(c);
  if (!main_run) return kExitFailure;
  json out = std::move(*main_run);
  // One change, right after, on the same machine: the ratios compare two sides of one run.
  auto compare = [&](const char* key, WallBenchConfig other) -> bool {
    if (!c.work_dir.empty()) other.work_dir = (fs::path(c.work_dir) / key).string();
    auto r = run_session(other);
    if (!r) return false;
    r->erase("latency_series");
    r->erase("machine");
    auto ratio = [](const json& a, const json& b) -> json {
      if (!a.is_number() || !b.is_number() || b.get<double>() == 0) return nullptr;
      return a.get<double>() / b.get<double>();
    };
    (*r)["ratios_this_over_main"] = {{"server_fps", ratio((*r)["server_fps"], out["server_fps"])},
                                     {"avg_mbps", ratio((*r)["avg_mbps"], out["avg_mbps"])},
                                     {"latency_p50", ratio((*r)["latency_ms"]["p50"], out["latency_ms"]["p50"])},
                                     {"latency_p95", ratio((*r)["latency_ms"]["p95"], out["latency_ms"]["p95"])}};
    out[key] = std::move(*r);
    return true;
  };
  if (!c.compare_mode.empty()) {
    WallBenchConfig other = c;
    other.mode = c.compare_mode;
    if (!compare("compare_mode", other)) return kExitFailure;
  }
  if (c.compare_server_ranks > 0) {
    WallBenchConfig other = c;
    other.server_ranks = c.compare_server_ranks;
    if (!compare("compare_server_ranks", other)) return kExitFailure;
  }
  if (c.compare_no_nack) {
    // The same session without retransmission, right after, on the same machine.
    WallBenchConfig off = c;
    off.nack_requests = 0;
    if (!c.work_dir.empty()) off.work_dir = (fs::path(c.work_dir) / "without_nack").string();
    auto other = run_session(off);
    if (!other) return kExitFailure;
    other->erase("latency_series");
    other->erase("machine");
    out["without_nack"] = std::move(*other);
  }
  const auto series = out["latency_series"].get<std::vector<std::vector<std::pair<double, double>>>>();
  out.erase("latency_series");
  const fs::path json_path(c.json_path);
  const fs::path png = c.plot_path.empty() ? fs::path(json_path).replace_extension(".png") : fs::path(c.plot_path);
  const fs::path data = fs::path(json_path.string() + ".latency.dat");
  {
    // Frames shown on every node, one column per node.
    std::map<std::int64_t, std::vector<double>> by_frame;
    for (const auto& s : series)
      for (auto [frame, ms] : s) by_frame[static_cast<std::int64_t>(frame)].push_back(ms);
    std::ofstream d(data);
    for (const auto& [frame, v] : by_frame) {
      if (static_cast<int>(v.size()) != c.nodes) continue;
      d << frame;
      for (double x : v) d << ' ' << x;
      d << '\n';
    }
  }
  if (json_path.has_parent_path()) fs::create_directories(json_path.parent_path());
  plot(png, data, c.nodes, series);
  std::error_code ec;
  fs::remove(data, ec);
  fs::remove(data.string() + ".gp", ec);
  fs::remove(data.string() + ".gnuplot.log", ec);
  out["plot"] = png.string();
  auto st = write_json_atomic(json_path, out);
  if (!st) throw ErrorException(st.error());
  auto line = [&](const char* what, const json& r) {
    std::printf("%snodes %d, frames %.0f: shown %.4f, latency p50 %.2f / p95 %.2f / max %.2f ms, %.2f Mb/s, out of sync %d, recovery %.3f s, rtt %d ms, fec overhead %.3f\n",
                what, c.nodes, r["frames"].get<double>(), r["frames_shown_fraction"].get<double>(),
                r["latency_ms"]["p50"].get<double>(), r["latency_ms"]["p95"].get<double>(), r["latency_ms"]["max"].get<double>(),
                r["avg_mbps"].get<double>(), r["out_of_sync_swaps"].get<int>(), r["recovery_s"].get<double>(),
                r["rtt_ms"].get<int>(), r["fec_overhead"].get<double>());
  };
  line(c.compare_no_nack ? "with NACK:    " : "", out);
  if (c.compare_no_nack) line("without NACK: ", out["without_nack"]);
  auto rendered = [&](const char* what, const json& r) {
    std::printf("%s%s content, %d server rank(s), mode %s: server %.3f frames/s, wall PSNR %s dB\n", what,
                r["content"].get<std::string>().c_str(), r["server_ranks"].get<int>(),
                r["config"]["mode"].get<std::string>().c_str(), r["server_fps"].get<double>(),
                r["wall_psnr_db"].is_number() ? std::to_string(r["wall_psnr_db"].get<double>()).c_str() : "-");
  };
  rendered("", out);
  if (out.contains("compare_mode")) rendered("compare: ", out["compare_mode"]);
  if (out.contains("compare_server_ranks")) rendered("compare: ", out["compare_server_ranks"]);
  return kExitOk;
}

}  // namespace

Body add_wall(CLI::App& app) {
  auto cfg = std::make_shared<WallBenchConfig>();
  auto* cmd = app.add_subcommand("wall", "server + N-node MPI wall on loopback: frames shown, latency, sync, recovery");
  cmd->add_option("--nodes", cfg->nodes, "display nodes (MPI ranks)")->check(CLI::Range(1, 64));
  cmd->add_option("--frames", cfg->frames, "frames the server sends")->check(CLI::Range(1, 1000000));
  cmd->add_option("--json", cfg->json_path, "report");
  cmd->add_option("--loss", cfg->loss, "drop probability of datagrams on the way to the nodes")->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--loss-seed", cfg->loss_seed, "seed of the injected loss");
  cmd->add_option("--node-width", cfg->node_width, "pixels per node")->check(CLI::Range(16, 8192));
  cmd->add_option("--node-height", cfg->node_height, "pixels per node")->check(CLI::Range(16, 8192));
  cmd->add_option("--fps", cfg->fps, "frame rate")->check(CLI::Range(1, 240));
  cmd->add_option("--deadline-ms", cfg->deadline_ms, "reassembly deadline")->check(CLI::Range(1, 10000));
  cmd->add_option("--nack-requests", cfg->nack_requests, "retransmission requests per missing packet (0: no NACK)")
      ->check(CLI::Range(0, 16));
  cmd->add_flag("--compare-no-nack", cfg->compare_no_nack, "also run the same session without NACK right after; both in the report");
  cmd->add_option("--users", cfg->users, "simulated users")->check(CLI::Range(0, 16));
  cmd->add_option("--heads", cfg->heads, "walkers | gaze_sim (gazecast-wall --heads)")->check(CLI::IsMember({"walkers", "gaze_sim"}));
  cmd->add_option("--mode", cfg->mode, "server QP policy (gazecast-server --mode)")
      ->check(CLI::IsMember({"foveated", "fixed", "low", "medium", "high", "budgeted"}));
  cmd->add_option("--content", cfg->content, "synthetic | volume (the server's ranks render --volume)")
      ->check(CLI::IsMember({"synthetic", "volume"}));
  cmd->add_option("--volume", cfg->volume, "volume content: a volume file or synthetic:<kind>[:<size>]");
  cmd->add_option("--tf", cfg->tf, "volume content: transfer function preset or file");
  cmd->add_option("--camera", cfg->camera, "volume content: orbit or a camera path file");
  cmd->add_option("--zoom", cfg->zoom, "volume content: orbit distance = whole-volume framing / zoom")->check(CLI::PositiveNumber);
  cmd->add_option("--server-ranks", cfg->server_ranks, "server MPI ranks (mpirun -np K gazecast-server; 1: no mpirun)")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--psnr-frames", cfg->psnr_frames, "volume content: stitched wall frames compared with the single render")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--compare-mode", cfg->compare_mode, "also run the same session with this --mode; both reported, with ratios")
      ->check(CLI::IsMember({"foveated", "fixed", "low", "medium", "high", "budgeted"}));
  cmd->add_option("--compare-server-ranks", cfg->compare_server_ranks, "also run the same session with this many server ranks")
      ->check(CLI::Range(1, 64));
  cmd->add_option("--base-port", cfg->base_port, "back-channel port; nodes from +4 (0: from the pid)")->check(CLI::Range(0, 60000));
  cmd->add_option("--mpirun", cfg->mpirun, "mpirun to use");
  cmd->add_option("--plot", cfg->plot_path, "PNG plot (default: beside the JSON)");
  cmd->add_option("--work-dir", cfg->work_dir, "keep the processes' logs and JSON here");
  cmd->add_flag("--window", cfg->window, "GLFW windows (needs DISPLAY)");
  cmd->add_option("--burst", cfg->burst, "loss in bursts of this mean length (datagrams), through gazecast-relay")
      ->check(CLI::Range(1.0, 1000.0));
  cmd->add_option("--rtt-ms", cfg->rtt_ms, "round trip added by gazecast-relay")->check(CLI::Range(0, 10000));
  cmd->add_option("--jitter-ms", cfg->jitter_ms, "with the relay: uniform jitter up to this")->check(CLI::Range(0, 1000));
  cmd->add_flag("--fec", cfg->fec, "gazecast-server --fec (XOR parity)");
  cmd->add_option("--fec-columns", cfg->fec_columns, "FEC: packets per parity row")->check(CLI::Range(1, 64));
  cmd->add_option("--fec-rows", cfg->fec_rows, "FEC: rows per block (2 or more: column parity too)")->check(CLI::Range(1, 64));
  cmd->add_option("--fec-block-frames", cfg->fec_block_frames, "FEC: frames per block")->check(CLI::Range(1, 60));
  cmd->add_option("--server-nice", cfg->server_nice,
                  "nice increment of the server's processes, so the wall's latency is not the server's CPU load on a "
                  "shared machine (default: 10 with --content volume, else 0)")
      ->check(CLI::Range(0, 19));
  cmd->add_flag("--insecure", cfg->insecure, "unauthenticated back channel (server and wall --insecure)");
  return [cfg] {
    if (cfg->content == "volume" && cfg->volume.empty())
      throw CLI::ValidationError("--volume", "--content volume needs --volume FILE (or synthetic:<kind>[:<size>])");
    if (cfg->server_ranks > cfg->nodes || cfg->compare_server_ranks > cfg->nodes)
      throw CLI::ValidationError("--server-ranks", "at most one server rank per node");
    return run(*cfg);
  };
}

}  // namespace gazecast::bench
