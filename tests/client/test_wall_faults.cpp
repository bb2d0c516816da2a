// Network and peer faults on real sockets and real processes (label `fault`):
//   gazecast-server -> gazecast-relay (impairs one kind of fault for a while) -> mpirun gazecast-wall
// and a killed/restarted server, a late wall, a killed rank. What every run must show:
//   * no crash and no hang (every process exits 0 within its budget, or as documented);
//   * no damaged frame shown: every frame the decoder was fed has the server's access-unit CRC,
//     and follows its predecessor or is an IDR (its references were all intact);
//   * every drop counted: what the relay sent is what the nodes counted, datagram by datagram,
//     and every frame the server sent was either assembled or counted as dropped;
//   * the picture is back within 1 s after the impairment stops, and stays.
#include <signal.h>
#include <sys/types.h>

#include <cstdio>
#include <cstdlib>
#include <set>

#include "gazecast/client/back_channel_auth.hpp"
#include "gazecast/client/clock.hpp"
#include "session.hpp"

using namespace wall_test;

namespace {

constexpr int kNodes = 3;
constexpr int kFrames = 270;  // 4.5 s at 60 fps: impaired from 0.8 s to 2.3 s, then clean (>= 30 frames
                              // from 1 s after it even when a loaded server runs 20% slow)

struct Ports {
  int back, server_base, wall_base;
};
// 16 ports per test process (session.hpp): back, then the relay's 3 inputs, then the wall's.
Ports ports() {
  const int bp = back_port();
  return {bp, bp + 4, bp + 10};
}

// One session key per test folder, made before any process starts, given to the wall and to
// every server of the test (a restarted server keeps the key, so the wall's seals stay valid).
std::string key_for(const fs::path& dir) {
  const fs::path key = dir / "session.key";
  if (!fs::exists(key)) {
    EXPECT_TRUE(gazecast::client::SessionKey::generate().save(key));
  }
  return key.string();
}

std::vector<std::string> wall_command(const Ports& p, int nodes, std::int64_t frames, const fs::path& dir,
                                      std::vector<std::string> extra = {}) {
  std::vector<std::string> w = gazecast::client::mpirun_prefix(GAZECAST_MPIRUN, nodes, dir / "ompi-wall");
  for (std::string a : {kBin + "/gazecast-wall", std::string("--base-port"), std::to_string(p.wall_base),
                        std::string("--back-port"), std::to_string(p.back), std::string("--frames"),
                        std::to_string(frames), std::string("--json-dir"), dir.string(), std::string("--key-file"),
                        key_for(dir)})
    w.push_back(a);  // the shipped --max-lag (6): the faults are tested as a user runs the wall
  w.insert(w.end(), extra.begin(), extra.end());
  return w;
}

std::vector<std::string> server_command(const Ports& p, int base, int nodes, std::int64_t frames, const fs::path& report,
                                        int wait_nodes) {
  return {kBin + "/gazecast-server", "--nodes", std::to_string(nodes), "--frames", std::to_string(frames),
          "--base-port", std::to_string(base), "--back-port", std::to_string(p.back), "--wait-nodes",
          std::to_string(wait_nodes), "--report", report.string(), "--key-file", key_for(report.parent_path())};
}

struct RelayRun {
  json server, relay;
  std::vector<json> ranks;
  bool ok = false;
};

// server -> relay (with `impairment`) -> wall, impaired from 0.8 s for 1.5 s.
RelayRun run_through_relay(const std::string& name, const std::vector<std::string>& impairment) {
  const Ports p = ports();
  const fs::path dir = fresh_dir("fault-" + name);
  std::vector<std::string> relay = {kBin + "/gazecast-relay", "--nodes", std::to_string(kNodes), "--listen-base",
                                    std::to_string(p.server_base), "--forward-base", std::to_string(p.wall_base),
                                    "--impair-after-ms", "800", "--impair-for-ms", "1500", "--idle-exit-ms", "1500",
                                    "--json", (dir / "relay.json").string()};
  relay.insert(relay.end(), impairment.begin(), impairment.end());
  RelayRun out;
  auto w = ChildProcess::start(wall_command(p, kNodes, kFrames, dir), dir / "wall.log");
  auto r = ChildProcess::start(relay, dir / "relay.log");
  auto s = ChildProcess::start(server_command(p, p.server_base, kNodes, kFrames, dir / "server.json", kNodes),
                               dir / "server.log");
  EXPECT_TRUE(w && r && s) << "could not start a process";
  if (!w || !r || !s) return out;
  const auto src = s->wait(40s);
  const auto wrc = w->wait(30s);
  const auto rrc = r->wait(15s);
  EXPECT_EQ(src, 0) << "server:\n" << tail(dir / "server.log");
  EXPECT_EQ(wrc, 0) << "wall:\n" << tail(dir / "wall.log");
  EXPECT_EQ(rrc, 0) << "relay:\n" << tail(dir / "relay.log");
  if (src != 0 || wrc != 0 || rrc != 0) return out;
  out.server = load(dir / "server.json");
  out.relay = load(dir / "relay.json");
  for (int k = 0; k < kNodes; ++k) out.ranks.push_back(load(dir / ("wall_rank" + std::to_string(k) + ".json")));
  out.ok = true;
  return out;
}

// The access-unit CRC the server reported for (frame, node).
// What the run measured, as properties of the test in gtest's JSON output
// (`--gtest_output=json:FILE`): scripts/bench.sh faults keeps them for docs/RELIABILITY.md.
void record_node_figure(int node, const std::string& what, double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.4g", value);
  ::testing::Test::RecordProperty("node" + std::to_string(node) + "_" + what, text);
}

std::map<std::int64_t, std::uint32_t> server_crcs(const json& server, int node) {
  std::map<std::int64_t, std::uint32_t> out;
  for (const auto& f : server["frames"])
    out[f["index"].get<std::int64_t>()] = f["nodes"][static_cast<std::size_t>(node)]["crc"].get<std::uint32_t>();
  return out;
}

// No damaged frame shown: whatever the decoder was fed is what the server sent, bit for bit, and
// each fed frame follows the one fed before it or is an IDR. `crcs` empty: chain check only.
void expect_only_intact_frames_shown(const json& rank, const std::map<std::int64_t, std::uint32_t>& crcs,
                                     std::int64_t key_base = 0) {
  const int node = rank["node"].get<int>();
  std::set<std::int64_t> fed;
  std::optional<std::int64_t> prev;
  for (const auto& e : rank["decoder_fed"]) {
    const std::int64_t key = e[0].get<std::int64_t>(), frame = e[1].get<std::int64_t>();
    const bool idr = e[3].get<bool>();
    if (key >= key_base && !crcs.empty()) {
      auto it = crcs.find(frame);
      ASSERT_NE(it, crcs.end()) << "node " << node << " decoded frame " << frame << " the server never sent";
      EXPECT_EQ(e[2].get<std::uint32_t>(), it->second) << "node " << node << " frame " << frame << ": bitstream differs";
    }
    if (prev) {
      EXPECT_TRUE(idr || key == *prev + 1) << "node " << node << " decoded frame key " << key << " after " << *prev
                                           << " without an IDR: a reference was missing";
    }
    prev = key;
    fed.insert(key);
  }
  for (const auto& x : rank["swaps"])
    EXPECT_TRUE(fed.count(x[0].get<std::int64_t>())) << "node " << node << " showed a frame it never decoded";
  EXPECT_EQ(rank["decoder"]["errors"].get<int>(), 0) << "node " << node;
  EXPECT_EQ(rank["decoder"]["damaged"].get<int>(), 0) << "node " << node;
}

// The picture is back within 1 s of `end_us` and stays: at least 90 % of the frames captured
// from 1 s after it are shown (a starved rank on 2 shared cores may still cost a few).
void expect_recovery_within_1s(const RelayRun& run, std::int64_t end_us) {
  for (const auto& rank : run.ranks) {
    const int node = rank["node"].get<int>();
    std::optional<std::int64_t> first_after;
    std::size_t shown_late = 0;
    for (const auto& x : rank["swaps"]) {
      if (!first_after && x[3].get<std::int64_t>() >= end_us) first_after = x[6].get<std::int64_t>();
      if (x[2].get<std::int64_t>() >= end_us + 1'000'000) ++shown_late;
    }
    ASSERT_TRUE(first_after) << "node " << node << " showed nothing after the impairment stopped";
    const double recovery_s = (*first_after - end_us) / 1e6;
    // For the record (docs/RELIABILITY.md): frames shown in all and while impaired.
    const std::int64_t from_us = run.relay["impaired_from_us"].get<std::int64_t>();
    std::size_t sent_impaired = 0, shown_impaired = 0;
    for (const auto& f : run.server["frames"]) {
      const std::int64_t c = f["capture_us"].get<std::int64_t>();
      if (c >= from_us && c < end_us) ++sent_impaired;
    }
    for (const auto& x : rank["swaps"]) {
      const std::int64_t c = x[2].get<std::int64_t>();
      if (c >= from_us && c < end_us) ++shown_impaired;
    }
    std::printf("node %d: shown %zu of %zu frames, %zu of %zu while impaired; recovery %.3f s after the impairment stopped\n",
                node, rank["swaps"].size(), run.server["frames"].size(), shown_impaired, sent_impaired, recovery_s);
    record_node_figure(node, "shown", static_cast<double>(rank["swaps"].size()));
    record_node_figure(node, "frames_sent", static_cast<double>(run.server["frames"].size()));
    record_node_figure(node, "shown_impaired", static_cast<double>(shown_impaired));
    record_node_figure(node, "sent_impaired", static_cast<double>(sent_impaired));
    record_node_figure(node, "recovery_s", recovery_s);
    EXPECT_LE(recovery_s, 1.0) << "node " << node;
    std::size_t sent_late = 0;
    for (const auto& f : run.server["frames"])
      if (f["capture_us"].get<std::int64_t>() >= end_us + 1'000'000) ++sent_late;
    ASSERT_GT(sent_late, 30u) << "the clean tail is too short to judge";
    EXPECT_GE(shown_late, static_cast<std::size_t>(0.9 * static_cast<double>(sent_late))) << "node " << node;
  }
}

std::uint64_t sum(const RelayRun& run, const char* key) {
  std::uint64_t n = 0;
  for (const auto& r : run.ranks) n += r["assembler"][key].get<std::uint64_t>();
  return n;
}

// Every drop counted: datagrams the relay sent = datagrams the nodes counted, each of them
// classified once; each frame assembled or counted as dropped.
void expect_everything_counted(const RelayRun& run) {
  const auto& c = run.relay["counters"];
  EXPECT_EQ(sum(run, "datagrams"), c["sent"].get<std::uint64_t>()) << "datagrams lost between relay and nodes";
  auto n = [&](const char* key) { return c[key].get<std::uint64_t>(); };
  // The relay's own books: what it sent is what it let through, plus copies and garbage.
  EXPECT_EQ(n("sent"), n("received") - n("dropped_random") - n("dropped_burst") + n("duplicated") + n("garbage_injected"));
  // And it received every datagram the server sent, retransmissions included.
  std::uint64_t server_packets = 0;
  for (const auto& f : run.server["frames"])
    for (const auto& node : f["nodes"]) server_packets += node["packets"].get<std::uint64_t>();
  EXPECT_EQ(n("received"), server_packets + run.server["retransmission"]["retransmitted"].get<std::uint64_t>());
  const std::uint64_t frames = run.server["frames_sent"].get<std::uint64_t>();
  for (const auto& r : run.ranks) {
    const auto& a = r["assembler"];
    EXPECT_EQ(a["datagrams"].get<std::uint64_t>(),
              a["garbage"].get<std::uint64_t>() + a["foreign_ssrc"].get<std::uint64_t>() + a["duplicates"].get<std::uint64_t>() +
                  a["late_packets"].get<std::uint64_t>() + a["packets_accepted"].get<std::uint64_t>());
    EXPECT_EQ(a["frames_complete"].get<std::uint64_t>() + a["frames_dropped"].get<std::uint64_t>(), frames)
        << "node " << r["node"] << ": a frame neither assembled nor counted as dropped";
  }
}

// The relay's books against the wall's, datagram by datagram. With P the packets the server
// sent, R its retransmissions, D the relay's drops (random + burst), C its duplicate copies, G
// its injected garbage datagrams and T the datagrams it truncated, and on the nodes' side A the
// packets accepted, U the duplicates and late packets, J the garbage and foreign-SSRC datagrams:
//   J = G + T (with duplication on, a truncated datagram may go out twice: J <= G + 2T);
//   A + U + J = P + R + C - D + G  (what the relay sent is what the nodes classified);
//   0 <= P - A: no packet accepted twice, and per node at least the packets of every frame that
//   node fed its decoder were accepted (they were complete);
//   P - A <= D + T + late: a packet the wall never accepted was dropped or cut by the relay, or came too late
//   (after its frame was given up), nothing else loses datagrams on loopback.
struct Books {
  std::uint64_t P = 0, R = 0, D = 0, C = 0, G = 0, T = 0, A = 0, U = 0, J = 0, late = 0;
};
Books books(const RelayRun& run) {
  Books b;
  for (const auto& f : run.server["frames"])
    for (const auto& node : f["nodes"]) b.P += node["packets"].get<std::uint64_t>();
  b.R = run.server["retransmission"]["retransmitted"].get<std::uint64_t>();
  const auto& c = run.relay["counters"];
  b.D = c["dropped_random"].get<std::uint64_t>() + c["dropped_burst"].get<std::uint64_t>();
  b.C = c["duplicated"].get<std::uint64_t>();
  b.G = c["garbage_injected"].get<std::uint64_t>();
  b.T = c["truncated"].get<std::uint64_t>();
  for (const auto& r : run.ranks) {
    const auto& a = r["assembler"];
    b.A += a["packets_accepted"].get<std::uint64_t>();
    b.U += a["duplicates"].get<std::uint64_t>() + a["late_packets"].get<std::uint64_t>();
    b.late += a["late_packets"].get<std::uint64_t>();
    b.J += a["garbage"].get<std::uint64_t>() + a["foreign_ssrc"].get<std::uint64_t>();
  }
  return b;
}

void expect_relay_accounting(const RelayRun& run, bool duplicates_may_be_truncated = false) {
  const Books b = books(run);
  if (duplicates_may_be_truncated) {
    EXPECT_GE(b.J, b.G + b.T);
    EXPECT_LE(b.J, b.G + 2 * b.T);
  } else {
    EXPECT_EQ(b.J, b.G + b.T) << "junk the wall counted vs the relay's garbage + truncated datagrams";
  }
  EXPECT_EQ(b.A + b.U + b.J, b.P + b.R + b.C - b.D + b.G) << "datagrams the wall classified vs what the relay let through";
  EXPECT_LE(b.A, b.P) << "a packet accepted twice";
  EXPECT_LE(b.P - std::min(b.A, b.P), b.D + b.T + b.late) << "packets lost without the relay dropping or cutting them";
  for (int k = 0; k < static_cast<int>(run.ranks.size()); ++k) {
    std::map<std::int64_t, std::uint64_t> packets;
    for (const auto& f : run.server["frames"])
      packets[f["index"].get<std::int64_t>()] = f["nodes"][static_cast<std::size_t>(k)]["packets"].get<std::uint64_t>();
    std::uint64_t fed = 0, sent = 0;
    for (const auto& e : run.ranks[static_cast<std::size_t>(k)]["decoder_fed"]) fed += packets[e[1].get<std::int64_t>()];
    for (const auto& [i, n] : packets) sent += n;
    const std::uint64_t accepted = run.ranks[static_cast<std::size_t>(k)]["assembler"]["packets_accepted"].get<std::uint64_t>();
    EXPECT_GE(accepted, fed) << "node " << k << ": fewer packets accepted than its decoded frames hold";
    EXPECT_LE(accepted, sent) << "node " << k;
  }
}

void expect_fault_contract(const RelayRun& run) {
  ASSERT_TRUE(run.ok);
  ASSERT_FALSE(run.relay["impaired_until_us"].is_null()) << "the impairment window never closed";
  for (int k = 0; k < kNodes; ++k) expect_only_intact_frames_shown(run.ranks[static_cast<std::size_t>(k)], server_crcs(run.server, k));
  expect_everything_counted(run);
  expect_recovery_within_1s(run, run.relay["impaired_until_us"].get<std::int64_t>());
}

std::uint64_t relay_count(const RelayRun& run, const char* key) { return run.relay["counters"][key].get<std::uint64_t>(); }

}  // namespace

