#pragma once
// Screen-aligned level packing of a frame's cast samples for x264 (issue 16, "levels" coder).
//
// Every mask ray has a density level L (0..max_level) from the mask alone: the rays per pixel
// around its origin, rho, give L = floor(log2(1 / rho) / 2 + bias), clamped. A cell of level L
// is a 2^L x 2^L block of screen pixels on a grid aligned with the screen (cell (cx, cy) covers
// pixels [cx 2^L, (cx + 1) 2^L) x [cy 2^L, (cy + 1) 2^L)). For a mask offset (gaze_x, gaze_y) a
// cast ray at screen pixel (sx, sy) goes into cell (sx >> L, sy >> L) of its level. Each level
// is a window of cells, a screen-aligned sub-picture whose size is fixed by the mask and whose
// place on the screen follows the mask offset, and the windows are tiled into one picture. So the
// camera's motion on the screen is motion inside each sub-picture, which x264's P-frames predict
// with motion vectors, and a client holding the same mask derives the same assignment from the
// mask offset alone. Rays of one level that meet in one cell share it (the server writes their
// mean; the client gives each the cell's colour). Cells no ray fills are filled smoothly
// (pull-push) so they cost few bits. docs/PROTOCOL.md "Level packing" is the normative text.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "gazecast/client/remote.hpp"
#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/encoder/h264_decoder.hpp"
#include "gazecast/encoder/h264_encoder.hpp"
#include "gazecast/foveation/maps.hpp"
#include "gazecast/stippling/mask.hpp"

namespace gazecast::client {

struct LevelLayoutOptions {
  int max_level = 4;        // coarsest cells 16x16 px
  double bias = 0.0;        // added to log2(1/rho)/2 before the floor: > 0 coarser cells (more sharing)
  int density_block = 8;    // density: rays counted in blocks of this many mask pixels ...
  int density_reach = 2;    // ... over (2 reach + 1)^2 blocks around a ray's block
};

struct LevelWindow {
  int level = 0;
  int cells_w = 0, cells_h = 0;  // the window's size in cells (fixed by the mask)
  int pic_x = 0, pic_y = 0;      // its top-left in the packed picture (multiples of 16)
  int ext_x0 = 0, ext_y0 = 0;    // extent of the level's rays relative to the mask centre (pixels)
};

// Where each cast ray of a frame goes: its packed pixel, in cast order.
struct LevelAssignment {
  int gaze_x = 0, gaze_y = 0;
  std::vector<std::array<int, 2>> origin;  // per level: the window's first cell on the screen
  std::vector<std::uint32_t> rays;         // the cast rays' mask indices (rays_on_screen)
  std::vector<std::uint32_t> pixel;        // per cast ray: y * picture_width + x
  std::size_t shared = 0;                  // cast rays that share their cell with an earlier ray
};

class LevelLayout {
 public:
  static Result<LevelLayout> create(const stippling::SamplingMask& mask, const LevelLayoutOptions& options = {});

  int picture_width() const { return pic_w_; }
  int picture_height() const { return pic_h_; }
  const std::vector<LevelWindow>& windows() const { return windows_; }
  int level_of(std::uint32_t ray) const { return level_[ray]; }
  // The cast rays (rays_on_screen order) for a mask offset and their packed pixels.
  LevelAssignment assign(int gaze_x, int gaze_y) const;
  // The screen pixel at the centre of packed pixel (x, y), or nullopt outside every window.
  std::optional<std::array<double, 3>> screen_of(const LevelAssignment& a, int x, int y) const;  // {sx, sy, cell px}
  // Which window holds packed pixel (x, y) (-1: none).
  int window_at(int x, int y) const;

