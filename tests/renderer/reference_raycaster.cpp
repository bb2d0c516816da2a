#include "reference_raycaster.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace gazecast::renderer::testing {
namespace {

using D3 = std::array<double, 3>;

struct Sampler {
  const Volume& v;
  // Trilinear, clamp-to-edge, on normalized values (the linear value map commutes with it).
  double operator()(D3 tc) const {
    double acc = 0;
    int i0[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
      double x = std::clamp(tc[a], 0.0, 1.0) * v.dims[a] - 0.5;
      double fl = std::floor(x);
      i0[a] = static_cast<int>(fl);
      f[a] = x - fl;
    }
    for (int dz = 0; dz < 2; ++dz)
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
          int x = std::clamp(i0[0] + dx, 0, v.dims[0] - 1);
          int y = std::clamp(i0[1] + dy, 0, v.dims[1] - 1);
          int z = std::clamp(i0[2] + dz, 0, v.dims[2] - 1);
          double w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
          acc += w * v.normalized(x, y, z);
        }
    return std::clamp(acc, 0.0, 1.0);
  }
};

bool box_interval(const Volume& v, const Camera& cam, D3 dir, double& t_near, double& t_far) {
  auto h = v.half_extent();
  Vec3f e = cam.eye();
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

D3 direction(const Camera& cam, double px, double py, int width, int height) {
  Vec3f d = cam.ray_direction(static_cast<float>(px), static_cast<float>(py), width, height);
  return {d[0], d[1], d[2]};
}

}  // namespace

double path_length_in_box(const Volume& v, const Camera& cam, double px, double py, int width, int height) {
  double tn = 0, tf = 0;
  if (!box_interval(v, cam, direction(cam, px, py, width, height), tn, tf)) return 0;
  return tf - tn;
}

std::array<double, 4> reference_ray(const Volume& v, const TransferFunction& tf, const Camera& cam, double px,
                                    double py, int width, int height, const RenderOptions& o, double step_factor) {
  auto table = tf.table();
  Sampler sample{v};
  D3 dir = direction(cam, px, py, width, height);
  double tn = 0, tfar = 0;
  double acc[4] = {0, 0, 0, 0};
  if (box_interval(v, cam, dir, tn, tfar)) {
    auto h = v.half_extent();
    Vec3f e = cam.eye();
    double base = 0.5 * v.min_voxel_world();
    double step = base * o.step_scale * step_factor;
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
        D3 g{};
        for (int ax = 0; ax < 3; ++ax) {
          D3 p = tc, m = tc;
          p[ax] += 1.0 / v.dims[ax];
          m[ax] -= 1.0 / v.dims[ax];
          g[ax] = sample(p) - sample(m);
        }
        if (g[0] * g[0] + g[1] * g[1] + g[2] * g[2] > 1e-8) {
          D3 n;
          for (int ax = 0; ax < 3; ++ax) n[ax] = g[ax] / (2 * h[ax] / v.dims[ax]);
          double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          double ndl = std::fabs((n[0] * dir[0] + n[1] * dir[1] + n[2] * dir[2]) / len);
          for (double& ch : rgb) {
            ch = ch * (o.phong.ambient + o.phong.diffuse * ndl) + o.phong.specular * std::pow(ndl, o.phong.shininess);
          }
        }
      }
      for (int ch = 0; ch < 3; ++ch) acc[ch] += (1 - acc[3]) * a * rgb[ch];
      acc[3] += (1 - acc[3]) * a;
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
