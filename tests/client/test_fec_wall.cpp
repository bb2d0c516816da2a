// The issue-17 target on real processes: gazecast-server --fec -> gazecast-relay (20 ms of
// round trip, 1 ms of jitter, 5 % random loss) -> mpirun -np 3 gazecast-wall. At least 98 % of
// the frames are shown on every node with NACK + FEC, FEC's extra bits are at most 25 % of the
// media bits, FEC did repair datagrams, and every shown frame is the server's bitstream.
#include <gtest/gtest.h>

#include "gazecast/client/process.hpp"
#include "session.hpp"

using namespace wall_test;

namespace {

constexpr int kNodes = 3, kFrames = 600;  // the length: a loss event costs a few frames, 2 % of 600 is 12

struct FecRun {
  json server, relay;
  std::vector<json> ranks;
  bool ok = false;
};

FecRun run(const std::string& name, std::vector<std::string> server_extra) {
  const int back = back_port(), server_base = back + 4, wall_base = back + 10;
  const fs::path dir = fresh_dir("fec-" + name);
  std::vector<std::string> wall = gazecast::client::mpirun_prefix(GAZECAST_MPIRUN, kNodes, dir / "ompi-wall");
  for (std::string a : {kBin + "/gazecast-wall", std::string("--base-port"), std::to_string(wall_base),
                        std::string("--back-port"), std::to_string(back), std::string("--frames"), std::to_string(kFrames),
                        std::string("--json-dir"), dir.string(), std::string("--key-file"), (dir / "session.key").string(),
                        // A rank starved by the shared machine must not cost frames here: this is
                        // about loss and delay, not about the swap rule's liveness.
                        std::string("--max-lag"), std::string("32"),
                        // The benchmark's users (docs/benchmarks/wall.md): the bit rate FEC's share is of.
                        std::string("--users"), std::string("2"), std::string("--heads"), std::string("gaze_sim")})
    wall.push_back(a);
  const std::vector<std::string> relay = {kBin + "/gazecast-relay", "--nodes", std::to_string(kNodes), "--listen-base",
                                          std::to_string(server_base), "--forward-base", std::to_string(wall_base),
                                          "--delay-us", "20000", "--jitter-us", "1000", "--drop", "0.05", "--seed", "7",
                                          "--idle-exit-ms", "2500", "--json", (dir / "relay.json").string()};
  std::vector<std::string> server = {kBin + "/gazecast-server", "--nodes", std::to_string(kNodes), "--frames",
                                     std::to_string(kFrames), "--base-port", std::to_string(server_base), "--back-port",
                                     std::to_string(back), "--wait-nodes", std::to_string(kNodes), "--sdp-dir",
                                     dir.string(), "--report", (dir / "server.json").string()};
  server.insert(server.end(), server_extra.begin(), server_extra.end());
  FecRun out;
  auto w = ChildProcess::start(wall, dir / "wall.log");
  auto r = ChildProcess::start(relay, dir / "relay.log");
  auto s = ChildProcess::start(server, dir / "server.log");
  EXPECT_TRUE(w && r && s) << "could not start a process";
  if (!w || !r || !s) return out;
  const auto src = s->wait(60s);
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

}  // namespace

TEST(FecWall, TwentyMsRoundTripFivePercentLossShowsNinetyEightPercentWithNackAndFec) {
  const FecRun r = run("rtt20", {"--fec"});
  ASSERT_TRUE(r.ok);
  // The relay did lose about 5 % (random, seeded).
  const double received = r.relay["counters"]["received"].get<double>();
  EXPECT_GT(r.relay["counters"]["dropped_random"].get<double>(), 0.03 * received);
  const double sent = r.server["frames_sent"].get<double>();
  const double overhead = r.server["fec"]["overhead"].get<double>();
  EXPECT_GT(overhead, 0.0);
  EXPECT_LE(overhead, 0.25);
  std::map<std::int64_t, std::uint32_t> crc0;
  for (const auto& f : r.server["frames"]) crc0[f["index"].get<std::int64_t>()] = f["nodes"][0]["crc"].get<std::uint32_t>();
  std::uint64_t useful = 0;
  for (const auto& rank : r.ranks) {
    EXPECT_GE(rank["swaps"].size(), 0.98 * sent) << "node " << rank["node"];
    useful += rank["fec"]["useful"].get<std::uint64_t>();
  }
  EXPECT_GT(useful, 0u) << "FEC repaired nothing";
  // What node 0 decoded is what the server sent, bit for bit (FEC rebuilds exact datagrams).
  for (const auto& e : r.ranks[0]["decoder_fed"]) {
    auto it = crc0.find(e[1].get<std::int64_t>());
    ASSERT_NE(it, crc0.end());
    EXPECT_EQ(e[2].get<std::uint32_t>(), it->second) << "frame " << e[1];
  }
}
