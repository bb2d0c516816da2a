// The whole pipeline on loopback: `mpirun -np K gazecast-server` renders a volume with the
// Vulkan raycaster (lavapipe here), each rank its share of the wall's nodes as off-axis
// sub-frusta of one camera, encodes and streams them; `mpirun -np 3 gazecast-wall` decodes,
// swaps in lockstep and saves the stitched wall picture, which is compared with the same frame
// rendered once, in this process, at the full wall size with the plain camera.
#include <signal.h>

#include <cmath>
#include <cstdlib>

#include "gazecast/client/wall_content.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/image_quality.hpp"
#include "session.hpp"

using namespace wall_test;
namespace client = gazecast::client;
using gazecast::ImageRGBA8;

namespace {

constexpr int kNodes = 3, kNodeW = 160, kNodeH = 120, kFrames = 8, kFps = 4;
const std::string kVolume = "synthetic:mandelbulb:64";
const std::string kZoom = "2.5";  // the volume spans all three nodes: both borders cross it

client::ContentConfig content() {
  client::ContentConfig c;
  c.kind = "volume";
  c.volume = kVolume;
  c.zoom = std::stod(kZoom);
  c.fps = kFps;
  return c;
}

// One LP thread per process: the ranks share the machine's cores.
std::vector<std::string> server_args(const fs::path& dir, int bp, std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {kBin + "/gazecast-server", "--nodes", std::to_string(kNodes), "--node-width",
                                std::to_string(kNodeW), "--node-height", std::to_string(kNodeH), "--frames",
                                std::to_string(kFrames), "--fps", std::to_string(kFps), "--volume", kVolume, "--zoom",
                                kZoom, "--mode", "high", "--base-port", std::to_string(bp + 4), "--back-port",
                                std::to_string(bp), "--wait-nodes", std::to_string(kNodes), "--report",
                                (dir / "server.json").string(), "--sdp-dir", dir.string()};  // session.key
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

std::vector<std::string> mpi_server(const fs::path& dir, int ranks, std::vector<std::string> args) {
  std::vector<std::string> cmd = client::mpirun_prefix(GAZECAST_MPIRUN, ranks, dir / "ompi-server");
  cmd.insert(cmd.end(), {"--bind-to", "none", "-x", "LP_NUM_THREADS"});  // as gazecast-bench wall runs them
  cmd.insert(cmd.end(), args.begin(), args.end());
  return cmd;
}

std::vector<std::string> wall_args(const fs::path& dir, int bp, std::vector<std::string> extra = {}) {
  std::vector<std::string> w = client::mpirun_prefix(GAZECAST_MPIRUN, kNodes, dir / "ompi-wall");
  for (const std::string& a :
       {kBin + "/gazecast-wall", std::string("--base-port"), std::to_string(bp + 4), std::string("--back-port"),
        std::to_string(bp), std::string("--frames"), std::to_string(kFrames), std::string("--fps"), std::to_string(kFps),
        std::string("--node-width"), std::to_string(kNodeW), std::string("--node-height"), std::to_string(kNodeH),
        // A frame period is 250 ms: a silence of two is not an outage yet.
        std::string("--outage-ms"), std::string("1000"), std::string("--max-lag"), std::string("32"),
        std::string("--json-dir"), dir.string(), std::string("--save-frames"), (dir / "save").string(),
        std::string("--key-file"), (dir / "session.key").string()})
    w.push_back(a);
  w.insert(w.end(), extra.begin(), extra.end());
  return w;
}

// Replaces the value of `flag` in a command line.
void set_arg(std::vector<std::string>& args, const std::string& flag, const std::string& value) {
  for (std::size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == flag) args[i + 1] = value;
}

struct PipelineRun {
  json server;
  std::vector<json> ranks;
  bool ok = false;
};

PipelineRun run_pipeline(const fs::path& dir, int server_ranks) {
  setenv("LP_NUM_THREADS", "1", 1);
  const int bp = back_port();
  PipelineRun out;
  auto w = ChildProcess::start(wall_args(dir, bp), dir / "wall.log");
  EXPECT_TRUE(w) << (w ? "" : w.error().message);
  const auto args = server_args(dir, bp);
  auto s = ChildProcess::start(server_ranks == 1 ? args : mpi_server(dir, server_ranks, args), dir / "server.log");
  EXPECT_TRUE(s) << (s ? "" : s.error().message);
  if (!w || !s) return out;
  auto src = s->wait(60s);
  auto wrc = w->wait(30s);
  EXPECT_EQ(src, 0) << "server:\n" << tail(dir / "server.log");
  EXPECT_EQ(wrc, 0) << "wall:\n" << tail(dir / "wall.log");
  if (src != 0 || wrc != 0) return out;
  out.server = load(dir / "server.json");
  for (int r = 0; r < kNodes; ++r) out.ranks.push_back(load(dir / ("wall_rank" + std::to_string(r) + ".json")));
  out.ok = true;
  return out;
}

ImageRGBA8 read(const fs::path& p) {
  auto img = gazecast::read_png(p);
  if (!img) throw std::runtime_error(img.error().message);
  return std::move(img).value();
}

double psnr(const ImageRGBA8& a, const ImageRGBA8& b) {
  auto q = gazecast::quality::measure(a, b);
  if (!q) throw std::runtime_error(q.error().message);
  return q->psnr_db();
}

// Mean luma step between pixel columns x - 1 and x.
double column_step(const ImageRGBA8& img, int x) {
  double sum = 0;
  for (int y = 0; y < img.height; ++y) {
    const auto* l = img.at(x - 1, y);
    const auto* r = img.at(x, y);
    sum += std::abs(gazecast::quality::luma(l[0], l[1], l[2]) - gazecast::quality::luma(r[0], r[1], r[2]));
  }
  return sum / img.height;
}

// The two-rank session, run once for the tests that look at it.
class TwoServerRanks : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fresh_dir("pipeline-k2"));
    run_ = new PipelineRun(run_pipeline(*dir_, 2));
  }
  static void TearDownTestSuite() {
    delete run_;
    delete dir_;
  }
  static fs::path* dir_;
  static PipelineRun* run_;
};
fs::path* TwoServerRanks::dir_ = nullptr;
PipelineRun* TwoServerRanks::run_ = nullptr;

}  // namespace

