// The wall on loopback: `mpirun -np N gazecast-wall` against gazecast-server, lockstep swaps
// and the foveal back channel end to end.
#include <cstdlib>

#include "gazecast/foveation/acuity_qp.hpp"
#include "session.hpp"

using namespace wall_test;

TEST(WallSession, ThreeNodesSwapInLockstepAndShowNearlyEveryFrame) {
  constexpr int kFrames = 200;
  auto dir = fresh_dir("lockstep");
  // A deep backlog is shown in order rather than skipped: on a loaded 2-core machine a rank can
  // be starved for longer than the default 6 frames, and this test is about lockstep, not
  // about the liveness policy (docs/PROTOCOL.md, swap rule).
  Session s = run_session(dir, 3, kFrames, {"--max-lag", "32"});
  ASSERT_EQ(s.ranks.size(), 3u);
  EXPECT_EQ(s.server["frames_sent"].get<int>(), kFrames);
  const auto& ref = s.ranks[0]["swaps"];
  for (int r = 0; r < 3; ++r) {
    const auto& swaps = s.ranks[static_cast<std::size_t>(r)]["swaps"];
    EXPECT_GE(swaps.size(), static_cast<std::size_t>(0.99 * kFrames)) << "rank " << r << ":\n" << tail(dir / "wall.log");
    ASSERT_EQ(swaps.size(), ref.size()) << "rank " << r << " swapped a different number of times";
    for (std::size_t i = 0; i < swaps.size(); ++i) {
      EXPECT_EQ(swaps[i][0], ref[i][0]) << "swap " << i << ": rank " << r << " showed another frame";
      EXPECT_EQ(swaps[i][1], ref[i][1]) << "swap " << i << ": rank " << r << " showed another RTP timestamp";
    }
    // Every stamp in order: capture <= first packet <= complete <= decoded <= display.
    for (const auto& x : swaps)
      for (int k = 2; k < 6; ++k) EXPECT_LE(x[k].get<std::int64_t>(), x[k + 1].get<std::int64_t>());
    EXPECT_EQ(s.ranks[static_cast<std::size_t>(r)]["assembler"]["garbage"].get<int>(), 0);
  }
}

// --dump-every 1 dumps every shown frame of every node (the rule once dumped none for 1: the
// first shown frame and every n-th after it, counted as (shown + 1) % n == 1).
TEST(WallSession, DumpEveryOneWritesEveryShownFrame) {
  constexpr int kFrames = 12;
  auto dir = fresh_dir("dump-every");
  Session s = run_session(dir, 2, kFrames, {"--dump-dir", (dir / "dump").string(), "--dump-every", "1", "--max-lag", "32"});
  ASSERT_EQ(s.ranks.size(), 2u);
  ASSERT_TRUE(fs::is_directory(dir / "dump")) << "nothing was dumped:\n" << tail(dir / "wall.log");
  for (int r = 0; r < 2; ++r) {
    std::size_t pngs = 0;
    for (const auto& e : fs::directory_iterator(dir / "dump"))
      pngs += e.path().filename().string().rfind("node" + std::to_string(r) + "_frame", 0) == 0;
    EXPECT_GT(pngs, 0u) << "node " << r;
    EXPECT_EQ(pngs, s.ranks[static_cast<std::size_t>(r)]["swaps"].size()) << "node " << r;
  }
}