 private:
  const stippling::SamplingMask* mask_ = nullptr;
  std::vector<std::uint8_t> level_;
  std::vector<LevelWindow> windows_;
  int pic_w_ = 0, pic_h_ = 0;
};

// The encoder's fill (LevelSamplesCoder::encode since session 9): a pull-push (averages of the
// written pixels over a pyramid, pushed back down with bilinear interpolation, within each
// window's tile, the window rounded up to 16 x 16, separately) in 8.8 fixed point, from the cells' integer colour sums straight into the RGBA8 picture. A written
// cell becomes its rays' mean rounded half up ((2 sum + n) / 2n: what the float packing's
// rounding gave); the pyramid's levels hold the mean of the written cells below them, rounded
// to 1/256; an empty cell is the bilinear blend (weights in quarters) of the coarser level around
// its centre, rounded to 1/256, and in the picture rounded half up to an integer. Within 1 of
// the float fill it replaced (kept as the tests' reference) wherever that fill is exact to 1/256
// (the float one's doubles are closer to the exact mean but cost 2-5x the time). sum: 3 per picture pixel (RGB), count: the rays per pixel.
// With outside_too the pixels outside every tile become (128, 128, 128, 255); without, they are
// left as they are (they never change, so a caller paints them once). Written pixels' opacity 255.
struct LevelFillScratch {
  struct Level {
    int w = 0, h = 0;
    std::vector<std::uint16_t> c;   // 3 per cell: the mean, 8.8 fixed point
    std::vector<std::uint32_t> wt;  // written cells of the base below
  };
  std::vector<Level> levels;
  std::vector<std::uint32_t> row;  // push: one coarser row blended vertically (3 per cell)
  std::vector<std::array<std::uint32_t, 3>> cols;  // push: per finer column {3 x0, weight of x1, 3 x1}
  std::vector<std::uint8_t> fine;                   // the picture's row of pushed colours (3 per cell)
};
void fill_level_picture(const LevelLayout& layout, std::span<const std::uint32_t> sum, std::span<const std::uint16_t> count,
                        ImageRGBA8& picture, LevelFillScratch& scratch, bool outside_too = true);

// The mask offset the server casts with: the gaze itself (hold_px 0), or held until the gaze
// leaves a circle of hold_px around it or a saccade starts, so during a fixation's drift and
// tremor every frame casts the same rays at the same screen pixels (P-frames predict them).
class MaskHold {
 public:
  explicit MaskHold(double hold_px) : hold_px_(hold_px) {}
  std::array<double, 2> apply(double gx, double gy, bool saccade);

 private:
  double hold_px_ = 0;
  bool have_ = false;
  double x_ = 0, y_ = 0;
};

// The live session's x264-levels defaults (docs/benchmarks/remote.md, "Coders"): the wall's ramp
// shape from QP 31 to 42 over 10 deg, veryfast, the mask held for 1 deg. (Session 9: QP 29-40
// before; over 120 frames it sent 1.09-1.12x foveated-h264's bits, while 31-42 sends 0.71x of
// 29-40's at 1.1 dB less foveal PSNR, still 2.6 dB above foveated-h264's, and a higher
// peripheral SSIM. QP 29-45 with one QP less per level took a quarter fewer bits at 1 dB less
// foveal PSNR, but its peripheral SSIM fell to 0.46 with the 8x8 coarse grid.)
struct LevelCoderOptions {
  LevelLayoutOptions layout;
  int best_qp = 31;          // foveal ramp (the wall's ramp shape, encoder::SessionConfig)
  int worst_qp = 42;
  double region_deg = 10;
  double level_qp_step = 0;  // QP lowered by this much per level (a coarse cell stands for more pixels)
  std::string preset = "veryfast";
  int keyframe_interval = 60;  // periodic intra refresh sweeps the picture this often (frames)
  double hold_deg = 1;         // the server's MaskHold
  int slice_max_size = 1100;   // bytes: a slice and the samples header fit one datagram
};

// What a client makes of one received x264-levels frame.
struct LevelFrame {
  std::vector<std::uint32_t> mask_colours;  // for reconstruct_samples
  bool decoded = false;   // its picture was decoded (else every ray took the previous picture's pixel)
  bool damaged = false;   // not decoded, or decoded with errors: ask for a key frame
};

// One x264 stream of level-packed samples: the server's encoder and the client's decoder (each
// side uses its half).
class LevelSamplesCoder {
 public:
  static Result<LevelSamplesCoder> create(const stippling::SamplingMask& mask, const foveation::QpMapParams& ramp_shape,
                                          const LevelCoderOptions& options);
  LevelSamplesCoder(LevelSamplesCoder&&) noexcept = default;
  LevelSamplesCoder& operator=(LevelSamplesCoder&&) noexcept = default;

