// Renders a fixed set of uwscenesrc frames (each site, 9 frames spread over its whole path, at
// 1080p and 2 at 4K) to lossless PNG, or compares such a set with what this build renders:
// PSNR and the largest absolute difference per frame. For checking a change to the renderer
// against the renderer before it (docs/performance.md#uwscenesrc-rendering).
// Usage: scene_frames save DIR | scene_frames compare DIR [min-psnr-db]
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "uwar/scene/scene.hpp"

namespace {

struct Shot {
  std::string env;
  cv::Size size;
  uint64_t index;
};

std::vector<Shot> shots() {
  std::vector<Shot> v;
  for (const std::string env : {"env1", "env2", "env3", "env4"}) {
    uwar::scene::SceneParams p;
    uwar::scene::apply_environment(env, p);
    const uint64_t n = (uint64_t) (p.path_seconds * p.fps);
    for (int k = 0; k <= 8; ++k) v.push_back({env, cv::Size(p.width, p.height), (n - 1) * k / 8});
    v.push_back({env, cv::Size(3840, env == "env3" ? 2880 : 2160), (n - 1) / 2});
    v.push_back({env, cv::Size(3840, env == "env3" ? 2880 : 2160), n - 1});
  }
  return v;
}

uwar::scene::SceneParams params_of(const Shot &s) {
  uwar::scene::SceneParams p;
  uwar::scene::apply_environment(s.env, p);
  p.width = s.size.width;
  p.height = s.size.height;
  uwar::scene::apply_environment(s.env, p);  // the preset's distances at this frame size
  p.width = s.size.width;
  p.height = s.size.height;
  return p;
}

}  // namespace

int main(int argc, char **argv) {
  if (argc < 3 || (std::string(argv[1]) != "save" && std::string(argv[1]) != "compare")) {
    std::fprintf(stderr, "usage: scene_frames save DIR | scene_frames compare DIR [min-psnr-db]\n");
    return 2;
  }
  const bool save = std::string(argv[1]) == "save";
  const std::string dir = argv[2];
  const double min_psnr = argc > 3 ? std::atof(argv[3]) : 40.0;
  int bad = 0;
  double worst = 1e9;
  if (!save) std::printf("| env | size | frame | PSNR dB | max abs diff | pixels > 8 off |\n|---|---|---|---|---|---|\n");
  for (const Shot &s : shots()) {
    uwar::scene::SceneRenderer r(params_of(s));
    cv::Mat out;
    uwar::scene::FrameTruth truth;
    r.render(s.index, out, truth);
    const std::string file = dir + "/" + s.env + "_" + std::to_string(s.size.width) + "x" +
                             std::to_string(s.size.height) + "_" + std::to_string(s.index) + ".png";
    if (save) {
      if (!cv::imwrite(file, out)) { std::fprintf(stderr, "cannot write %s\n", file.c_str()); return 1; }
      continue;
    }
    const cv::Mat ref = cv::imread(file, cv::IMREAD_COLOR);
    if (ref.empty() || ref.size() != out.size()) { std::fprintf(stderr, "cannot read %s\n", file.c_str()); return 1; }
    const double psnr = cv::PSNR(ref, out);
    cv::Mat diff;
    cv::absdiff(ref, out, diff);
    double mx;
    cv::minMaxLoc(diff.reshape(1), nullptr, &mx);
    const int off = cv::countNonZero(diff.reshape(1) > 8);
    worst = std::min(worst, psnr);
    bad += psnr < min_psnr;
    std::printf("| %s | %dx%d | %llu | %.1f | %.0f | %d |\n", s.env.c_str(), s.size.width, s.size.height,
                (unsigned long long) s.index, psnr, mx, off);
    std::fflush(stdout);
  }
  if (!save) std::printf("worst PSNR %.1f dB; %d frames below %.1f dB\n", worst, bad, min_psnr);
  return bad ? 1 : 0;
}
