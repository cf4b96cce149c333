#include "uwar/marker_bits.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace uwar {

namespace {

// The homography taking src[i] to dst[i], as cv::getPerspectiveTransform computes it
// (h33 = 1, the 8x8 system solved by LU), on the stack: no heap allocation per quad.
cv::Matx33d perspective(const cv::Point2f *src, const cv::Point2f *dst) {
  cv::Matx<double, 8, 8> a;
  cv::Vec<double, 8> b;
  for (int i = 0; i < 4; ++i) {
    const double x = src[i].x, y = src[i].y, u = dst[i].x, v = dst[i].y;
    const double r0[8] = {x, y, 1, 0, 0, 0, -x * u, -y * u};
    const double r1[8] = {0, 0, 0, x, y, 1, -x * v, -y * v};
    for (int k = 0; k < 8; ++k) {
      a(i, k) = r0[k];
      a(i + 4, k) = r1[k];
    }
    b[i] = u;
    b[i + 4] = v;
  }
  const cv::Vec<double, 8> h = a.solve(b, cv::DECOMP_LU);
  return cv::Matx33d(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
}

}  // namespace

bool MarkerDecoder::read_cells(const cv::Mat &gray, const std::array<cv::Point2f, 4> &quad,
                               float &margin) {
  const int n = dict_->markerSize + 2;  // one border cell on each side
  const int ppc = params_.pixels_per_cell;
  const int side = n * ppc;
  const cv::Point2f dst[4] = {{0.f, 0.f}, {side - 1.f, 0.f}, {side - 1.f, side - 1.f},
                              {0.f, side - 1.f}};
  cv::warpPerspective(gray, canonical_, perspective(quad.data(), dst), cv::Size(side, side), cv::INTER_NEAREST);

  cv::Scalar mean, stddev;
  cv::meanStdDev(canonical_, mean, stddev);
  if (stddev[0] < params_.min_otsu_stddev) return false;
  const double t = cv::threshold(canonical_, thresh_, 125, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);

  const int m = static_cast<int>(std::lround(ppc * params_.ignored_margin_per_cell));
  const int inner = ppc - 2 * m;
  bits_.create(n, n, CV_8UC1);
  double white_sum = 0, black_sum = 0;
  int whites = 0, blacks = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      const cv::Rect cell(x * ppc + m, y * ppc + m, inner, inner);
      const double ones = cv::countNonZero(thresh_(cell));
      const double avg = cv::mean(canonical_(cell))[0];
      const bool white = ones > inner * inner / 2.0;
      bits_.at<uint8_t>(y, x) = white ? 1 : 0;
      if (white) { white_sum += avg - t; ++whites; }
      else { black_sum += t - avg; ++blacks; }
    }
  }
  const double wm = whites ? white_sum / whites : 0.0, bm = blacks ? black_sum / blacks : 0.0;
  margin = static_cast<float>(std::max(0.0, std::min(wm, bm)));

  // The border must be black, within the tolerated error rate.
  int border_errors = 0;
  for (int i = 0; i < n; ++i) {
    border_errors += bits_.at<uint8_t>(0, i) + bits_.at<uint8_t>(n - 1, i);
    if (i > 0 && i < n - 1) border_errors += bits_.at<uint8_t>(i, 0) + bits_.at<uint8_t>(i, n - 1);
  }
  const int max_border = static_cast<int>(dict_->markerSize * dict_->markerSize *
                                          params_.max_erroneous_border_rate);
  if (border_errors > max_border) return false;
  inner_ = bits_(cv::Rect(1, 1, n - 2, n - 2));
  return true;
}

bool MarkerDecoder::decode(const cv::Mat &gray, std::array<cv::Point2f, 4> &quad, Decoded &out) {
  float margin = 0.f;
  if (!read_cells(gray, quad, margin)) return false;
  int idx = -1, rotation = 0;
  inner_.copyTo(inner_cont_);  // identify() wants a continuous matrix
  if (!dict_->identify(inner_cont_, idx, rotation, params_.error_correction_rate)) return false;
  out.id = idx;
  out.hamming = dict_->getDistanceToId(inner_cont_, idx, true);
  out.margin = margin;
  std::rotate(quad.begin(), quad.begin() + 4 - rotation, quad.end());
  return true;
}

bool MarkerDecoder::measure(const cv::Mat &gray, const std::array<cv::Point2f, 4> &corners,
                            int id, Decoded &out) {
  auto quad = corners;
  float margin = 0.f;
  if (!read_cells(gray, quad, margin)) {
    out.id = id;
    out.hamming = 0;
    out.margin = margin;
    return false;
  }
  inner_.copyTo(inner_cont_);
  out.id = id;
  out.hamming = dict_->getDistanceToId(inner_cont_, id, true);
  out.margin = margin;
  return true;
}

}  // namespace uwar
