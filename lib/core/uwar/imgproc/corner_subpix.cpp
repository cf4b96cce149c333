#include "uwar/imgproc/corner_subpix.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

namespace uwar::imgproc {

namespace {
inline int clamp_index(int i, int n) { return i < 0 ? 0 : i >= n ? n - 1 : i; }
}  // namespace

void corner_subpix(const cv::Mat &gray, std::vector<cv::Point2f> &corners, int half, const cv::TermCriteria &criteria,
                   std::vector<float> &patch) {
  CV_Assert(gray.type() == CV_8UC1 && half >= 1);
  const int win = 2 * half + 1, pw = win + 2;  // the patch has a 1-pixel frame for the gradients
  const int max_iters = (criteria.type & cv::TermCriteria::MAX_ITER) ? std::min(std::max(criteria.maxCount, 1), 100) : 100;
  double eps = (criteria.type & cv::TermCriteria::EPS) ? std::max(criteria.epsilon, 0.0) : 0.0;
  eps *= eps;
  patch.resize((size_t) pw * pw + (size_t) win * win);
  float *sub = patch.data(), *mask = sub + (size_t) pw * pw;
  for (int i = 0; i < win; ++i) {  // Gaussian weights, as OpenCV's (in float)
    const float y = (float) (i - half) / half, vy = std::exp(-y * y);
    for (int j = 0; j < win; ++j) {
      const float x = (float) (j - half) / half;
      mask[i * win + j] = (float) (vy * std::exp(-x * x));
    }
  }
  const int W = gray.cols, H = gray.rows;
  for (cv::Point2f &corner : corners) {
    const cv::Point2f start = corner;
    cv::Point2f c = corner;
    int iter = 0;
    double err = 0;
    do {
      // The pw x pw patch centred on c, bilinear (getRectSubPix): inside the image with
      // OpenCV's own arithmetic (each pixel's left tap derived from the previous right tap),
      // so the iterations follow OpenCV's to the last bit; at the edges with replicated
      // pixels.
      const float ox = c.x - (pw - 1) * 0.5f, oy = c.y - (pw - 1) * 0.5f;
      const int ix = cvFloor(ox), iy = cvFloor(oy);
      if (ix >= 0 && ix + pw < W && iy >= 0 && iy + pw < H) {
        const float a = std::max(ox - ix, 0.0001f), b = oy - iy;
        const float a12 = a * (1.f - b), a22 = a * b, b1 = 1.f - b, b2 = b;
        const double ratio = (1.0 - a) / a;
        for (int i = 0; i < pw; ++i) {
          const uint8_t *r0 = gray.ptr<uint8_t>(iy + i) + ix, *r1 = gray.ptr<uint8_t>(iy + i + 1) + ix;
          float prev = (1 - a) * (b1 * r0[0] + b2 * r1[0]);
          for (int j = 0; j < pw; ++j) {
            const float t = a12 * r0[j + 1] + a22 * r1[j + 1];
            sub[i * pw + j] = prev + t;
            prev = (float) (t * ratio);
          }
        }
      } else {
        const float a = ox - ix, b = oy - iy;
        const float a11 = (1.f - a) * (1.f - b), a12 = a * (1.f - b), a21 = (1.f - a) * b, a22 = a * b;
        for (int i = 0; i < pw; ++i) {
          const uint8_t *r0 = gray.ptr<uint8_t>(clamp_index(iy + i, H)), *r1 = gray.ptr<uint8_t>(clamp_index(iy + i + 1, H));
          for (int j = 0; j < pw; ++j) {
            const int x0 = clamp_index(ix + j, W), x1 = clamp_index(ix + j + 1, W);
            sub[i * pw + j] = r0[x0] * a11 + r0[x1] * a12 + r1[x0] * a21 + r1[x1] * a22;
          }
        }
      }
      double ga = 0, gb = 0, gc = 0, bb1 = 0, bb2 = 0;
      for (int i = 0, k = 0; i < win; ++i) {
        const float *p = sub + (i + 1) * pw + 1;
        const double py = i - half;
        for (int j = 0; j < win; ++j, ++k) {
          const double m = mask[k];
          const double tgx = p[j + 1] - p[j - 1], tgy = p[j + pw] - p[j - pw];
          const double gxx = tgx * tgx * m, gxy = tgx * tgy * m, gyy = tgy * tgy * m;
          const double px = j - half;
          ga += gxx;
          gb += gxy;
          gc += gyy;
          bb1 += gxx * px + gxy * py;
          bb2 += gxy * px + gyy * py;
        }
      }
      const double det = ga * gc - gb * gb;
      if (std::fabs(det) <= DBL_EPSILON * DBL_EPSILON) break;
      const double s = 1.0 / det;
      const cv::Point2f next((float) (c.x + gc * s * bb1 - gb * s * bb2), (float) (c.y - gb * s * bb1 + ga * s * bb2));
      err = (double) (next.x - c.x) * (next.x - c.x) + (double) (next.y - c.y) * (next.y - c.y);
      c = next;
      if (c.x < 0 || c.x >= W || c.y < 0 || c.y >= H) break;
    } while (++iter < max_iters && err > eps);
    // Too far from where it started: poor convergence, keep the start (as OpenCV does).
    if (std::fabs(c.x - start.x) > half || std::fabs(c.y - start.y) > half) c = start;
    corner = c;
  }
}

}  // namespace uwar::imgproc
