// uwtrack's board acquisition on a site's approach (docs/uwtrack.md, "Acquisition"): renders
// the first frames of a uwscenesrc environment (10 s path, as track_eval.py), runs uwaruco
// at its defaults (the detector upstream) and MarkerTracker with the acquisition at its
// defaults, and prints per frame the thread-CPU time of the tracker (the search included),
// the board markers it outputs (true / false against the truth) and whether it searched.
//   bench_acquire ENV FRAMES [tc=2] [side=480] [every=1] [min=3] [retry=1]
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "thread_time.hpp"
#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/tracker.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/imgproc/gray.hpp"
#include "uwar/scene/scene.hpp"

int main(int argc, char **argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bench_acquire ENV FRAMES [key=value ...]\n");
    return 2;
  }
  cv::setNumThreads(0);
  const std::string env = argv[1];
  const int frames = std::atoi(argv[2]);
  uwar::detect::TrackerParams tp;
  bool acquire = true, probe_on = false;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    const auto eq = a.find('=');
    const std::string k = a.substr(0, eq);
    const double v = std::atof(a.substr(eq + 1).c_str());
    if (k == "acquire") acquire = v != 0;
    else if (k == "probe") probe_on = v != 0;
    else if (k == "every") tp.acquire_every = (int) v;
    else if (k == "min") tp.acquire_min = (int) v;
    else if (k == "tol") tp.acquire_tolerance = v;
    else if (k == "tc") tp.acquire_threshold_constant = v;
    else if (k == "scale") tp.acquire_search_scale = v;
    else if (k == "noise") tp.acquire_noise_threshold = v;
    else if (k == "blur") tp.acquire_blur = (int) v;
    else if (k == "tx") tp.acquire_tiles_x = (int) v;
    else if (k == "ty") tp.acquire_tiles_y = (int) v;
    else if (k == "ov") tp.acquire_overlap = v;
    else if (k == "retry") tp.acquire_retry = v != 0;
    else if (k == "windows") {
      tp.acquire_windows.clear();
      for (const char *c = a.c_str() + eq + 1; *c;) {
        tp.acquire_windows.push_back(std::atoi(c));
        while (*c && *c != ',') ++c;
        if (*c) ++c;
      }
    }
    else {
      std::fprintf(stderr, "unknown %s\n", k.c_str());
      return 2;
    }
  }
  uwar::scene::SceneParams sp;
  uwar::scene::apply_environment(env, sp);
  sp.path_seconds = 10;
  uwar::scene::SceneRenderer renderer(sp);
  const std::string target = sp.target;
  auto board = uwar::detect::named_board(target, "");
  auto dict = uwar::detect::aruco_dictionary(sp.dictionary);
  auto book = uwar::detect::Codebook::resolve(sp.dictionary, "");
  uwar::detect::UwArucoDetector upstream(dict, {});
  uwar::detect::MarkerTracker tracker(tp, book, board);
  if (acquire) tracker.set_default_acquirer(dict);
  // The acquirer's parts timed apart (probe=1): the search and the second look.
  uwar::detect::UwArucoParams ap;
  ap.threshold_constant = tp.acquire_threshold_constant;
  ap.max_search_side = (int) (tp.acquire_search_scale * 1920);
  ap.threshold_windows = tp.acquire_windows;
  ap.feedback = false;
  ap.fixed_noise_threshold = tp.acquire_noise_threshold;
  ap.search_blur = tp.acquire_blur;
  uwar::detect::UwArucoDetector probe(dict, ap);
  uwar::detect::RejectedRetry probe_retry(book);
  uwar::Markers probed;
  double probe_search = 0, probe_retry_ms = 0;
  size_t probe_rejected = 0;
  cv::Mat bgr, gray;
  uwar::scene::FrameTruth truth;
  uwar::Markers markers;
  double total = 0, worst = 0;
  int searched = 0, good_frames = 0;
  for (int f = 0; f < frames; ++f) {
    renderer.render((uint64_t) f, bgr, truth, false);
    uwar::imgproc::PackedLayout bgr_layout{3, 2, 1, 0};
    uwar::imgproc::packed_to_gray(bgr, bgr_layout, gray);
    if (probe_on) {
      probe.reset();
      const double p0 = thread_ms();
      probe.detect(gray, probed);
      const double p1 = thread_ms();
      probe_retry.retry(gray, probe.rejected(), probed);
      probe_search += p1 - p0;
      probe_retry_ms += thread_ms() - p1;
      probe_rejected += probe.rejected().size();
    }
    markers.clear();
    upstream.detect(gray, markers);
    const int up = (int) markers.size();
    const double t0 = thread_ms();
    tracker.update(gray, upstream.rejected(), markers);
    const double ms = thread_ms() - t0;
    total += ms;
    worst = std::max(worst, ms);
    searched += tracker.stats().searched;
    int tp_n = 0, fp_n = 0;
    for (const auto &m : markers) {
      bool ok = false;
      for (const auto &t : truth.markers) {
        if (t.id != m.id) continue;
        double e = 0;
        for (int k = 0; k < 4; ++k) e = std::max(e, (double) cv::norm(t.corners[k] - m.corners[k]));
        ok = ok || e < 0.2 * cv::norm(t.corners[0] - t.corners[1]) + 2;
      }
      (ok ? tp_n : fp_n)++;
    }
    good_frames += tp_n > 0;
    std::printf("frame %3d  upstream %d  out %d true / %d false  %s %6.2f ms  acquired %d\n", f, up, tp_n, fp_n,
                tracker.stats().searched ? "S" : "-", ms, tracker.stats().acquired);
  }
  std::printf("mean %.2f ms, worst %.2f ms, searched %d of %d, frames with a true marker %d\n", total / frames, worst,
              searched, frames, good_frames);
  if (probe_on)
    std::printf("probe: search %.2f ms, second look %.2f ms a frame, %.1f rejected candidates a frame\n",
                probe_search / frames, probe_retry_ms / frames, (double) probe_rejected / frames);
  return 0;
}
