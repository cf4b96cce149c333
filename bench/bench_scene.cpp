// uwscenesrc's renderer speed: SceneRenderer::render (the element's work minus its colour
// conversion) per environment and frame size, on frames spread over each site's whole path.
// Two runs per case:
//  - one OpenCV thread: the calling thread's CPU time per render stage (every stage's whole
//    cost is on that thread), and their sum;
//  - `threads` threads (default 2, the machine's cores): process CPU time per frame (other
//    processes on a shared machine do not count in it) and wall time per frame; then, after
//    the table, the wall time of each stage with those threads (a stage whose wall time is
//    near its one-thread CPU time does not use the other threads).
// "fps on 2 cores" = 2000 / (process CPU ms per frame with the 2 threads): what the two cores
// give when nothing else runs. Wall fps is only meaningful on a quiet machine (load printed).
// Usage: bench_scene [frames] [threads] [env...]; env: env1..env4; size 1080p and 4K unless
// UWAR_BENCH_SIZES=1080 or 4k.
#include <sys/resource.h>
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/scene/scene.hpp"

static double process_ms() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

static long minor_faults() {
  rusage u;
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

static double load_average() {
  double l = -1;
  if (FILE *f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &l) != 1) l = -1;
    std::fclose(f);
  }
  return l;
}

using uwar::scene::RenderStageTimes;

int main(int argc, char **argv) {
  const int frames = argc > 1 ? std::atoi(argv[1]) : 30;
  const int threads = argc > 2 && std::atoi(argv[2]) > 0 ? std::atoi(argv[2]) : 2;
  std::vector<std::string> envs;
  for (int i = 3; i < argc; ++i) envs.push_back(argv[i]);
  if (envs.empty()) envs = {"env1", "env2", "env3", "env4"};
  const char *sizes_env = std::getenv("UWAR_BENCH_SIZES");
  const std::string sizes = sizes_env ? sizes_env : "";
  std::vector<int> widths;
  if (sizes.empty() || sizes == "1080") widths.push_back(1920);
  if (sizes.empty() || sizes == "4k") widths.push_back(3840);

  std::printf("load average at start: %.2f\n\n", load_average());
  std::printf("| env | size | frames |");
  for (int s = 0; s < RenderStageTimes::kCount; ++s) std::printf(" %s |", RenderStageTimes::name(s));
  std::printf(" sum, 1 thread | CPU ms/frame, %d threads | fps on 2 cores | wall ms/frame | wall fps | load | page faults/frame |\n|---|---|---|",
              threads);
  for (int s = 0; s < RenderStageTimes::kCount + 8; ++s) std::printf("---|");
  std::printf("\n");
  std::vector<std::pair<std::string, RenderStageTimes>> walls;
  for (const std::string &env : envs)
    for (const int width : widths) {
      uwar::scene::SceneParams p;
      uwar::scene::apply_environment(env, p);
      const double aspect = (double) p.height / p.width;
      const int height = (int) std::lround(width * aspect);
      p.width = width;
      p.height = height;
      uwar::scene::apply_environment(env, p);  // distances for this frame size
      p.width = width;
      p.height = height;
      uwar::scene::SceneRenderer r(p);
      cv::Mat out;
      uwar::scene::FrameTruth truth;
      // Frames spread over the whole path (far, middle, near all count).
      const uint64_t total = (uint64_t) (p.path_seconds * p.fps);
      const uint64_t step = std::max<uint64_t>(1, total / frames);
      r.render(0, out, truth);  // first-touch allocations

      cv::setNumThreads(1);
      RenderStageTimes st;
      r.set_stage_times(&st);
      for (int i = 0; i < frames; ++i) r.render((uint64_t) i * step, out, truth);
      r.set_stage_times(nullptr);

      cv::setNumThreads(threads);
      r.render(0, out, truth);  // the pool's threads started
      const double load = load_average();
      const auto w0 = std::chrono::steady_clock::now();
      const double c0 = process_ms();
      const long f0 = minor_faults();
      for (int i = 0; i < frames; ++i) r.render((uint64_t) i * step, out, truth);
      const double cpu = (process_ms() - c0) / frames;
      const double faults = (double) (minor_faults() - f0) / frames;
      const double wall =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count() / frames;
      RenderStageTimes wst;
      wst.wall = true;
      r.set_stage_times(&wst);
      for (int i = 0; i < frames; ++i) r.render((uint64_t) i * step, out, truth);
      r.set_stage_times(nullptr);
      walls.emplace_back(env + " | " + std::to_string(p.width) + "x" + std::to_string(p.height), wst);

      std::printf("| %s | %dx%d | %d |", env.c_str(), p.width, p.height, frames);
      double sum = 0;
      for (int s = 0; s < RenderStageTimes::kCount; ++s) {
        std::printf(" %.1f |", st.ms[s] / st.frames);
        sum += st.ms[s] / st.frames;
      }
      std::printf(" %.1f | %.1f | %.1f | %.1f | %.1f | %.1f | %.0f |\n", sum, cpu, 2000.0 / cpu, wall, 1000.0 / wall,
                  load, faults);
      std::fflush(stdout);
    }
  std::printf("\nWall ms per stage with %d threads:\n\n| env | size |", threads);
  for (int s = 0; s < RenderStageTimes::kCount; ++s) std::printf(" %s |", RenderStageTimes::name(s));
  std::printf(" sum |\n|---|---|");
  for (int s = 0; s <= RenderStageTimes::kCount; ++s) std::printf("---|");
  std::printf("\n");
  for (const auto &[name, st] : walls) {
    std::printf("| %s |", name.c_str());
    double sum = 0;
    for (int s = 0; s < RenderStageTimes::kCount; ++s) {
      std::printf(" %.1f |", st.ms[s] / st.frames);
      sum += st.ms[s] / st.frames;
    }
    std::printf(" %.1f |\n", sum);
  }
  return 0;
}
