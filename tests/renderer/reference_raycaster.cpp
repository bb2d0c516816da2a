#include "reference_raycaster.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <type_traits>

namespace gazecast::renderer::testing {
namespace {

using D3 = std::array<double, 3>;

struct Sampler {
  const Volume& v;
  struct Corners {
    int i0[3];
    double f[3];
  };
  Corners corners(D3 tc) const {
    Corners c;
    for (int a = 0; a < 3; ++a) {
      double x = std::clamp(tc[a], 0.0, 1.0) * v.dims[a] - 0.5;
      double fl = std::floor(x);
      c.i0[a] = static_cast<int>(fl);
      c.f[a] = x - fl;
    }
    return c;
  }
  // Trilinear, clamp-to-edge, of a per-voxel quantity (voxel -> value).
  template <class F>
  auto blend(D3 tc, F&& at) const {
    Corners c = corners(tc);
    decltype(at(0, 0, 0)) acc{};
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          int x = std::clamp(c.i0[0] + dx, 0, v.dims[0] - 1);
          int y = std::clamp(c.i0[1] + dy, 0, v.dims[1] - 1);
          int z = std::clamp(c.i0[2] + dz, 0, v.dims[2] - 1);
          double w = (dx ? c.f[0] : 1 - c.f[0]) * (dy ? c.f[1] : 1 - c.f[1]) * (dz ? c.f[2] : 1 - c.f[2]);
          auto val = at(x, y, z);
          if constexpr (std::is_same_v<decltype(val), double>) {
            acc += w * val;
          } else {
            for (std::size_t k = 0; k < val.size(); ++k) acc[k] += w * val[k];
          }
        }
    return acc;
  }
  // The scalar on normalized values (the linear value map commutes with the filter).
  double operator()(D3 tc) const {
    return std::clamp(blend(tc, [&](int x, int y, int z) { return v.normalized(x, y, z); }), 0.0, 1.0);
  }
  // A voxel's gradient as the volume texture stores it: central differences of normalized
  // values (clamped at the edges), divided by the voxel's world size per axis, as a unit vector
  // quantized to q = round(n * 127) + 128 (16-bit texels for wider volumes: * 32767 + 32768),
  // all q = zero where the squared differences are <= 1e-8; returned as q / (2^bits - 1).
  D3 voxel_normal(int x, int y, int z) const {
    const bool wide = v.format != VoxelFormat::u8;
    const double qmax = wide ? 65535.0 : 255.0, qscale = wide ? 32767.0 : 127.0, qzero = wide ? 32768.0 : 128.0;
    auto h = v.half_extent();
    int p[3] = {x, y, z};
    D3 d{};
    for (int a = 0; a < 3; ++a) {
      int hi[3] = {p[0], p[1], p[2]}, lo[3] = {p[0], p[1], p[2]};
      hi[a] = std::min(p[a] + 1, v.dims[a] - 1);
      lo[a] = std::max(p[a] - 1, 0);
      d[a] = v.normalized(hi[0], hi[1], hi[2]) - v.normalized(lo[0], lo[1], lo[2]);
    }
    D3 q{qzero, qzero, qzero};
    if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > 1e-8) {
      D3 g;
      for (int a = 0; a < 3; ++a) g[a] = d[a] * v.dims[a] / (2 * h[a]);
      double len = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
      for (int a = 0; a < 3; ++a) q[a] = std::round(g[a] / len * qscale) + qzero;
    }
    return {q[0] / qmax, q[1] / qmax, q[2] / qmax};
  }
  // The blended gradient at tc with the encoding's zero taken off (any scale: only its direction
  // and whether it nearly vanishes matter).
  D3 gradient(D3 tc) const {
    const bool wide = v.format != VoxelFormat::u8;
    const double zero = wide ? 32768.0 / 65535.0 : 128.0 / 255.0;
    D3 g = blend(tc, [&](int x, int y, int z) { return voxel_normal(x, y, z); });
    for (double& c : g) c -= zero;
    return g;
  }
};

// The reference's own camera, derived from Camera's documented parameters only (never from
// Camera's methods): the eye is (0, 0, distance) turned by the elevation about -x (towards +y)
// and then by the azimuth about +y, around the target; a ray is the line through the
// unprojections of a pixel's near- and far-plane points by the inverse of projection * view
// (OpenGL conventions: the camera looks down its -z, NDC y up, pixel row 0 on top).
using M4 = std::array<std::array<double, 4>, 4>;
constexpr double kPi = 3.14159265358979323846;

