// ./uwar bench imgproc (or build/bench/bench_imgproc [repeats]): each image operation of
// uwar-core's fast build against the OpenCV call it stands for, on one thread
// (cv::setNumThreads(1)), in thread-CPU milliseconds per call (the median of the repeats), on a
// 1920x1080 frame made from a shared photo (../shared/data, else noise). These are the numbers
// behind docs/performance.md's "Image operations: fast or OpenCV".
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
#include "uwar/imgproc/corner_subpix.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/imgproc/laplacian.hpp"
#include "uwar/imgproc/morphology.hpp"
#include "uwar/imgproc/polygon.hpp"
#include "uwar/imgproc/pyramid.hpp"
#include "uwar/imgproc/resize.hpp"

namespace ip = uwar::imgproc;

namespace {

double median_ms(int repeats, const std::function<void()> &f) {
  f();  // scratch sized, caches warm
  std::vector<double> t;
  for (int i = 0; i < repeats; ++i) {
    const double t0 = thread_ms();
    f();
    t.push_back(thread_ms() - t0);
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

void row(const char *op, double ours, double theirs) {
  printf("| %s | %.3f | %.3f | %.2fx |\n", op, ours, theirs, theirs / ours);
}

}  // namespace

int main(int argc, char **argv) {
  const int repeats = argc > 1 ? std::max(1, atoi(argv[1])) : 15;
  if (ip::kReferenceBuild) {
    fprintf(stderr, "bench_imgproc: this is the reference build (its operations are OpenCV's): nothing to compare\n");
    return 0;
  }
  cv::setNumThreads(1);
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
  printf("1920x1080, one thread, thread-CPU ms per call (median of %d)\n\n", repeats);
  printf("| operation | uwar | OpenCV | OpenCV / uwar |\n|---|---|---|---|\n");

  ip::GaussianBlur blur;
  row("GaussianBlur 8UC1 sigma 2", median_ms(repeats, [&] { blur.apply(gray, a, 2.0); }),
      median_ms(repeats, [&] { cv::GaussianBlur(gray, b, cv::Size(), 2.0, 2.0, cv::BORDER_REFLECT_101); }));
  ip::BilateralFilter bil;
  row("bilateralFilter 8UC1 20 / 2", median_ms(repeats, [&] { gray.copyTo(a); bil.apply(a, 20, 2); }),
      median_ms(repeats, [&] { cv::bilateralFilter(gray, b, -1, 20, 2, cv::BORDER_REFLECT_101); }));
  row("bilateralFilter 8UC3 d 5, 20 / 2 (uwfusion)", median_ms(repeats, [&] { bil.apply(bgr, a, 5, 20, 2); }),
      median_ms(repeats, [&] { cv::bilateralFilter(bgr, b, 5, 20, 2, cv::BORDER_REFLECT_101); }));
  ip::Clahe clahe;
  auto cv_clahe = cv::createCLAHE(2.0, {8, 8});
  row("CLAHE clip 2, 8x8", median_ms(repeats, [&] { gray.copyTo(a); clahe.apply(a, 2.0, 8, 8); }),
      median_ms(repeats, [&] { cv_clahe->apply(gray, b); }));
  std::vector<int> colsum;
  row("blur 8UC1 7x7 replicate (uwaruco threshold)", median_ms(repeats, [&] { ip::box_mean(gray, 7, a, colsum); }),
      median_ms(repeats, [&] { cv::blur(gray, b, {7, 7}, {-1, -1}, cv::BORDER_REPLICATE); }));
  ip::AreaResizeScratch rs;
  row("resize INTER_AREA to 640x360", median_ms(repeats, [&] { ip::area_resize(gray, {640, 360}, a, rs); }),
      median_ms(repeats, [&] { cv::resize(gray, b, {640, 360}, 0, 0, cv::INTER_AREA); }));
  row("resize INTER_AREA to 960x540 (halve)", median_ms(repeats, [&] { ip::halve_area(gray, a); }),
      median_ms(repeats, [&] { cv::resize(gray, b, {960, 540}, 0, 0, cv::INTER_AREA); }));
  row("erode 3x3 once", median_ms(repeats, [&] { ip::square_min(gray, 1, a, tmp); }),
      median_ms(repeats, [&] { cv::erode(gray, b, cv::Mat(), {-1, -1}, 1, cv::BORDER_REPLICATE); }));
  row("dilate 15x15 rect (uwbcp)", median_ms(repeats, [&] { ip::rect_max(gray, 15, 15, a, tmp); }),
      median_ms(repeats, [&] {
        cv::dilate(gray, b, cv::getStructuringElement(cv::MORPH_RECT, {15, 15}), {-1, -1}, 1, cv::BORDER_REPLICATE);
      }));
  ip::BoxMeanF32Scratch bs;
  row("boxFilter 32F 15x15 (uwbcp)", median_ms(repeats, [&] { ip::box_mean_f32(f32, 7, cv::BORDER_REFLECT, a, bs); }),
      median_ms(repeats, [&] { cv::boxFilter(f32, b, CV_32F, {15, 15}, {-1, -1}, true, cv::BORDER_REFLECT); }));
  row("Laplacian 16S ksize 1 (uwfusion)", median_ms(repeats, [&] { ip::laplacian4(gray, a); }),
      median_ms(repeats, [&] { cv::Laplacian(gray, b, CV_16S, 1, 1, 0, cv::BORDER_REPLICATE); }));
  std::vector<uint16_t> cs16;
  row("GaussianBlur 8UC3 5x5 (uwfusion)", median_ms(repeats, [&] { ip::gaussian5x5(bgr, a, cs16); }),
      median_ms(repeats, [&] { cv::GaussianBlur(bgr, b, {5, 5}, 0, 0, cv::BORDER_REPLICATE); }));
  ip::PyramidScratch ps;
  row("pyrDown 32FC3 (uwfusion)", median_ms(repeats, [&] { ip::pyr_down(bgr_f, a, ps); }),
      median_ms(repeats, [&] { cv::pyrDown(bgr_f, b); }));
  cv::Mat half;
  cv::pyrDown(bgr_f, half);
  row("pyrUp 32FC3 (uwfusion)", median_ms(repeats, [&] { ip::pyr_up(half, bgr_f.size(), a, ps); }),
      median_ms(repeats, [&] { cv::pyrUp(half, b, bgr_f.size()); }));
  cv::Mat bin;
  cv::adaptiveThreshold(gray, bin, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, 7, 7);
  ip::ContourFinder finder;
  std::vector<std::vector<cv::Point>> contours;
  row("findContours LIST NONE (uwaruco)", median_ms(repeats, [&] { bin.copyTo(a); finder.find(a); }),
      median_ms(repeats, [&] { cv::findContours(bin, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE); }));
  std::vector<cv::Point> poly;
  std::vector<std::pair<int, int>> stack;
  row("approxPolyDP on every contour", median_ms(repeats, [&] {
        for (const auto &c : contours)
          if (c.size() >= 16) ip::approx_closed_polygon(c, 0.03 * c.size(), poly, stack);
      }),
      median_ms(repeats, [&] {
        for (const auto &c : contours)
          if (c.size() >= 16) cv::approxPolyDP(c, poly, 0.03 * c.size(), true);
      }));
  std::vector<cv::Point2f> start;
  for (int i = 0; i < 200; ++i) start.emplace_back(100.f + 8.3f * i, 100.f + 4.1f * i);
  std::vector<cv::Point2f> c1, c2;
  std::vector<float> patch;
  const cv::TermCriteria crit(cv::TermCriteria::MAX_ITER | cv::TermCriteria::EPS, 30, 0.1);
  row("cornerSubPix 200 corners, 5x5", median_ms(repeats, [&] { c1 = start; ip::corner_subpix(gray, c1, 5, crit, patch); }),
      median_ms(repeats, [&] { c2 = start; cv::cornerSubPix(gray, c2, {5, 5}, {-1, -1}, crit); }));
  return 0;
}