TEST(NetworkFaults, RandomLoss) {
  auto run = run_through_relay("drop", {"--drop", "0.05"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "dropped_random"), 5u);  // the fault happened (5% of ~400 datagrams)
  expect_relay_accounting(run);
  EXPECT_GT(sum(run, "nack_recovered"), 0u) << "nothing came back by retransmission";
}

TEST(NetworkFaults, GilbertElliottBursts) {
  // Mean burst 4 datagrams, about one burst per 30 datagrams.
  auto run = run_through_relay("burst", {"--burst-enter", "0.03", "--burst-leave", "0.25"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "bursts"), 2u);
  EXPECT_GE(relay_count(run, "dropped_burst"), relay_count(run, "bursts"));  // a burst drops at least one
  expect_relay_accounting(run);
}

TEST(NetworkFaults, Reordering) {
  auto run = run_through_relay("reorder", {"--reorder", "0.1", "--reorder-delay-us", "3000"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "reordered"), 0u);  // the fault happened (about 10% of the datagrams)
  expect_relay_accounting(run);
  // Reordering loses and copies nothing: every held datagram reached the wall as a packet, so
  // what the wall saw more than once is the server's retransmissions (a 3 ms hold outlasts the
  // 2 ms NACK delay) plus the packets it never accepted because they came after their frame
  // was given up: U = R + (P - A), and P - A <= late.
  const Books b = books(run);
  EXPECT_EQ(b.D + b.C + b.G + b.T, 0u);
  EXPECT_EQ(b.U, b.R + (b.P - b.A));
  EXPECT_LE(b.P - b.A, b.late) << "a reordered packet was lost";
}