M4 multiply(const M4& a, const M4& b) {
  M4 c{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) c[i][j] += a[i][k] * b[k][j];
  return c;
}

// Gauss-Jordan with partial pivoting; view-projection matrices are well conditioned.
M4 inverse(M4 a) {
  M4 inv{};
  for (int i = 0; i < 4; ++i) inv[i][i] = 1;
  for (int col = 0; col < 4; ++col) {
    int pivot = col;
    for (int r = col + 1; r < 4; ++r)
      if (std::fabs(a[r][col]) > std::fabs(a[pivot][col])) pivot = r;
    std::swap(a[col], a[pivot]);
    std::swap(inv[col], inv[pivot]);
    double d = a[col][col];
    for (int j = 0; j < 4; ++j) {
      a[col][j] /= d;
      inv[col][j] /= d;
    }
    for (int r = 0; r < 4; ++r) {
      if (r == col) continue;
      double f = a[r][col];
      for (int j = 0; j < 4; ++j) {
        a[r][j] -= f * a[col][j];
        inv[r][j] -= f * inv[col][j];
      }
    }
  }
  return inv;
}

D3 eye_of(const Camera& cam) {
  double el = cam.elevation_deg * kPi / 180, az = cam.azimuth_deg * kPi / 180;
  // (0, 0, d) rotated about x by -el: (0, d sin el, d cos el); then about y by az.
  D3 p{0, cam.distance * std::sin(el), cam.distance * std::cos(el)};
  D3 q{p[0] * std::cos(az) + p[2] * std::sin(az), p[1], -p[0] * std::sin(az) + p[2] * std::cos(az)};
  return {cam.target[0] + q[0], cam.target[1] + q[1], cam.target[2] + q[2]};
}

// World -> clip for a width x height image.
M4 view_projection(const Camera& cam, int width, int height) {
  D3 e = eye_of(cam);
  D3 f{cam.target[0] - e[0], cam.target[1] - e[1], cam.target[2] - e[2]};
  double fl = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
  for (double& c : f) c /= fl;
  // World up is +y, except looking (almost) straight up or down, where it is +-z.
  D3 up = std::fabs(f[1]) > 0.999 ? D3{0, 0, f[1] > 0 ? 1.0 : -1.0} : D3{0, 1, 0};
  D3 s{f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]};
  double sl = std::sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
  for (double& c : s) c /= sl;
  D3 u{s[1] * f[2] - s[2] * f[1], s[2] * f[0] - s[0] * f[2], s[0] * f[1] - s[1] * f[0]};
  M4 view{{{s[0], s[1], s[2], -(s[0] * e[0] + s[1] * e[1] + s[2] * e[2])},
           {u[0], u[1], u[2], -(u[0] * e[0] + u[1] * e[1] + u[2] * e[2])},
           {-f[0], -f[1], -f[2], f[0] * e[0] + f[1] * e[1] + f[2] * e[2]},
           {0, 0, 0, 1}}};
  double n = 0.01, fa = 100.0;
  double cot = 1.0 / std::tan(cam.fov_y_deg * kPi / 180 / 2);
  double aspect = static_cast<double>(width) / height;
  M4 proj{{{cot / aspect, 0, 0, 0},
           {0, cot, 0, 0},
           {0, 0, (fa + n) / (n - fa), 2 * fa * n / (n - fa)},
           {0, 0, -1, 0}}};
  return multiply(proj, view);
}

D3 unproject(const M4& inv, double x, double y, double z) {
  double in[4] = {x, y, z, 1}, out[4] = {0, 0, 0, 0};
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) out[i] += inv[i][k] * in[k];
  return {out[0] / out[3], out[1] / out[3], out[2] / out[3]};
}

D3 direction(const Camera& cam, double px, double py, int width, int height) {
  M4 inv = inverse(view_projection(cam, width, height));
  double x = 2 * px / width - 1, y = 1 - 2 * py / height;
  D3 a = unproject(inv, x, y, -1), b = unproject(inv, x, y, 1);
  D3 d{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  double l = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  return {d[0] / l, d[1] / l, d[2] / l};
}

bool box_interval(const Volume& v, const Camera& cam, D3 dir, double& t_near, double& t_far) {
  auto h = v.half_extent();
  D3 e = eye_of(cam);
  t_near = 0;
  t_far = std::numeric_limits<double>::max();
  for (int a = 0; a < 3; ++a) {
    double d = std::fabs(dir[a]) < 1e-12 ? 1e-12 : dir[a];
    double ta = (-h[a] - e[a]) / d, tb = (h[a] - e[a]) / d;
    t_near = std::max(t_near, std::min(ta, tb));
    t_far = std::min(t_far, std::max(ta, tb));
  }
  return t_far > t_near;
}

}  // namespace

