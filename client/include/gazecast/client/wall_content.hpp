#pragma once
// What the server shows on the wall: one picture of wall_width x wall_height pixels per frame,
// of which each server rank makes only the regions of its own display nodes (sort-first).
//
// - synthetic: gazecast::encoder's SyntheticScene (no renderer; what most tests use).
// - volume: the Vulkan raycaster. One wall camera (an orbit or a camera path, at content time
//   frame / fps, so every rank and a reference render agree on it); each node renders the
//   off-axis sub-frustum of its region (renderer::sub_frustum), so the nodes together show one
//   seamless picture; the image is read back into the node's region of the wall frame.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "gazecast/common/image.hpp"
#include "gazecast/common/result.hpp"
#include "gazecast/encoder/layout.hpp"
#include "gazecast/renderer/camera.hpp"

namespace gazecast::client {

struct ContentConfig {
  std::string kind = "synthetic";  // synthetic | volume
  // volume: a load_volume spec (file or synthetic:<kind>[:<size>]), a transfer function (preset
  // or file), the camera (orbit, or a camera path file: docs/FORMATS.md "Camera path").
  std::string volume;
  std::string transfer_function = "default";
  std::string camera = "orbit";
  double orbit_deg_per_s = 30;  // orbit: azimuth from 30 deg at this speed, elevation 20 deg
  double zoom = 1;              // orbit: distance = frame_box's (whole volume in view) / zoom
  std::string device = "auto";  // Vulkan device (renderer::ContextOptions::device)
  int fps = 60;                 // content time of frame f is f / fps
};

// Time spent making one frame's regions (all of this rank's nodes).
struct ContentTimes {
  double render_ms = 0;    // raycast (GPU timestamps when the device has them, else host time)
  double readback_ms = 0;  // the rest of the render call: copy to host memory, fence, copy out
  // render_strip: the work per column of the strip (volume samples over its rows, plus a
  // constant per ray for its set-up and empty-space jumps), the shape of its cost.
  std::vector<double> column_work;
};

class WallContent {
 public:
  virtual ~WallContent() = default;
  // Makes frame `frame` in `wall_frame` (wall size; only the regions of this rank's nodes are
  // written).
  virtual Result<ContentTimes> render(std::int64_t frame, ImageRGBA8& wall_frame) = 0;
  // Balanced strips (strips.hpp; volume content only): makes the wall's columns [x0, x1) of
  // frame `frame`, full height, in `wall_frame` - whichever nodes they belong to.
  virtual bool supports_strips() const { return false; }
  virtual Result<ContentTimes> render_strip(std::int64_t frame, int x0, int x1, ImageRGBA8& wall_frame) {
    (void)frame, (void)x0, (void)x1, (void)wall_frame;
    return Error{"this content renders whole nodes only"};
  }
  virtual nlohmann::json describe() const = 0;
};

// `nodes`: indices into layout.nodes this rank makes.
Result<std::unique_ptr<WallContent>> make_wall_content(const ContentConfig& config, const encoder::WallLayout& layout,
                                                       const std::vector<int>& nodes);

// The one camera of the wall at frame `frame`, and the transfer function in effect (camera
// paths may switch it; nullopt: the configured one).
class WallCamera {
 public:
  // `half_extent`: the volume's (renderer::Volume::half_extent), for the orbit's framing.
  static Result<WallCamera> create(const ContentConfig& config, const std::array<double, 3>& half_extent, int wall_width,
                                   int wall_height);
  renderer::Camera at(std::int64_t frame) const;
  std::optional<std::string> transfer_function_at(std::int64_t frame) const;

 private:
  struct Path;
  ContentConfig config_;
  std::array<double, 3> half_{};
  float aspect_ = 1;
  std::shared_ptr<const Path> path_;
};

// Frame `frame` of the volume content rendered once at the full wall size by one plain camera
// (no sub-frusta), for comparing the stitched wall picture against (tests, bench wall).
class ReferenceRenderer {
 public:
  static Result<ReferenceRenderer> create(const ContentConfig& config, int wall_width, int wall_height);
  ReferenceRenderer(ReferenceRenderer&&) noexcept;
  ReferenceRenderer& operator=(ReferenceRenderer&&) noexcept;
  ~ReferenceRenderer();
  Result<ImageRGBA8> render(std::int64_t frame);

 private:
  struct Impl;
  explicit ReferenceRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gazecast::client