TEST_F(TwoServerRanks, EveryFrameIsShownAndEachRankSentOnlyItsNodes) {
  ASSERT_TRUE(run_->ok);
  EXPECT_EQ(run_->server["server_ranks"], 2);
  EXPECT_EQ(run_->server["frames_sent"], kFrames);
  EXPECT_EQ(run_->server["content"]["kind"], "volume");
  // Sort-first: rank 0 node 0, rank 1 nodes 1 and 2.
  EXPECT_EQ(run_->server["ranks"][0]["nodes"], json::array({0}));
  EXPECT_EQ(run_->server["ranks"][1]["nodes"], json::array({1, 2}));
  for (const auto& f : run_->server["frames"]) {
    ASSERT_EQ(f["nodes"].size(), 3u);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(f["nodes"][static_cast<std::size_t>(k)]["node"], k);
  }
  for (const auto& stage : {"render", "readback", "convert", "encode", "send"})
    EXPECT_FALSE(run_->server["stages_ms"][stage].is_null()) << stage;
  // Balanced strips (the default): every frame, the ranks' strips tile the wall's columns in
  // rank order. Node 1 (columns 160-320, rank 1's) straddles the equal split at 240, so its
  // pixels come from both ranks: the stitched-wall tests below check that exchange.
  EXPECT_EQ(run_->server["config"]["balance"], "strips");
  for (const auto& f : run_->server["frames"]) {
    ASSERT_EQ(f["ranks"].size(), 2u);
    int x = 0;
    for (const auto& r : f["ranks"]) {
      ASSERT_TRUE(r["strip"].is_array()) << r.dump();
      EXPECT_EQ(r["strip"][0].get<int>(), x);
      x = r["strip"][1].get<int>();
    }
    EXPECT_EQ(x, kNodes * kNodeW);
  }
  // The colour conversion is timed inside each frame's encode: a real part of it, never more.
  for (const auto& f : run_->server["frames"]) {
    EXPECT_GT(f["convert_ms"].get<double>(), 0.0);
    EXPECT_LE(f["convert_ms"].get<double>(), f["encode_ms"].get<double>());
  }
  for (int r = 0; r < kNodes; ++r) {
    const json& rank = run_->ranks[static_cast<std::size_t>(r)];
    EXPECT_EQ(rank["swaps"].size(), static_cast<std::size_t>(kFrames)) << "node " << r << ":\n" << tail(*dir_ / "wall.log");
    for (std::size_t i = 0; i < rank["swaps"].size(); ++i) EXPECT_EQ(rank["swaps"][i][0], run_->ranks[0]["swaps"][i][0]);
    EXPECT_FALSE(rank["stages_ms"]["decode"].is_null());
  }
}