double path_length_in_box(const Volume& v, const Camera& cam, double px, double py, int width, int height) {
  double tn = 0, tf = 0;
  if (!box_interval(v, cam, direction(cam, px, py, width, height), tn, tf)) return 0;
  return tf - tn;
}

std::array<double, 4> reference_ray(const Volume& v, const TransferFunction& tf, const Camera& cam, double px,
                                    double py, int width, int height, const RenderOptions& o, double step_value) {
  // A ray list's step value: the factor, negated for a marked ray (RenderOptions::mid_termination_alpha).
  const bool marked = step_value < 0;
  const double step_factor = std::max(std::abs(step_value), 1e-3);
  auto table = tf.table();
  Sampler sample{v};
  D3 dir = direction(cam, px, py, width, height);
  double tn = 0, tfar = 0;
  double acc[4] = {0, 0, 0, 0};
  if (box_interval(v, cam, dir, tn, tfar)) {
    auto h = v.half_extent();
    D3 e = eye_of(cam);
    double base = 0.5 * v.min_voxel_world();
    double step = base * o.step_scale * step_factor;
    const double stop_alpha = marked && o.mid_termination_alpha >= 0                 ? o.mid_termination_alpha
                              : step_factor > 1 && o.coarse_termination_alpha >= 0 ? o.coarse_termination_alpha
                                                                                  : o.termination_alpha;
    for (int k = 0;; ++k) {
      double t = tn + k * step;
      if (t >= tfar) break;
      D3 tc;
      for (int a = 0; a < 3; ++a) tc[a] = std::clamp((e[a] + t * dir[a] + h[a]) / (2 * h[a]), 0.0, 1.0);
      double s = sample(tc);
      double x = s * 255.0;
      int i = std::min(static_cast<int>(x), 254);
      double f = x - i;
      double c[4];
      for (int ch = 0; ch < 4; ++ch) c[ch] = table[i][ch] * (1 - f) + table[i + 1][ch] * f;
      if (!(c[3] > 0)) continue;
      double seg = std::min(step, tfar - t);
      double a = c[3] >= 1 ? 1.0 : 1.0 - std::pow(1.0 - c[3], seg / base);
      double rgb[3] = {c[0], c[1], c[2]};
      if (o.shading) {
        D3 g = sample.gradient(tc);
        double gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        if (gg > 1e-6) {
          double ndl = std::fabs(g[0] * dir[0] + g[1] * dir[1] + g[2] * dir[2]) / std::sqrt(gg);
          for (double& ch : rgb) {
            ch = ch * (o.phong.ambient + o.phong.diffuse * ndl) + o.phong.specular * std::pow(ndl, o.phong.shininess);
          }
        }
      }
      for (int ch = 0; ch < 3; ++ch) acc[ch] += (1 - acc[3]) * a * rgb[ch];
      acc[3] += (1 - acc[3]) * a;
      if (o.early_termination && acc[3] > stop_alpha) break;
    }
  }
  std::array<double, 4> out{};
  for (int ch = 0; ch < 3; ++ch) out[ch] = std::clamp(acc[ch] + (1 - acc[3]) * o.background[ch], 0.0, 1.0);
  out[3] = std::clamp(acc[3], 0.0, 1.0);
  return out;
}

ImageRGBA8 reference_image(const Volume& v, const TransferFunction& tf, const Camera& cam, int width, int height,
                           const RenderOptions& o) {
  ImageRGBA8 img(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      auto c = reference_ray(v, tf, cam, x + 0.5, y + 0.5, width, height, o);
      std::uint8_t* p = img.at(x, y);
      for (int ch = 0; ch < 4; ++ch) p[ch] = static_cast<std::uint8_t>(std::lround(c[ch] * 255.0));
    }
  return img;
}

double psnr(const ImageRGBA8& a, const ImageRGBA8& b) {
  double se = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    double d = static_cast<double>(a.pixels[i]) - static_cast<double>(b.pixels[i]);
    se += d * d;
  }
  double mse = se / static_cast<double>(a.pixels.size());
  if (mse == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / mse);
}

int max_channel_difference(const ImageRGBA8& a, const ImageRGBA8& b) {
  int m = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) m = std::max(m, std::abs(int(a.pixels[i]) - int(b.pixels[i])));
  return m;
}

}  // namespace gazecast::renderer::testing