TEST(NetworkFaults, Duplicates) {
  auto run = run_through_relay("dup", {"--duplicate", "0.1"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "duplicated"), 0u);  // the fault happened (about 10% of the datagrams)
  expect_relay_accounting(run);
  // Each copy is a duplicate (frame still pending) or late (frame already released); so is each
  // retransmission of a packet that had arrived. Exactly: U = C + R + (P - A), and P - A, the
  // packets never accepted, is 0 unless a frame was given up (then at most its packets).
  const Books b = books(run);
  EXPECT_EQ(b.U, b.C + b.R + (b.P - b.A));
  std::uint64_t dropped_frames = 0;
  for (const auto& r : run.ranks) dropped_frames += r["assembler"]["frames_dropped"].get<std::uint64_t>();
  if (dropped_frames == 0) {
    EXPECT_EQ(b.A, b.P) << "every frame complete, yet a packet not accepted";
  }
}

TEST(NetworkFaults, DelayAndJitter) {
  // 5 ms plus up to 5 ms of jitter: datagrams overtake each other by up to 5 ms.
  auto run = run_through_relay("delay", {"--delay-us", "5000", "--jitter-us", "5000"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "delayed"), 50u);
  expect_relay_accounting(run);
  const Books b = books(run);
  EXPECT_EQ(b.U, b.R + (b.P - b.A)) << "copies the relay did not make";
  EXPECT_LE(b.P - b.A, b.late) << "a delayed packet was lost";
}

