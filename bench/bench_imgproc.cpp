// ./uwar bench imgproc [repeats] [threads] (build/bench/bench_imgproc): each image operation of
// uwar-core's fast build against the OpenCV call it stands for, as the elements call them, in
// thread-CPU milliseconds per call on one thread (cv::setNumThreads(1); with threads > 1, wall
// ms), the median of the rounds, on a 1920x1080 frame made from a shared photo (../shared/data,
// else noise). The numbers behind docs/performance.md's "Image operations: fast or OpenCV".
#include <algorithm>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "thread_time.hpp"
#include "uwar/imgproc/backend.hpp"
#include "uwar/imgproc/bilateral.hpp"
#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/clahe.hpp"
#include "uwar/imgproc/contours.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/imgproc/laplacian.hpp"
#include "uwar/imgproc/pyramid.hpp"
#include "uwar/imgproc/resize.hpp"

namespace ip = uwar::imgproc;

namespace {

int g_repeats = 15;
int g_threads = 1;  // OpenCV's threads: 1 (one core against one core), or more (wall time then)

// Wall time when OpenCV runs on more threads than this one (their CPU is not this thread's).
double now_ms() { return g_threads == 1 ? thread_ms() : cv::getTickCount() * 1e3 / cv::getTickFrequency(); }

// Both sides run once per round, alternately first, so that a slow phase of a shared machine
// hits both; the medians of each side and of the rounds' ratios are printed.
void row(const char *op, const std::function<void()> &ours, const std::function<void()> &theirs) {
  ours();  // scratch sized, caches warm
  theirs();
  std::vector<double> a, b, r;
  for (int i = 0; i < g_repeats; ++i) {
    double ta = 0, tb = 0;
    for (int k = 0; k < 2; ++k) {
      const bool first_ours = (i + k) % 2 == 0;
      const double t0 = now_ms();
      (first_ours ? ours : theirs)();
      (first_ours ? ta : tb) = now_ms() - t0;
    }
    a.push_back(ta);
    b.push_back(tb);
    r.push_back(tb / ta);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  printf("| %s | %.3f | %.3f | %.2fx |\n", op, median(a), median(b), median(r));
  fflush(stdout);
}

}  // namespace

int main(int argc, char **argv) {
  g_repeats = argc > 1 ? std::max(1, atoi(argv[1])) : 15;
  g_threads = argc > 2 ? std::max(1, atoi(argv[2])) : 1;
  if (ip::kReferenceBuild) {
    fprintf(stderr, "bench_imgproc: this is the reference build (its operations are OpenCV's): nothing to compare\n");
    return 0;
  }
  cv::setNumThreads(g_threads);
  cv::Mat bgr = cv::imread("../shared/data/markers/opencv/img_00.jpg");
  if (bgr.empty()) {
    bgr.create(1080, 1920, CV_8UC3);
    cv::randu(bgr, 0, 256);
    fprintf(stderr, "bench_imgproc: ../shared/data absent: noise frames\n");
  }
  cv::resize(bgr, bgr, {1920, 1080});
  cv::Mat gray, f32, bgr_f;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  gray.convertTo(f32, CV_32F, 1 / 255.0);
  bgr.convertTo(bgr_f, CV_32FC3, 1 / 255.0);
  cv::Mat a, b, tmp;
  if (g_threads == 1)
    printf("1920x1080, one thread, thread-CPU ms per call (median of %d rounds, both sides in each)\n\n", g_repeats);
  else
    printf("1920x1080, %d OpenCV threads, wall ms per call (median of %d rounds, both sides in each)\n\n", g_threads,
           g_repeats);
  printf("| operation | uwar | OpenCV | OpenCV / uwar |\n|---|---|---|---|\n");

  // The enhancers' operations on a 1080p frame, with the elements' settings.
  ip::BilateralFilter bil;
  row("bilateralFilter 8UC1 20 / 2, in place (uwbilateral)", [&] { gray.copyTo(a); bil.apply(a, 20, 2); },
      [&] { gray.copyTo(tmp); cv::bilateralFilter(tmp, b, -1, 20, 2, cv::BORDER_REFLECT_101); });
  ip::Clahe clahe;
  auto cv_clahe = cv::createCLAHE(2.0, {8, 8});
  row("CLAHE clip 2, 8x8, in place (uwclahe)", [&] { gray.copyTo(a); clahe.apply(a, 2.0, 8, 8); },
      [&] { gray.copyTo(tmp); cv_clahe->apply(tmp, b); });
  ip::BoxMeanF32Scratch bs;
  row("boxFilter 32F 15x15 reflect (uwbcp)", [&] { ip::box_mean_f32(f32, 7, cv::BORDER_REFLECT, a, bs); },
      [&] { cv::boxFilter(f32, b, CV_32F, {15, 15}, {-1, -1}, true, cv::BORDER_REFLECT); });
  row("boxFilter 32F 61x61 reflect (uwbcp guide)", [&] { ip::box_mean_f32(f32, 30, cv::BORDER_REFLECT, a, bs); },
      [&] { cv::boxFilter(f32, b, CV_32F, {61, 61}, {-1, -1}, true, cv::BORDER_REFLECT); });
  row("Laplacian 16S ksize 1 (uwfusion)", [&] { ip::laplacian4(gray, a); },
      [&] { cv::Laplacian(gray, b, CV_16S, 1, 1, 0, cv::BORDER_REPLICATE); });
  ip::GaussianBlur blur;
  row("GaussianBlur 8UC1 sigma 0.4, in place (uwgaussian)", [&] { gray.copyTo(a); blur.apply(a, 0.4); },
      [&] { gray.copyTo(tmp); cv::GaussianBlur(tmp, tmp, cv::Size(), 0.4, 0.4, cv::BORDER_REFLECT_101); });
  row("GaussianBlur 8UC1 sigma 2.8 (uwdeblur)", [&] { blur.apply(gray, a, 2.8); },
      [&] { cv::GaussianBlur(gray, b, cv::Size(), 2.8, 2.8, cv::BORDER_REFLECT_101); });
  // uwfusion's blend reads each expanded row once: ours makes the rows one at a time (into one
  // row buffer), OpenCV the whole image.
  cv::Mat half;
  cv::pyrDown(bgr_f, half);
  std::vector<float> ring(ip::PyrUpRows::buffer_size(half)), up_row((size_t) 3 * bgr_f.cols);
  row("pyrUp 32FC3 960x540 to 1080p, row by row (uwfusion)",
      [&] {
        ip::PyrUpRows rows(half, bgr_f.size(), ring.data());
        for (int y = 0; y < bgr_f.rows; ++y) rows.row(y, up_row.data());
      },
      [&] { cv::pyrUp(half, b, bgr_f.size()); });

  // uwaruco's operations as it calls them on a 1080p frame (the contour search at 960x540, or
  // at 640x360 with max-search-side=640).
  ip::AreaResizeScratch rs;
  cv::Mat search;
  cv::resize(gray, search, {960, 540}, 0, 0, cv::INTER_AREA);
  row("resize INTER_AREA to 640x360 (uwaruco max-search-side=640)", [&] { ip::area_resize(gray, {640, 360}, a, rs); },
      [&] { cv::resize(gray, b, {640, 360}, 0, 0, cv::INTER_AREA); });
  std::vector<int> colsum;
  row("blur 8UC1 5, 21 and 35 at 960x540 replicate (uwaruco threshold)",
      [&] {
        for (int w : {5, 21, 35}) ip::box_mean(search, w, a, colsum);
      },
      [&] {
        for (int w : {5, 21, 35}) cv::blur(search, b, {w, w}, {-1, -1}, cv::BORDER_REPLICATE);
      });
  cv::Mat bin;
  cv::adaptiveThreshold(search, bin, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, 21, 4);
  cv::Mat bordered;
  ip::ContourFinder finder;
  std::vector<std::vector<cv::Point>> contours;
  row("findContours LIST NONE at 960x540 (uwaruco)",
      [&] {
        cv::copyMakeBorder(bin, bordered, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
        finder.find(bordered);
      },
      [&] {
        cv::copyMakeBorder(bin, bordered, 1, 1, 1, 1, cv::BORDER_CONSTANT, 0);
        cv::findContours(bordered, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
      });
  return 0;
}
