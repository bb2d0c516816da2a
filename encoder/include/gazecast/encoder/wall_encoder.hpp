#pragma once
// The server side of one wall session: a wall frame in, one encoded frame per display node out,
// with the QP policy of the chosen mode (fixed, foveated, budgeted) applied per macroblock.
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/encoder/layout.hpp"
#include "gazecast/encoder/prefilter.hpp"
#include "gazecast/foveation/acuity_qp.hpp"
#include "gazecast/foveation/maps.hpp"

namespace gazecast::encoder {

enum class Mode {
  low,        // every macroblock at QP 51
  medium,     // QP 31
  high,       // QP 11
  foveated,   // best QP inside the foveal regions, hyperbolic fall-off to the worst outside
  budgeted,   // per-tile base QP chosen under a Mb/s cap (greedy multiple-choice knapsack),
              // foveal offsets on top
};
// Budgeted mode, per frame: every tile starts at the worst choice; then the upgrade with the
// largest predicted distortion drop per predicted extra bit is taken while the plan fits the
// frame's budget = safety * min(cap / fps, cap - bits of the previous fps-1 frames). Predicted
// bits of a macroblock at QP q: k_node * (1 + mean |luma gradient|) * 2^((31 - q) / 6), with
// k_node refitted after every frame from the bits the node really took (separately for IDR and
// P frames); predicted distortion: min(Qstep(q)^2 / 12, luma variance). Macroblocks inside
// foveal regions take min(tile QP, foveal QP); if even the all-worst plan does not fit, the
// foveal best QP is raised step by step.
const char* to_string(Mode m);
bool parse_mode(std::string_view text, Mode& out);
inline constexpr Mode kAllModes[] = {Mode::low, Mode::medium, Mode::high, Mode::foveated, Mode::budgeted};
// The fixed modes' QP (51 / 31 / 11 as in the thesis); foveated and budgeted: the worst QP.
int fixed_qp(Mode m);

struct BudgetParams {
  double cap_mbps = 100;  // all nodes together, never to be exceeded over any 1-s window
  // Base-QP choices per tile, the knapsack's items (worst first).
  std::vector<int> tile_qps = {51, 41, 31, 21};
  int tile_px = 128;      // square tiles of this many pixels (a multiple of 16)
  // Fraction of the per-frame share of the cap that the knapsack may plan for (prediction
  // errors need the rest).
  double safety = 0.8;
};

// Where the foveated and budgeted modes' foveal QPs come from.
enum class Regions {
  thesis,  // the thesis' 50 x 50 deg region per user, best QP in its core, hyperbolic fall-off
  acuity,  // foveation::acuity_qp_map: the coarsest QP no viewer resolves, from eye, gaze and acuity
};
const char* to_string(Regions r);
bool parse_regions(std::string_view text, Regions& out);

// Progressive refinement of still pictures (foveated mode): while a node's source picture is
// byte-identical to the previous frame's, every frame lowers each macroblock's QP by `step`
// below its foveated QP, down to `target_qp` (macroblocks already finer keep theirs): those near
// the viewers' foveae, already fine, arrive first, the periphery last. A changed picture starts
// again from the foveated map.
struct RefineParams {
  bool enabled = false;
  int target_qp = 31;  // fixed medium's QP
  int step = 4;        // QP per frame
};

struct SessionConfig {
  Mode mode = Mode::foveated;
  int fps = 60;
  // foveated and budgeted: QP inside the foveal core and its fall-off to the worst QP.
  // Defaults tuned with gazecast-bench stream (docs/benchmarks/stream.md): the core is the central
  // ~5 deg (0.1 of a 50 deg region), steep fall-off; best 29 keeps the central 5 deg above fixed
  // medium while the whole stream stays under 1.5x fixed low, also in short (20-frame) runs.
  foveation::QpMapParams fovea{.best_qp = 29, .worst_qp = 51, .core_radius = 0.1, .falloff = 0.08};
  BudgetParams budget;
  Regions regions = Regions::thesis;
  // Regions::acuity: bounds and model; best_qp 0 lets the measured relation decide alone.
  foveation::AcuityQpParams acuity;
  RefineParams refine;
  // Regions::acuity (foveated and budgeted): the foveation prefilter low-passes every macroblock
  // to the finest detail any viewer resolves there (same acuity model and pixel angle as the QP
  // map, fovea untouched) before x264 sees it; on by default, prefilter.enabled = false turns it
  // off. Refinement of a still picture encodes it unfiltered from the first still frame on.
  PrefilterParams prefilter;
  // Fixed modes (low, medium, high): this QP for every macroblock instead of the mode's own
  // (gazecast-server --mode fixed --qp N); -1 keeps the mode's.
  int fixed_qp_override = -1;
  // Passed to every node's encoder (width, height, fps and base_qp are set per node and mode).
  EncoderConfig encoder;
};
Status validate(const SessionConfig& config);

// What the encoder is told about the viewers each frame: the thesis regions (wall pixels,
// foveation::foveal_region of each user) and the viewers' eyes and gaze points (acuity maps).
struct Gaze {
  std::vector<foveation::PixelRect> regions;
  std::vector<foveation::Viewer> viewers;
};

// What one wall frame produced.
struct WallFrame {
  std::vector<EncodedFrame> nodes;  // layout order
  std::size_t total_bits = 0;
  // budgeted: the base QP chosen per tile of every node (row-major tiles), for reports.
  std::vector<std::vector<int>> tile_qps;
  double predicted_bits = 0;  // budgeted: what the knapsack planned for
  double budget_bits = 0;     // budgeted: the frame's budget the plan had to fit
  int fovea_best_qp = 0;      // foveated/budgeted: best QP used (budgeted may raise it under a tight cap)
  double plan_ms = 0;         // budgeted: colour conversion + prediction + knapsack, all nodes
  std::vector<int> refine_steps;  // foveated with refinement: per node, still frames so far (0: changed)
};

// Move-only: one H264Encoder per node plus the budget controller's state.
class WallEncoder {
 public:
  static Result<WallEncoder> create(const WallLayout& layout, const SessionConfig& config);
  WallEncoder(WallEncoder&&) noexcept;
  WallEncoder& operator=(WallEncoder&&) noexcept;
  WallEncoder(const WallEncoder&) = delete;
  WallEncoder& operator=(const WallEncoder&) = delete;
  ~WallEncoder();

