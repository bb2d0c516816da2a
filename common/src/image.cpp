#include "gazecast/common/image.hpp"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <memory>

#include "gazecast/common/files.hpp"

namespace gazecast {

namespace {
void png_append(png_structp png, png_bytep data, png_size_t length) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + length);
}
void png_noop_flush(png_structp) {}

struct PngReadSource {
  const std::vector<std::uint8_t>* bytes;
  std::size_t offset;
};
void png_read_bytes(png_structp png, png_bytep data, png_size_t length) {
  auto* src = static_cast<PngReadSource*>(png_get_io_ptr(png));
  if (src->offset + length > src->bytes->size()) png_error(png, "truncated PNG");
  std::copy_n(src->bytes->data() + src->offset, length, data);
  src->offset += length;
}
}  // namespace

Status write_png(const std::filesystem::path& path, const ImageRGBA8& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * image.height * 4) {
    return Error{path.string() + ": image has inconsistent size"};
  }
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    return Error{path.string() + ": libpng could not start"};
  }
  std::vector<std::uint8_t> encoded;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return Error{path.string() + ": PNG encoding failed"};
  }
  png_set_write_fn(png, &encoded, png_append, png_noop_flush);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGBA, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);  // previews and frames: speed matters more than bytes
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y) {
    png_write_row(png, const_cast<png_bytep>(image.at(0, y)));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return write_file_atomic(path, encoded);
}

Result<ImageRGBA8> read_png(const std::filesystem::path& path) {
  auto bytes = read_file(path);
  if (!bytes) return bytes.error();
  if (bytes->size() < 8 || png_sig_cmp(bytes->data(), 0, 8) != 0) {
    return Error{path.string() + ": not a PNG file"};
  }
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_read_struct(&png, &info, nullptr);
    return Error{path.string() + ": libpng could not start"};
  }
  ImageRGBA8 image;
  PngReadSource src{&*bytes, 0};
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return Error{path.string() + ": corrupt or truncated PNG"};
  }
  png_set_read_fn(png, &src, png_read_bytes);
  png_read_info(png, info);
  png_set_expand(png);
  png_set_strip_16(png);
  png_set_gray_to_rgb(png);
  png_set_add_alpha(png, 0xff, PNG_FILLER_AFTER);
  png_read_update_info(png, info);
  image = ImageRGBA8(static_cast<int>(png_get_image_width(png, info)),
                     static_cast<int>(png_get_image_height(png, info)));
  for (int y = 0; y < image.height; ++y) png_read_row(png, image.at(0, y), nullptr);
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return image;
}

void colormap_viridis(double t, std::uint8_t rgb[3]) {
  // Five anchor colours of viridis, linearly interpolated: close enough for previews.
  static constexpr std::array<std::array<double, 3>, 5> k{{{68, 1, 84}, {59, 82, 139}, {33, 145, 140},
                                                          {94, 201, 98}, {253, 231, 37}}};
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 4.0;
  int i = std::min(3, static_cast<int>(t));
  double f = t - i;
  for (int c = 0; c < 3; ++c) rgb[c] = static_cast<std::uint8_t>(std::lround(k[i][c] * (1 - f) + k[i + 1][c] * f));
}

}  // namespace gazecast