TEST(NetworkFaults, TruncatedDatagrams) {
  auto run = run_through_relay("truncate", {"--truncate", "0.05"});
  expect_fault_contract(run);
  if (!run.ok) return;
  EXPECT_GT(relay_count(run, "truncated"), 0u);
  // A cut datagram is garbage: unparseable, or a payload that fails its CRC.
  EXPECT_EQ(sum(run, "garbage"), relay_count(run, "truncated"));
  EXPECT_EQ(sum(run, "foreign_ssrc"), 0u);
  EXPECT_GT(sum(run, "corrupt"), 0u);
  EXPECT_LE(sum(run, "corrupt"), sum(run, "garbage"));
  expect_relay_accounting(run);
}

TEST(NetworkFaults, InjectedGarbage) {
  auto run = run_through_relay("garbage", {"--garbage", "0.05"});
  expect_fault_contract(run);
  if (!run.ok) return;
  // At 5% of the datagrams in the impaired 1.5 s: about 20 on a quiet machine, 5 under TSan.
  EXPECT_GT(relay_count(run, "garbage_injected"), 0u);
  EXPECT_EQ(sum(run, "garbage") + sum(run, "foreign_ssrc"), relay_count(run, "garbage_injected"));
  EXPECT_GT(sum(run, "corrupt"), 0u) << "the garbage behind a real header should fail the payload CRC";
  EXPECT_LE(sum(run, "corrupt"), sum(run, "garbage"));
  expect_relay_accounting(run);
}

