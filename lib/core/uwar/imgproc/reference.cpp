// The image operations of uwar-core as plain OpenCV calls: the `reference` build
// (meson setup -Dimgproc=reference) compiles this file in place of uwar's own versions
// (box_filter, resize, laplacian, gaussian_blur, pyramid, clahe, bilateral, contours). Each
// function is the OpenCV call its header names; a view is filtered as an isolated image, as the
// fast versions do. These allocate on every call.
#include <cmath>
#include <string>

#include <opencv2/imgproc.hpp>

#include "uwar/error.hpp"
#include "uwar/imgproc/bilateral.hpp"
#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/clahe.hpp"
#include "uwar/imgproc/contours.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/imgproc/laplacian.hpp"
#include "uwar/imgproc/pyramid.hpp"
#include "uwar/imgproc/resize.hpp"

namespace uwar::imgproc {

void box_mean(const cv::Mat &src, int k, cv::Mat &dst, std::vector<int> &) {
  CV_Assert(src.type() == CV_8UC1 && k >= 1 && k % 2 == 1 && dst.data != src.data);
  cv::blur(src, dst, {k, k}, {-1, -1}, cv::BORDER_REPLICATE | cv::BORDER_ISOLATED);
}

void box_mean_f32(const cv::Mat &src, int r, int border, cv::Mat &dst, BoxMeanF32Scratch &) {
  CV_Assert(src.type() == CV_32FC1 && !src.empty() && r >= 0 && dst.data != src.data &&
            (border == cv::BORDER_REFLECT || border == cv::BORDER_REPLICATE));
  cv::boxFilter(src, dst, CV_32F, {2 * r + 1, 2 * r + 1}, {-1, -1}, true, border | cv::BORDER_ISOLATED);
}

void area_resize(const cv::Mat &src, cv::Size size, cv::Mat &dst, AreaResizeScratch &) {
  CV_Assert(src.type() == CV_8UC1);
  cv::resize(src, dst, size, 0, 0, cv::INTER_AREA);
}

void laplacian4(const cv::Mat &src, cv::Mat &dst) {
  CV_Assert(src.type() == CV_8UC1 && !src.empty() && dst.data != src.data);
  cv::Laplacian(src, dst, CV_16S, 1, 1, 0, cv::BORDER_REPLICATE | cv::BORDER_ISOLATED);
}

void GaussianBlur::apply(const cv::Mat &src, cv::Mat &dst, double sigma) {
  if (!gaussian_blur_prepare(src, dst, sigma)) return;
  cv::GaussianBlur(src, dst, cv::Size(), sigma, sigma, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
}

PyrUpRows::PyrUpRows(const cv::Mat &src, cv::Size size, float *buf)
    : src_(src), dw_(size.width), dh_(size.height), step_(row_step(src)), ring_(buf) {
  cv::pyrUp(src, full_, size);
}

void PyrUpRows::row(int y, float *out) {
  CV_Assert(y >= 0 && y < dh_);
  std::copy(full_.ptr<float>(y), full_.ptr<float>(y) + (size_t) dw_ * src_.channels(), out);
}

void Clahe::apply(cv::Mat &y, double clip_limit, int tiles_x, int tiles_y) {
  clahe_bin_limit(y, clip_limit, tiles_x, tiles_y);
  if (y.empty()) return;
  cv::createCLAHE(clip_limit, {tiles_x, tiles_y})->apply(y.clone(), y);
}

void BilateralFilter::apply(cv::Mat &y, double sigma_color, double sigma_space) {
  CV_Assert(y.type() == CV_8UC1);
  if (y.empty()) return;
  cv::bilateralFilter(y.clone(), y, 0, sigma_color, sigma_space, cv::BORDER_REFLECT_101 | cv::BORDER_ISOLATED);
}

void ContourFinder::find(cv::Mat &image) {
  CV_Assert(image.type() == CV_8UC1 && image.rows >= 3 && image.cols >= 3);
  points_.clear();
  spans_.clear();
  image.row(0).setTo(0);
  image.row(image.rows - 1).setTo(0);
  image.col(0).setTo(0);
  image.col(image.cols - 1).setTo(0);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(image, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE, {-1, -1});
  for (const auto &c : contours) {
    spans_.emplace_back((int) points_.size(), (int) c.size());
    points_.insert(points_.end(), c.begin(), c.end());
  }
}

}  // namespace uwar::imgproc