TEST_F(TwoServerRanks, StitchedWallMatchesTheSingleFullSizeRender) {
  ASSERT_TRUE(run_->ok);
  auto ref = client::ReferenceRenderer::create(content(), kNodes * kNodeW, kNodeH);
  ASSERT_TRUE(ref) << ref.error().message;
  int compared = 0;
  for (int f = 0; f < kFrames; ++f) {
    const fs::path p = *dir_ / "save" / ("wall_" + std::to_string(f) + ".png");
    ASSERT_TRUE(fs::exists(p)) << p;
    const ImageRGBA8 wall = read(p);
    ASSERT_EQ(wall.width, kNodes * kNodeW);
    ASSERT_EQ(wall.height, kNodeH);
    auto single = ref->render(f);
    ASSERT_TRUE(single) << single.error().message;
    // Not a blank picture: the volume covers a good part of the wall.
    double lit = 0;
    for (int y = 0; y < single->height; ++y)
      for (int x = 0; x < single->width; ++x) lit += single->at(x, y)[0] > 20 ? 1 : 0;
    EXPECT_GT(lit / (single->width * single->height), 0.1) << "frame " << f;
    const double db = psnr(wall, *single);
    std::printf("frame %d: stitched wall vs single render %.2f dB\n", f, db);
    EXPECT_GE(db, 40.0) << "frame " << f;
    // No step at the node borders: across each border the wall picture changes no more than the
    // single render does there.
    for (int b = 1; b < kNodes; ++b) {
      const int x = b * kNodeW;
      EXPECT_LE(column_step(wall, x), column_step(*single, x) + 2.0) << "frame " << f << ", border at x = " << x;
    }
    ++compared;
  }
  EXPECT_EQ(compared, kFrames);
}

TEST_F(TwoServerRanks, OneServerRankGivesTheSameWallPictures) {
  ASSERT_TRUE(run_->ok);
  const fs::path dir = fresh_dir("pipeline-k1");
  PipelineRun one = run_pipeline(dir, 1);  // no mpirun: a group of one
  ASSERT_TRUE(one.ok);
  EXPECT_EQ(one.server["server_ranks"], 1);
  for (int f = 0; f < kFrames; ++f) {
    const std::string name = "wall_" + std::to_string(f) + ".png";
    ASSERT_TRUE(fs::exists(dir / "save" / name)) << name;
    const double db = psnr(read(dir / "save" / name), read(*dir_ / "save" / name));
    std::printf("%s: 1 rank vs 2 ranks %.2f dB\n", name.c_str(), db);
    EXPECT_GE(db, 45.0) << name;
  }
}

TEST(PipelineFaults, MissingVolumeGivesOneMessageAndFailsTheJob) {
  const fs::path dir = fresh_dir("pipeline-novol");
  const std::string missing = (dir / "no-such-volume.nii.gz").string();
  auto args = server_args(dir, back_port(), {});
  set_arg(args, "--volume", missing);
  setenv("LP_NUM_THREADS", "1", 1);
  auto s = ChildProcess::start(mpi_server(dir, 2, args), dir / "server.log");
  ASSERT_TRUE(s) << s.error().message;
  const auto rc = s->wait(30s);
  ASSERT_TRUE(rc) << "the server hung:\n" << tail(dir / "server.log");
  EXPECT_NE(*rc, 0);
  const std::string log = read_all(dir / "server.log");
  std::size_t n = 0;
  for (std::size_t at = log.find(missing); at != std::string::npos; at = log.find(missing, at + 1)) ++n;
  EXPECT_EQ(n, 1u) << "the missing volume should be named once:\n" << log;
  EXPECT_FALSE(fs::exists(dir / "server.json"));
}