TEST(NetworkFaults, EverythingAtOnce) {
  auto run = run_through_relay("all", {"--drop", "0.03", "--burst-enter", "0.01", "--reorder", "0.05", "--duplicate",
                                       "0.05", "--jitter-us", "2000", "--truncate", "0.02", "--garbage", "0.02"});
  expect_fault_contract(run);
  if (!run.ok) return;
  // A truncated datagram may also be duplicated: junk within [G + T, G + 2T].
  expect_relay_accounting(run, /*duplicates_may_be_truncated=*/true);
}

// tc netem in a network namespace of our own, where the kernel and our privileges allow it.
TEST(NetworkFaults, NetemLossInANetworkNamespace) {
  const fs::path dir = fresh_dir("fault-netem");
  const std::string probe = "unshare -n sh -c 'ip link set lo up && tc qdisc add dev lo root netem loss 5%' > '" +
                            (dir / "probe.log").string() + "' 2>&1";
  if (std::system(probe.c_str()) != 0)
    GTEST_SKIP() << "tc netem in a new network namespace is not available here: " << tail(dir / "probe.log");
  // Inside the namespace, loopback loses 5 % in both directions (stream and back channel).
  const Ports p = ports();
  auto quoted = [](const std::vector<std::string>& argv) {
    std::string out;
    for (const auto& a : argv) out += "'" + a + "' ";
    return out;
  };
  const std::string script =
      "ip link set lo up && tc qdisc add dev lo root netem loss 5% || exit 3; " +
      quoted(wall_command(p, kNodes, kFrames, dir)) + "> '" + (dir / "wall.log").string() + "' 2>&1 & W=$!; " +
      quoted(server_command(p, p.wall_base, kNodes, kFrames, dir / "server.json", kNodes)) + "> '" +
      (dir / "server.log").string() + "' 2>&1; S=$?; wait $W; R=$?; [ $S -eq 0 ] && [ $R -eq 0 ]";
  auto ns = ChildProcess::start({"unshare", "-n", "sh", "-c", script}, dir / "netem.log");
  ASSERT_TRUE(ns) << ns.error().message;
  ASSERT_EQ(ns->wait(60s), 0) << tail(dir / "netem.log") << tail(dir / "server.log") << tail(dir / "wall.log");
  const json server = load(dir / "server.json");
  for (int k = 0; k < kNodes; ++k) {
    const json rank = load(dir / ("wall_rank" + std::to_string(k) + ".json"));
    expect_only_intact_frames_shown(rank, server_crcs(server, k));
    EXPECT_GE(rank["swaps"].size(), static_cast<std::size_t>(0.9 * kFrames));
  }
}