  // Server: the cast colours (cast order for mask offset gaze_x/y, RGBA8 packed) coded, the QP
  // ramp centred on the true gaze (tx, ty).
  Result<encoder::EncodedFrame> encode(std::span<const std::uint32_t> cast, int gaze_x, int gaze_y, double tx, double ty);
  // Client: decoded and moved to mask order (rays not cast renderer's kSampleNotCast = not_cast;
  // opacity 255: the picture carries colour over the background).
  Result<std::vector<std::uint32_t>> decode(std::span<const std::uint8_t> annex_b, int gaze_x, int gaze_y,
                                            std::uint32_t not_cast);
  // Client: a frame as RemoteClient::receive_frame gives it, complete or at its deadline. A
  // complete frame is decoded. An incomplete one is not fed to the decoder (its slices would
  // leave the decoder's reference unlike the encoder's): every cast ray keeps the previous
  // picture's pixel under it (mask_order_samples), and so do the P-frames after it until an IDR
  // frame arrives; such frames are damaged, and the caller asks for a key frame
  // (RemoteClient::request_keyframe) so the next frame is one.
  Result<LevelFrame> decode_frame(const ReceivedFrame& frame, const ImageRGBA8* previous);
  const LevelLayout& layout() const { return layout_; }
  const LevelCoderOptions& options() const { return o_; }
  std::size_t last_shared() const { return last_shared_; }
  bool last_damaged() const { return last_damaged_; }
  // Where the last encode's or decode's time went (ms; for the benchmark's per-stage breakdown).
  struct Stages {
    double assign_ms = 0;   // the mask offset's cells (0 when the offset is the last one's)
    double pack_ms = 0;     // encode: colours into their cells; decode: cells into mask order
    double fill_ms = 0;     // encode: pull-push fill, written into the RGBA8 picture (fill_level_picture)
    double convert_ms = 0;  // encode: the QP map; decode: YUV 4:2:0 to RGBA
    double x264_ms = 0;     // libx264 / libavcodec
  };
  const Stages& last_stages() const { return stages_; }
  void request_keyframe();

 private:
  LevelSamplesCoder(LevelLayout layout, const stippling::SamplingMask& mask, foveation::QpMapParams ramp, LevelCoderOptions o,
                    encoder::H264Encoder enc, encoder::H264Decoder dec);
  LevelLayout layout_;
  const stippling::SamplingMask* mask_;
  foveation::QpMapParams ramp_;
  LevelCoderOptions o_;
  std::optional<encoder::H264Encoder> enc_;
  std::optional<encoder::H264Decoder> dec_;
  // The assignment of the last mask offset: with the mask hold the offset stays for many frames,
  // and both halves need it every frame.
  const LevelAssignment& assignment(int gaze_x, int gaze_y);
  ImageRGBA8 pic_;
  std::vector<std::uint32_t> sum_;    // 3 per picture pixel: the cast colours' sums (RGB)
  std::vector<std::uint16_t> count_;  // the rays per picture pixel
  LevelFillScratch fill_scratch_;
  std::optional<LevelAssignment> assigned_;
  Stages stages_;
  std::size_t last_shared_ = 0;
  bool last_damaged_ = false;
  bool need_idr_ = true;  // client: no IDR decoded yet, or a frame was skipped since the last one
};

}  // namespace gazecast::client