TEST(WallSession, FovealRegionChangeReachesTheServersQpMapWithinTwoFrames) {
  auto dir = fresh_dir("fovea");
  // Two walkers: regions change every frame as they move along the wall.
  Session s = run_session(dir, 2, 150, {"--users", "2", "--export-qp"});
  ASSERT_EQ(s.ranks.size(), 2u);
  const auto& frames = s.server["frames"];
  const auto& log = s.server["regions_log"];
  ASSERT_GT(log.size(), 50u) << "the tracking rank sent too few region updates";
  // seq -> regions, from the tracking rank's own record of what it sent.
  std::map<std::int64_t, json> sent;
  for (const auto& m : s.ranks[0]["region_sends"]) sent[m["seq"].get<std::int64_t>()] = m["regions"];
  int checked = 0;
  for (const auto& l : log) {
    const std::int64_t first = l["first_frame"].get<std::int64_t>();
    if (first < 0) continue;  // arrived after the last frame
    const std::int64_t sent_us = l["sent_us"].get<std::int64_t>();
    // The last frame captured before the wall sent the change.
    std::int64_t before = -1;
    for (const auto& f : frames)
      if (f["capture_us"].get<std::int64_t>() < sent_us) before = f["index"].get<std::int64_t>();
    EXPECT_LE(first, before + 2) << "regions seq " << l["seq"] << " sent after frame " << before
                                 << " first shaped frame " << first;
    ++checked;
  }
  EXPECT_GT(checked, 50);
  // The QP map of each frame has its best QP where the newest regions' centres are.
  const int best_qp = s.server["config"]["best_qp"].get<int>();
  ASSERT_EQ(best_qp, 22);  // the server's default
  int maps = 0;
  for (const auto& f : frames) {
    const std::int64_t seq = f["regions_seq"].get<std::int64_t>();
    if (seq < 0 || !sent.count(seq)) continue;
    for (const auto& r : sent[seq]) {
      const double cx = 0.5 * (r[0].get<double>() + r[2].get<double>());
      const double cy = 0.5 * (r[1].get<double>() + r[3].get<double>());
      const int node = static_cast<int>(cx / 320);
      if (node < 0 || node > 1 || cy < 0 || cy >= 240) continue;
      const auto& fovea = f["nodes"][static_cast<std::size_t>(node)]["fovea"];
      ASSERT_FALSE(fovea.is_null()) << "frame " << f["index"] << ": no fovea on node " << node;
      const int mx = static_cast<int>((cx - node * 320) / 16), my = static_cast<int>(cy / 16);
      const auto& mb = fovea["mb"];
      EXPECT_TRUE(mx >= mb[0].get<int>() && mx < mb[2].get<int>() && my >= mb[1].get<int>() && my < mb[3].get<int>())
          << "frame " << f["index"] << ": region centre MB (" << mx << "," << my << ") outside the foveal QP box";
      // The macroblock holding the region centre takes the server's best QP, however small the
      // region (walkers come as near as 0.5 m, where the core is far smaller than a macroblock).
      EXPECT_EQ(fovea["min_qp"].get<int>(), best_qp) << "frame " << f["index"] << ", node " << node;
      ++maps;
    }
  }
  EXPECT_GT(maps, 100);
  // And it reached the bitstream: decoded macroblocks at the best QP on the wall side.
  int best = 99;
  for (const auto& rank : s.ranks)
    for (const auto& q : rank["decoded_qp"])
      if (!q[1].is_null()) best = std::min(best, q[1]["min"].get<int>());
  EXPECT_EQ(best, best_qp);
}

