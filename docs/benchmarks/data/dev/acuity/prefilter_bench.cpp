// Micro-benchmark of the prefilter on the 1080p speed test's map (not part of the repo).
#include <chrono>
#include <cstdio>
#include <cstdint>
#include <algorithm>
#include <vector>
#include "gazecast/encoder/frame.hpp"
#include "gazecast/encoder/prefilter.hpp"
#include "gazecast/encoder/synthetic.hpp"
#include "gazecast/foveation/acuity_qp.hpp"
using namespace gazecast;
using namespace gazecast::encoder;
int main(int argc, char** argv) {
  const int w = 1920, h = 1080;
  int frames = argc > 1 ? atoi(argv[1]) : 60;
  int threads = argc > 2 ? atoi(argv[2]) : 0;
  SyntheticScene scene(2048, 12);
  std::vector<Yuv420Image> pics;
  for (int i = 0; i < 8; ++i) { ImageRGBA8 im; scene.render(i, 60, w, h, im, 240.0); pics.push_back(rgba_to_yuv420(RgbaView::of(im)).value()); }
  const foveation::Wall part{.width_px = w, .height_px = h, .width_m = w * 6.0 / 10800, .height_m = h * 2.25 / 4096};
  const std::vector<foveation::Viewer> viewer{{{part.width_m / 2, part.height_m / 2, 2.0}, {part.width_m / 2, part.height_m / 2, 0}}};
  foveation::AcuityQpParams aq;
  PrefilterParams pp;
  const BlurMap blur = blur_map(foveation::acuity_detail_map(part, 0, 0, w, h, viewer, aq.acuity, pp.fovea_deg), pp);
  Prefilter pf;
  std::vector<double> ms;
  std::uint64_t hash = 1469598103934665603ull;
  for (int i = 0; i < frames; ++i) {
    Yuv420Image img = pics[i % pics.size()];
    auto t0 = std::chrono::steady_clock::now();
    pf.apply(img, blur, threads);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (i < (int)pics.size()) for (auto* p : {&img.y, &img.u, &img.v}) for (auto v : *p) hash = (hash ^ v) * 1099511628211ull;
  }
  std::sort(ms.begin(), ms.end());
  double sum = 0; for (double m : ms) sum += m;
  printf("threads %d frames %d min %.2f median %.2f p95 %.2f mean %.2f hash %016llx\n", threads, frames, ms[0], ms[ms.size()/2], ms[ms.size()*95/100], sum/ms.size(), (unsigned long long)hash);
}
