#include "uwar/detect/marker_bits.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include <opencv2/imgproc.hpp>

namespace uwar::detect {

cv::Matx33d quad_homography(const cv::Point2f *src, const cv::Point2f *dst) {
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

DictionaryCodes::DictionaryCodes(const cv::aruco::Dictionary &dict)
    : dict_(&dict), max_correction_bits_(dict.maxCorrectionBits) {
  const int nbytes = (dict.markerSize * dict.markerSize + 7) / 8;
  if (nbytes > 8 || dict.bytesList.empty()) return;
  // bytesList row m holds rotation r's bytes at r * nbytes (a planar CV_8UC4 row).
  codes_.resize(4 * (size_t) dict.bytesList.rows);
  for (int m = 0; m < dict.bytesList.rows; ++m) {
    const uint8_t *row = dict.bytesList.ptr(m);
    for (int r = 0; r < 4; ++r) {
      uint64_t c = 0;
      for (int b = 0; b < nbytes; ++b) c = (c << 8) | row[r * nbytes + b];
      codes_[4 * m + r] = c;
    }
  }
}

uint64_t DictionaryCodes::pack(const cv::Mat &bits) const {
  // As Dictionary::getByteListFromBits' rotation 0: bits row-major into bytes, each byte
  // filled from its low end by shifting (so a last partial byte keeps its bits low).
  uint64_t code = 0;
  uint8_t byte = 0;
  int in_byte = 0;
  for (int y = 0; y < bits.rows; ++y) {
    const uint8_t *p = bits.ptr<uint8_t>(y);
    for (int x = 0; x < bits.cols; ++x) {
      byte = (uint8_t) ((byte << 1) | (p[x] ? 1 : 0));
      if (++in_byte == 8) {
        code = (code << 8) | byte;
        byte = 0;
        in_byte = 0;
      }
    }
  }
  if (in_byte) code = (code << 8) | byte;
  return code;
}

bool DictionaryCodes::identify(const cv::Mat &bits, double max_correction_rate, int &idx,
                               int &rotation) const {
  if (codes_.empty()) return dict_->identify(bits.isContinuous() ? bits : bits.clone(), idx, rotation,
                                             max_correction_rate);
  const int max_bits = (int) (double(max_correction_bits_) * max_correction_rate);
  const uint64_t cand = pack(bits);
  idx = -1;
  const int n = (int) (codes_.size() / 4);
  for (int m = 0; m < n; ++m) {
    int best = 1 << 20, best_r = -1;
    for (int r = 0; r < 4; ++r) {
      const int d = __builtin_popcountll(codes_[4 * m + r] ^ cand);
      if (d < best) best = d, best_r = r;
    }
    if (best <= max_bits) {
      idx = m;
      rotation = best_r;
      return true;
    }
  }
  return false;
}

int DictionaryCodes::distance(const cv::Mat &bits, int id) const {
  if (codes_.empty()) return dict_->getDistanceToId(bits.isContinuous() ? bits : bits.clone(), id, true);
  const uint64_t cand = pack(bits);
  int best = (int) (bits.total() * bits.total());
  for (int r = 0; r < 4; ++r) best = std::min(best, __builtin_popcountll(codes_[4 * (size_t) id + r] ^ cand));
  return best;
}

// Otsu's threshold of a 256-bin histogram of n pixels, as cv::threshold(THRESH_OTSU)
// computes it (the same sums in the same order).
static int otsu_threshold(const int *hist, int n) {
  const double scale = 1.0 / n;
  double mu = 0;
  for (int i = 0; i < 256; ++i) mu += i * (double) hist[i];
  mu *= scale;
  double mu1 = 0, q1 = 0, max_sigma = 0;
  int max_val = 0;
  for (int i = 0; i < 256; ++i) {
    const double p_i = hist[i] * scale;
    mu1 *= q1;
    q1 += p_i;
    const double q2 = 1.0 - q1;
    if (std::min(q1, q2) < FLT_EPSILON || std::max(q1, q2) > 1.0 - FLT_EPSILON) continue;
    mu1 = (mu1 + i * p_i) / q1;
    const double mu2 = (mu - q1 * mu1) / q2;
    const double sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2);
    if (sigma > max_sigma) {
      max_sigma = sigma;
      max_val = i;
    }
  }
  return max_val;
}

bool MarkerDecoder::read_cells(const cv::Mat &gray, const std::array<cv::Point2f, 4> &quad,
                               float &margin) {
  const int n = dict_->markerSize + 2;  // one border cell on each side
  const int ppc = params_.pixels_per_cell;
  const int side = n * ppc;
  const cv::Point2f dst[4] = {{0.f, 0.f}, {side - 1.f, 0.f}, {side - 1.f, side - 1.f},
                              {0.f, side - 1.f}};
  // The canonical image sampled directly, nearest pixel, 0 outside the frame: what
  // warpPerspective(INTER_NEAREST, BORDER_CONSTANT) gives, without its per-call set-up and
  // allocations (it was most of the per-marker cost). Histogram and sums on the way.
  const cv::Matx33d h = quad_homography(dst, quad.data());  // canonical -> image
  canonical_.create(side, side, CV_8UC1);
  int hist[256] = {0};
  double sum = 0, sum_sq = 0;
  for (int y = 0; y < side; ++y) {
    uint8_t *row = canonical_.ptr<uint8_t>(y);
    for (int x = 0; x < side; ++x) {
      const double w = h(2, 0) * x + h(2, 1) * y + h(2, 2);
      const double iw = w ? 1.0 / w : 0.0;
      const double fx = (h(0, 0) * x + h(0, 1) * y + h(0, 2)) * iw, fy = (h(1, 0) * x + h(1, 1) * y + h(1, 2)) * iw;
      uint8_t v = 0;
      if (fx > -1.0 && fy > -1.0 && fx < gray.cols && fy < gray.rows) {  // no int overflow below
        const int ix = cvRound(fx), iy = cvRound(fy);
        if (ix >= 0 && iy >= 0 && ix < gray.cols && iy < gray.rows) v = gray.ptr<uint8_t>(iy)[ix];
      }
      row[x] = v;
      ++hist[v];
      sum += v;
      sum_sq += (double) v * v;
    }
  }
  const int total = side * side;
  const double mean = sum / total, stddev = std::sqrt(std::max(0.0, sum_sq / total - mean * mean));
  if (stddev < params_.min_otsu_stddev) return false;
  const int t = otsu_threshold(hist, total);  // a pixel is white when above it

  const int m = static_cast<int>(std::lround(ppc * params_.ignored_margin_per_cell));
  const int inner = ppc - 2 * m;
  bits_.create(n, n, CV_8UC1);
  double white_sum = 0, black_sum = 0;
  int whites = 0, blacks = 0;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      int ones = 0, cell_sum = 0;
      for (int yy = y * ppc + m; yy < y * ppc + m + inner; ++yy) {
        const uint8_t *row = canonical_.ptr<uint8_t>(yy);
        for (int xx = x * ppc + m; xx < x * ppc + m + inner; ++xx) {
          ones += row[xx] > t;
          cell_sum += row[xx];
        }
      }
      const double avg = inner > 0 ? (double) cell_sum / (inner * inner) : 0.0;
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
  if (!codes_.identify(inner_, params_.error_correction_rate, idx, rotation)) return false;
  out.id = idx;
  out.hamming = codes_.distance(inner_, idx);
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
  out.id = id;
  out.hamming = codes_.distance(inner_, id);
  out.margin = margin;
  return true;
}

}  // namespace uwar::detect