// --regions acuity: the server shapes each node's map from the viewers' eyes and gaze points
// that the tracking rank sends with the regions (docs/PROTOCOL.md, type 1).
TEST(WallSession, AcuityRegionsShapeTheQpMapFromTheViewersEyesAndGaze) {
  auto dir = fresh_dir("acuity");
  // The bench's acuity settings: the eccentric threshold and a QP 29 floor within 2.5 deg.
  Session s = run_session(dir, 2, 90, {"--users", "2", "--export-qp"},
                          {"--regions", "acuity", "--acuity-threshold", "eccentric", "--acuity-floor-deg", "2.5",
                           "--acuity-floor-qp", "29"});
  ASSERT_EQ(s.ranks.size(), 2u);
  ASSERT_EQ(s.server["config"]["regions"], "acuity");
  const int best_qp = s.server["config"]["best_qp"].get<int>(), worst_qp = s.server["config"]["worst_qp"].get<int>();
  ASSERT_EQ(best_qp, 22);  // the server's defaults bound the acuity map
  ASSERT_EQ(worst_qp, 40);
  // seq -> viewers, from the tracking rank's record (float32-exact: what the server received).
  std::map<std::int64_t, std::vector<gazecast::foveation::Viewer>> sent;
  for (const auto& m : s.ranks[0]["region_sends"]) {
    auto& vs = sent[m["seq"].get<std::int64_t>()];
    for (const auto& v : m["viewers"])
      vs.push_back({{v["eye"][0].get<double>(), v["eye"][1].get<double>(), v["eye"][2].get<double>()},
                    {v["gaze"][0].get<double>(), v["gaze"][1].get<double>(), v["gaze"][2].get<double>()}});
  }
  const gazecast::foveation::Wall wall{640, 240, 6.0, 2.25};  // the wall's and server's defaults
  gazecast::foveation::AcuityQpParams ap;
  ap.best_qp = best_qp;
  ap.worst_qp = worst_qp;
  ASSERT_EQ(s.server["config"]["acuity_threshold"], "eccentric");
  ap.threshold = gazecast::foveation::AcuityQpParams::Threshold::eccentric;
  ap.floor_deg = s.server["config"]["acuity_floor_deg"].get<double>();
  ap.floor_qp = s.server["config"]["acuity_floor_qp"].get<int>();
  ASSERT_EQ(ap.floor_qp, 29);
  int maps = 0, gaze_nodes = 0, graded = 0;
  for (const auto& f : s.server["frames"]) {
    const std::int64_t seq = f["regions_seq"].get<std::int64_t>();
    if (seq < 0 || !sent.count(seq)) continue;
    const auto& viewers = sent[seq];
    ASSERT_EQ(viewers.size(), 2u) << "seq " << seq;
    for (int node = 0; node < 2; ++node) {
      const auto want = gazecast::foveation::acuity_qp_map(wall, node * 320, 0, 320, 240, viewers, ap);
      const auto& fovea = f["nodes"][static_cast<std::size_t>(node)]["fovea"];
      const int wmin = *std::min_element(want.qp.begin(), want.qp.end());
      const int wmax = *std::max_element(want.qp.begin(), want.qp.end());
      if (wmin >= worst_qp) {
        EXPECT_TRUE(fovea.is_null()) << "frame " << f["index"] << ", node " << node;
        continue;
      }
      ASSERT_FALSE(fovea.is_null()) << "frame " << f["index"] << ", node " << node;
      EXPECT_EQ(fovea["min_qp"].get<int>(), wmin) << "frame " << f["index"] << ", node " << node;
      EXPECT_EQ(fovea["max_qp"].get<int>(), wmax) << "frame " << f["index"] << ", node " << node;
      if (wmax > wmin) ++graded;
      ++maps;
      // Where a viewer looks (walkers look straight ahead, 0.5-2.5 m away), a 9.4 mm pixel
      // subtends >= 0.2 deg, ten times the foveal angle of resolution (1/48 deg): single pixels
      // are resolved, and the measured relation keeps them up to QP 23 (docs/ENCODER.md).
      for (const auto& v : viewers) {
        const double gx = v.gaze.x / 6.0 * 640;
        if (gx >= node * 320 && gx < (node + 1) * 320) {
          EXPECT_EQ(fovea["min_qp"].get<int>(), 23) << "frame " << f["index"] << ", node " << node;
          ++gaze_nodes;
        }
      }
    }
  }
  EXPECT_GT(maps, 100);
  EXPECT_GT(gaze_nodes, 50);
  EXPECT_GT(graded, 50);  // not one QP everywhere: coarser away from the gaze
  // In the bitstream: the finest decoded QP is the acuity map's 23, not the thesis core's 22.
  int best = 99, coarsest = -1;
  for (const auto& rank : s.ranks)
    for (const auto& q : rank["decoded_qp"])
      if (!q[1].is_null()) {
        best = std::min(best, q[1]["min"].get<int>());
        coarsest = std::max(coarsest, q[1]["max"].get<int>());
      }
  EXPECT_EQ(best, 23);
  EXPECT_GT(coarsest, 23);
  EXPECT_LE(coarsest, worst_qp);
}