  // Encodes one wall frame (the layout's wall size). `foveal_regions` are in wall pixels
  // (foveation::foveal_region of each head-tracked user); ignored by the fixed modes.
  Result<WallFrame> encode(const RgbaView& wall_frame, const std::vector<foveation::PixelRect>& foveal_regions);
  // Same with the viewers (needed by Regions::acuity; the thesis regions ignore them).
  Result<WallFrame> encode(const RgbaView& wall_frame, const Gaze& gaze);

  // The QP map node `node` would get for these regions in foveated mode (all worst outside them).
  foveation::QpMap foveal_qp_map(std::size_t node, const std::vector<foveation::PixelRect>& foveal_regions) const;
  // The foveal QP map of node `node` under the session's region model (before refinement).
  foveation::QpMap foveal_qp_map(std::size_t node, const Gaze& gaze) const;
  // The prefilter's levels for node `node` (before refinement); none (empty) unless the session
  // uses Regions::acuity with the prefilter on in a foveated or budgeted mode.
  std::optional<BlurMap> prefilter_map(std::size_t node, const Gaze& gaze) const;

  void request_keyframe(std::size_t node);  // one node's client lost its stream
  void request_keyframe_all();
  const WallLayout& layout() const;
  const SessionConfig& config() const;

 private:
  struct Impl;
  explicit WallEncoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gazecast::encoder