TEST(PipelineFaults, BrokenCameraPathNamesFileAndLine) {
  const fs::path dir = fresh_dir("pipeline-badpath");
  const fs::path path = dir / "broken.seq";
  {
    std::ofstream out(path);
    out << "gazecast-sequence 1\n"
        << "key 0 1 1 2  0 0 0  0 1 0  35\n"
        << "key 1 1 1 two  0 0 0  0 1 0  35\n";
  }
  setenv("LP_NUM_THREADS", "1", 1);
  auto s = ChildProcess::start(mpi_server(dir, 2, server_args(dir, back_port(), {"--camera", path.string()})), dir / "server.log");
  ASSERT_TRUE(s) << s.error().message;
  const auto rc = s->wait(30s);
  ASSERT_TRUE(rc) << "the server hung:\n" << tail(dir / "server.log");
  EXPECT_NE(*rc, 0);
  const std::string log = read_all(dir / "server.log");
  const std::string where = path.string() + ":3:";
  std::size_t n = 0;
  for (std::size_t at = log.find(where); at != std::string::npos; at = log.find(where, at + 1)) ++n;
  EXPECT_EQ(n, 1u) << "expected one message naming " << where << ":\n" << log;
}

TEST(PipelineFaults, KilledServerRankEndsTheJobAndTheWallKeepsItsPicture) {
  const fs::path dir = fresh_dir("pipeline-kill");
  const int bp = back_port();
  setenv("LP_NUM_THREADS", "1", 1);
  auto wall = wall_args(dir, bp, {"--idle-timeout-ms", "3000"});
  set_arg(wall, "--frames", "0");  // until idle
  auto w = ChildProcess::start(wall, dir / "wall.log");
  ASSERT_TRUE(w) << w.error().message;
  auto args = server_args(dir, bp);
  set_arg(args, "--frames", "0");  // until stopped
  auto s = ChildProcess::start(mpi_server(dir, 2, args), dir / "server.log");
  ASSERT_TRUE(s) << s.error().message;
  // Until the server streams (after the nodes' hellos), then a few frames.
  for (int i = 0; i < 400 && read_all(dir / "server.log").find("streaming") == std::string::npos; ++i)
    std::this_thread::sleep_for(50ms);
  std::this_thread::sleep_for(3s);
  std::vector<int> ranks;
  {
    std::ifstream in("/proc/" + std::to_string(s->pid()) + "/task/" + std::to_string(s->pid()) + "/children");
    for (int c; in >> c;) ranks.push_back(c);
  }
  ASSERT_EQ(ranks.size(), 2u) << "expected mpirun's children to be the server ranks";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(::kill(ranks[1], SIGKILL), 0);
  const auto rc = s->wait(20s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(rc) << "the server job did not end after a rank was killed:\n" << tail(dir / "server.log");
  EXPECT_NE(*rc, 0);
  EXPECT_LT(took, 10.0);
  // The wall notices the silence, keeps its last picture, reports the outage and ends when idle.
  const auto wrc = w->wait(30s);
  ASSERT_TRUE(wrc) << tail(dir / "wall.log");
  EXPECT_EQ(*wrc, 0) << tail(dir / "wall.log");
  for (int r = 0; r < kNodes; ++r) {
    const json rank = load(dir / ("wall_rank" + std::to_string(r) + ".json"));
    EXPECT_GT(rank["swaps"].size(), 0u) << "node " << r;
    ASSERT_GE(rank["outages"].size(), 1u) << "node " << r;
    EXPECT_TRUE(rank["outages"].back()["to_us"].is_null()) << "node " << r << ": the outage should still be open";
  }
  EXPECT_NE(read_all(dir / "wall.log").find("keeping the last picture"), std::string::npos);
}