// --refine: a still camera (the raycaster's volume, orbit speed 0) gives byte-identical node
// pictures, so every still frame lowers the QP map by --refine-step (4) down to --refine-qp (31),
// while the walkers' acuity maps keep moving; the wall decodes the refined QPs.
TEST(WallSession, RefineLowersAStillPicturesQpToTheTargetOnTheWall) {
  auto dir = fresh_dir("refine");
  // Small nodes and volume: lavapipe renders every frame, on a machine that may be busy (a
  // second-long frame must not read as the end of the stream). A 3 m wall keeps the 9.4 mm
  // pixels of the test above, so the acuity map is coarser than 31 in the periphery.
  Session s = run_session(dir, 2, 14,
                          {"--users", "2", "--export-qp", "--fps", "8", "--node-width", "160", "--node-height", "96",
                           "--wall-width-m", "3", "--wall-height-m", "0.9", "--idle-timeout-ms", "10000"},
                          {"--regions", "acuity", "--refine", "--fps", "8", "--node-width", "160", "--node-height", "96",
                           "--wall-width-m", "3", "--wall-height-m", "0.9", "--volume", "synthetic:mandelbulb:32", "--zoom", "2.5", "--orbit-deg-per-s", "0"});
  ASSERT_EQ(s.ranks.size(), 2u);
  ASSERT_EQ(s.server["config"]["refine"], true);
  ASSERT_EQ(s.server["config"]["refine_qp"], 31);
  for (const auto& f : s.server["frames"])
    for (const auto& n : f["nodes"]) EXPECT_EQ(n["refine_step"], f["index"]) << "frame " << f["index"];
  // Decoded: frame 0 is the acuity map alone (coarser than 31 away from the gaze, up to the
  // server's worst 40); from frame 3 (40 - 3 x 4 < 31) every macroblock is at 31 or finer.
  int first_max = -1, refined_max = -1, refined_frames = 0;
  for (const auto& rank : s.ranks)
    for (const auto& q : rank["decoded_qp"]) {
      if (q[1].is_null()) continue;
      const std::int64_t index = q[0].get<std::int64_t>();
      const int qmax = q[1]["max"].get<int>();
      if (index == 0) first_max = std::max(first_max, qmax);
      if (index >= 3) {
        refined_max = std::max(refined_max, qmax);
        ++refined_frames;
      }
    }
  EXPECT_GT(first_max, 31);
  EXPECT_GT(refined_frames, 8);
  EXPECT_LE(refined_max, 31);
}

TEST(WallSession, GlfwWindowsUnderXvfbSwapTogether) {
  const std::string xvfb = GAZECAST_XVFB;
  ASSERT_FALSE(xvfb.empty()) << "Xvfb was not found at configure time (apt-get install xvfb)";
  const int display = 100 + static_cast<int>(getpid() % 400);
  auto dir = fresh_dir("window");
  auto x = ChildProcess::start({xvfb, ":" + std::to_string(display), "-screen", "0", "1280x480x24", "-nolisten", "tcp"},
                               dir / "xvfb.log");
  ASSERT_TRUE(x) << x.error().message;
  const std::string socket = "/tmp/.X11-unix/X" + std::to_string(display);
  for (int i = 0; i < 300 && !fs::exists(socket); ++i) std::this_thread::sleep_for(10ms);
  ASSERT_TRUE(fs::exists(socket)) << tail(dir / "xvfb.log");
  setenv("DISPLAY", (":" + std::to_string(display)).c_str(), 1);
  constexpr int kFrames = 120;
  // --max-lag 32: creating the GLX windows under Xvfb stalls a rank for longer than the default
  // 6 frames on a loaded machine; this test is about windows swapping together, not about the
  // liveness rule (the foveal test above runs at the default).
  Session s = run_session(dir, 2, kFrames, {"--window", "--dump-dir", (dir / "dump").string(), "--dump-every", "60", "--max-lag", "32"});
  x->kill();
  ASSERT_EQ(s.ranks.size(), 2u);
  for (const auto& r : s.ranks) {
    EXPECT_EQ(r["config"]["window"], true);
    // Window start-up can cost the first frames or two (the backlog is skipped to stay live).
    EXPECT_GE(r["swaps"].size(), static_cast<std::size_t>(0.95 * kFrames));
    EXPECT_EQ(r["swaps"].size(), s.ranks[0]["swaps"].size());
  }
  EXPECT_TRUE(fs::exists(dir / "dump" / "node0_frame000000.png"));
  EXPECT_TRUE(fs::exists(dir / "dump" / "node1_frame000000.png"));
}