// --- Peer faults ---

namespace {

std::vector<int> children_of(int pid) {
  std::vector<int> out;
  std::ifstream in("/proc/" + std::to_string(pid) + "/task/" + std::to_string(pid) + "/children");
  for (int c; in >> c;) out.push_back(c);
  return out;
}

// The process has ended (gone, or a zombie waiting to be reaped) within `limit`.
bool gone_within(int pid, std::chrono::milliseconds limit) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (::kill(pid, 0) != 0) return true;
    std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
    std::string pid_s, comm, state;
    stat >> pid_s >> comm >> state;
    if (state == "Z" || state == "X") return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

}  // namespace

TEST(PeerFaults, ServerKilledAndRestartedNodesKeepTheirPictureAndResume) {
  const Ports p = ports();
  const fs::path dir = fresh_dir("fault-restart");
  constexpr int kNodesHere = 2;
  // Endless stream; the nodes report a 250 ms silence as an outage and end 3 s after the last datagram.
  auto w = ChildProcess::start(wall_command(p, kNodesHere, 0, dir, {"--idle-timeout-ms", "3000", "--outage-ms", "250"}),
                               dir / "wall.log");
  ASSERT_TRUE(w) << w.error().message;
  auto first = ChildProcess::start(server_command(p, p.wall_base, kNodesHere, 0, dir / "first.json", kNodesHere),
                                   dir / "first.log");
  ASSERT_TRUE(first) << first.error().message;
  // 1.5 s of stream (90 frames) once the first server has heard every node.
  for (int i = 0; i < 3000 && tail(dir / "first.log").find("streaming") == std::string::npos; ++i)
    std::this_thread::sleep_for(10ms);
  ASSERT_NE(tail(dir / "first.log").find("streaming"), std::string::npos) << tail(dir / "first.log");
  std::this_thread::sleep_for(1500ms);
  first->kill();                        // SIGKILL: no goodbye, no report
  const auto killed_us = gazecast::client::now_us();
  std::this_thread::sleep_for(700ms);
  auto second = ChildProcess::start(server_command(p, p.wall_base, kNodesHere, 120, dir / "second.json", 0),
                                    dir / "second.log");
  ASSERT_TRUE(second) << second.error().message;
  ASSERT_EQ(second->wait(30s), 0) << tail(dir / "second.log");
  ASSERT_EQ(w->wait(30s), 0) << tail(dir / "wall.log");
  const json server = load(dir / "second.json");
  const std::int64_t restart_us = server["frames"][0]["capture_us"].get<std::int64_t>();
  // The whole log: a slow (sanitized) run logs more after the outage than the tail holds.
  const std::string log = read_all(dir / "wall.log");
  EXPECT_NE(log.find("no datagram from the server"), std::string::npos) << tail(dir / "wall.log");
  EXPECT_NE(log.find("stream back after"), std::string::npos) << tail(dir / "wall.log");
  for (int k = 0; k < kNodesHere; ++k) {
    const json rank = load(dir / ("wall_rank" + std::to_string(k) + ".json"));
    // The outage is in the report: it began at the last datagram before the kill and ended
    // with the restarted server's first.
    ASSERT_GE(rank["outages"].size(), 1u) << "node " << k;
    const json& o = rank["outages"][0];
    ASSERT_FALSE(o["to_us"].is_null()) << "node " << k << ": the outage never ended";
    EXPECT_LE(o["from_us"].get<std::int64_t>(), killed_us);
    EXPECT_GE(o["to_us"].get<std::int64_t>(), killed_us + 600'000);
    // Frames of the first server, nothing during the outage, then the second server's.
    std::int64_t before = 0, after = 0, during = 0;
    std::optional<std::int64_t> first_after_us;
    for (const auto& x : rank["swaps"]) {
      const std::int64_t key = x[0].get<std::int64_t>(), shown = x[6].get<std::int64_t>();
      if (key < (std::int64_t{1} << 32)) {
        ++before;
      } else {
        ++after;
        if (!first_after_us) first_after_us = shown;
      }
      if (shown > o["from_us"].get<std::int64_t>() + 100'000 && shown < o["to_us"].get<std::int64_t>()) ++during;
    }
    // The first server's stream was shown before the outage (about 90 frames on a quiet machine,
    // 25 under TSan: the count depends on speed, so only its presence is checked).
    EXPECT_GT(before, 0) << "node " << k;
    EXPECT_EQ(during, 0) << "node " << k << ": swapped during the outage";
    ASSERT_TRUE(first_after_us) << "node " << k << " never showed the restarted server's stream";
    const double resume_s = (*first_after_us - restart_us) / 1e6;
    std::printf("node %d: outage %.0f ms, picture again %.3f s after the restarted server's first frame\n", k,
                o["ms"].get<double>(), resume_s);
    record_node_figure(k, "outage_ms", o["ms"].get<double>());
    record_node_figure(k, "picture_again_s", resume_s);
    EXPECT_LE(resume_s, 1.0) << "node " << k;
    EXPECT_GT(after, 90) << "node " << k;
    expect_only_intact_frames_shown(rank, server_crcs(server, k), std::int64_t{1} << 32);
  }
}

TEST(PeerFaults, LateWallHasAPictureWithinOneSecond) {
  const Ports p = ports();
  const fs::path dir = fresh_dir("fault-late");
  constexpr int kNodesHere = 2;
  // The server streams from the start (no waiting for hellos); the wall comes 1.5 s later.
  auto s = ChildProcess::start(server_command(p, p.wall_base, kNodesHere, 300, dir / "server.json", 0), dir / "server.log");
  ASSERT_TRUE(s) << s.error().message;
  std::this_thread::sleep_for(1500ms);
  auto w = ChildProcess::start(wall_command(p, kNodesHere, 300, dir), dir / "wall.log");
  ASSERT_TRUE(w) << w.error().message;
  ASSERT_EQ(s->wait(30s), 0) << tail(dir / "server.log");
  ASSERT_EQ(w->wait(30s), 0) << tail(dir / "wall.log");
  const json server = load(dir / "server.json");
  for (int k = 0; k < kNodesHere; ++k) {
    const json rank = load(dir / ("wall_rank" + std::to_string(k) + ".json"));
    ASSERT_FALSE(rank["first_datagram_us"].is_null());
    ASSERT_GT(rank["swaps"].size(), 0u) << "node " << k << " showed nothing";
    const double wait_s = (rank["swaps"][0][6].get<std::int64_t>() - rank["first_datagram_us"].get<std::int64_t>()) / 1e6;
    std::printf("node %d: first picture %.3f s after its first datagram\n", k, wait_s);
    record_node_figure(k, "first_picture_s", wait_s);
    EXPECT_LE(wait_s, 1.0) << "node " << k;
    expect_only_intact_frames_shown(rank, server_crcs(server, k));
  }
}

TEST(PeerFaults, KilledRankEndsTheWholeWallPromptly) {
  // Documented behaviour (docs/RELIABILITY.md, Peer faults): a rank that dies takes the wall
  // down - mpirun ends the other ranks and exits non-zero - rather than leaving a wall whose
  // swaps can never complete. The server streams on; a restarted wall joins late.
  const Ports p = ports();
  const fs::path dir = fresh_dir("fault-rank");
  auto w = ChildProcess::start(wall_command(p, kNodes, 0, dir), dir / "wall.log");
  ASSERT_TRUE(w) << w.error().message;
  auto s = ChildProcess::start(server_command(p, p.wall_base, kNodes, 0, dir / "server.json", kNodes), dir / "server.log");
  ASSERT_TRUE(s) << s.error().message;
  // mpirun starts its ranks in its own time (several seconds on a loaded machine): wait for them.
  std::vector<int> ranks;
  for (auto until = std::chrono::steady_clock::now() + 15s; std::chrono::steady_clock::now() < until;
       std::this_thread::sleep_for(100ms))
    if ((ranks = children_of(w->pid())).size() == static_cast<std::size_t>(kNodes)) break;
  std::this_thread::sleep_for(2000ms);  // and let them stream for a while
  ranks = children_of(w->pid());
  ASSERT_EQ(ranks.size(), static_cast<std::size_t>(kNodes)) << "expected mpirun's children to be the ranks";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(ranks[1], SIGKILL), 0);
  const auto rc = w->wait(20s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(rc) << "the wall did not end after a rank was killed:\n" << tail(dir / "wall.log");
  std::printf("wall ended %.2f s after a rank was killed, exit %d\n", took, *rc);
  ::testing::Test::RecordProperty("wall_ended_s", std::to_string(took));
  ::testing::Test::RecordProperty("wall_exit", *rc);
  EXPECT_NE(*rc, 0);
  EXPECT_LT(took, 10.0);
  // mpirun may exit before its SIGTERM to the other ranks has taken effect: give them 5 s.
  for (int r : ranks) EXPECT_TRUE(gone_within(r, 5s)) << "rank process " << r << " is still running";
  EXPECT_TRUE(s->running()) << "the server should not care";
  ::kill(s->pid(), SIGTERM);  // ends its loop, writes its report
  EXPECT_EQ(s->wait(10s), 0) << tail(dir / "server.log");
}
