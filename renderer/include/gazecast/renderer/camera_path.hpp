#pragma once
// Camera paths / interaction sequences (issue 15; docs/FORMATS.md "Camera path"): timed key
// frames of eye, target, up and vertical field of view, each optionally switching the transfer
// function, in a small line-oriented text file. gazecast-view records them
// (--record-sequence), gazecast-bench adapt replays them, gazecast-server flies them (--camera).
//
// Between key frames the camera moves like an orbit (arcball) camera, not along a straight
// line: the target, field of view and up vector are interpolated linearly (up renormalised),
// and the eye *relative to the target* in spherical coordinates - distance linearly (a zoom),
// azimuth the shorter way round and elevation linearly (a rotation about the target). A
// straight-line eye could cut through the volume between two views on opposite sides; this
// never comes closer to the target than the nearer key. Transfer-function switches are steps:
// the function in effect at time t is the one named by the latest key at or before t.
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gazecast/common/result.hpp"
#include "gazecast/renderer/camera.hpp"

namespace gazecast::renderer {

struct CameraKey {
  double time_s = 0;
  Vec3f eye{0, 0, 2.5f};
  Vec3f target{0, 0, 0};
  Vec3f up{0, 1, 0};
  float fov_y_deg = 35.0f;
  // A preset name or a transfer-function file; empty: no switch at this key. Relative file
  // paths are resolved against the sequence file's folder when it is read.
  std::string transfer_function;
};

struct CameraPath {
  std::string volume;            // optional hint: the data set it was made for (load_volume spec)
  std::vector<CameraKey> keys;   // strictly increasing times, first at >= 0

  double duration_s() const { return keys.empty() ? 0.0 : keys.back().time_s; }
  // The camera at time t (clamped to the first / last key). Needs at least one key.
  Camera camera_at(double t) const;
  // The transfer function in effect at time t: the latest switch at or before t (nullopt when
  // none has happened yet, i.e. keep the caller's).
  std::optional<std::string> transfer_function_at(double t) const;
  // Index (into keys) of the latest switch at or before t, or -1: a change of this index
  // between two frames is a transfer-function change.
  int transfer_function_key_at(double t) const;
  Status validate() const;
};

// An orbit camera from eye / target / up / field of view (eye must differ from target).
Camera camera_from_look_at(const Vec3f& eye, const Vec3f& target, const Vec3f& up, float fov_y_deg);
// The key frame that reproduces a camera (no transfer-function switch).
CameraKey key_from_camera(double time_s, const Camera& camera);

// `origin` names the text in messages ("file.seq"); `base_dir` resolves relative
// transfer-function paths (empty: leave them as written). Every error reads
// "<origin>:<line>: <what>".
Result<CameraPath> parse_camera_path(std::string_view text, const std::string& origin,
                                     const std::filesystem::path& base_dir = {});
Result<CameraPath> load_camera_path(const std::filesystem::path& path);
std::string to_text(const CameraPath& path);
// Atomic (temporary file + rename): a failed write leaves no half file.
Status save_camera_path(const std::filesystem::path& path, const CameraPath& camera_path);

}  // namespace gazecast::renderer
