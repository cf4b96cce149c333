// uwscenesrc's renderer speed: frames per second of SceneRenderer::render (the element's work
// minus its colour conversion) per environment and frame size, wall clock and process CPU time
// (other processes on a shared machine do not count in the CPU time).
// Usage: bench_scene [frames] [threads] [env...]; threads 0 = OpenCV's default.
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/scene/scene.hpp"

static double process_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

int main(int argc, char **argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 60;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 0;
  std::vector<std::string> envs;
  for (int i = 3; i < argc; ++i) envs.push_back(argv[i]);
  if (envs.empty()) envs = {"env1", "env2", "env3", "env4"};
  if (threads > 0) cv::setNumThreads(threads);
  std::printf("| env | size | threads | frames | fps (wall) | ms/frame wall | CPU ms/frame |\n|---|---|---|---|---|---|---|\n");
  for (const std::string &env : envs)
    for (const cv::Size sz : {cv::Size(1920, 1080), cv::Size(3840, 2160)}) {
      uwar::scene::SceneParams p;
      uwar::scene::apply_environment(env, p);
      const double aspect = (double) p.height / p.width;
      p.width = sz.width;
      p.height = env == "env3" ? (int) std::lround(sz.width * aspect) : sz.height;
      uwar::scene::apply_environment(env, p);  // distances for the preset's frame...
      p.width = sz.width;
      p.height = env == "env3" ? (int) std::lround(sz.width * aspect) : sz.height;
      uwar::scene::SceneRenderer r(p);
      cv::Mat out;
      uwar::scene::FrameTruth truth;
      // Frames spread over the whole path (far, middle, near all count).
      const uint64_t step = std::max<uint64_t>(1, (uint64_t) (p.path_seconds * p.fps / frames));
      r.render(0, out, truth);  // first-touch allocations
      const auto w0 = std::chrono::steady_clock::now();
      const double c0 = process_ms();
      for (int i = 0; i < frames; ++i) r.render((uint64_t) i * step, out, truth);
      const double cpu = process_ms() - c0;
      const double wall =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
      std::printf("| %s | %dx%d | %d | %d | %.1f | %.1f | %.1f |\n", env.c_str(), p.width, p.height,
                  cv::getNumThreads(), frames, 1000.0 * frames / wall, wall / frames, cpu / frames);
      std::fflush(stdout);
    }
  return 0;
}
