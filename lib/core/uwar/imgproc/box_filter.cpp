#include "uwar/imgproc/box_filter.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

namespace uwar::imgproc {

namespace {
inline int clamp_index(int i, int n) { return i < 0 ? 0 : i >= n ? n - 1 : i; }
}  // namespace

void box_mean(const cv::Mat &src, int k, cv::Mat &dst, std::vector<int> &scratch) {
  // (k up to 2049 keeps 2 * sum + area within int; not in place: rows are read after others are written)
  CV_Assert(src.type() == CV_8UC1 && k >= 1 && k % 2 == 1 && k <= 2049 && dst.data != src.data);
  const int W = src.cols, H = src.rows, r = k / 2, area = k * k, pad = r + 1;
  dst.create(H, W, CV_8UC1);
  // scratch: column sums of the k rows around the current one, replicated pad columns
  // beyond each edge.
  scratch.assign((size_t) (W + 2 * pad), 0);
  int *col = scratch.data() + pad;
  auto row = [&](int y) { return src.ptr<uint8_t>(clamp_index(y, H)); };
  for (int j = -r; j <= r; ++j) {
    const uint8_t *p = row(j);
    for (int x = 0; x < W; ++x) col[x] += p[x];
  }
  // round(sum / area) as (2 sum + area) / (2 area), truncated: exact in float while the
  // quotient's distance to an integer (>= 1 / (2 area)) exceeds float's error (boxes up to
  // 99 x 99), in double beyond.
  const bool in_float = k <= 99;
  const float inv_f = 1.0f / (2.0f * area);
  const double inv_d = 1.0 / (2.0 * area);
  for (int y = 0; y < H; ++y) {
    for (int i = 1; i <= pad; ++i) {
      col[-i] = col[0];
      col[W - 1 + i] = col[W - 1];
    }
    // Along the row: box[x] = box[x - 1] + col[x + r] - col[x - r - 1], a prefix sum of the
    // differences, done four lanes at a time (a serial sum was twice cv::blur's time).
    uint8_t *out = dst.ptr<uint8_t>(y);
    int s = 0;
    for (int i = -r - 1; i < r; ++i) s += col[i];  // box[-1]
    int x = 0;
#if CV_SIMD128
    if (in_float) {
      const cv::v_int32x4 zero = cv::v_setzero_s32(), varea = cv::v_setall_s32(area);
      const cv::v_float32x4 vinv = cv::v_setall_f32(inv_f);
      cv::v_int32x4 carry = cv::v_setall_s32(s);
      for (; x + 16 <= W; x += 16) {
        cv::v_int32x4 q[4];
        for (int j = 0; j < 4; ++j) {
          cv::v_int32x4 d = cv::v_load(col + x + 4 * j + r) - cv::v_load(col + x + 4 * j - r - 1);
          d = d + cv::v_extract<3>(zero, d);  // prefix sum within the four lanes
          d = d + cv::v_extract<2>(zero, d);
          d = d + carry;
          carry = cv::v_broadcast_element<3>(d);
          q[j] = cv::v_trunc(cv::v_cvt_f32(d + d + varea) * vinv);
        }
        cv::v_store(out + x, cv::v_pack_u(cv::v_pack(q[0], q[1]), cv::v_pack(q[2], q[3])));
      }
      s = cv::v_extract_n<3>(carry);
    }
#endif
    for (; x < W; ++x) {
      s += col[x + r] - col[x - r - 1];
      out[x] = in_float ? (uint8_t) (int) ((float) (2 * s + area) * inv_f) : (uint8_t) (int) ((double) (2 * s + area) * inv_d);
    }
    if (y + 1 < H) {
      const uint8_t *add = row(y + 1 + r), *sub = row(y - r);
      for (int x = 0; x < W; ++x) col[x] += add[x] - sub[x];
    }
  }
}

void box_mean_f32(const cv::Mat &src, int r, int border, cv::Mat &dst, BoxMeanF32Scratch &sc) {
  CV_Assert(src.type() == CV_32FC1 && !src.empty() && r >= 0 && dst.data != src.data &&
            (border == cv::BORDER_REFLECT || border == cv::BORDER_REPLICATE));
  const int W = src.cols, H = src.rows, k = 2 * r + 1, BW = W + 2 * r;
  if (sc.w != W || sc.h != H || sc.r != r || sc.border != border) {
    sc.xmap.resize(BW);
    sc.ymap.resize(H + 2 * r);
    for (int i = 0; i < BW; ++i) sc.xmap[i] = cv::borderInterpolate(i - r, W, border);
    for (int i = 0; i < H + 2 * r; ++i) sc.ymap[i] = cv::borderInterpolate(i - r, H, border);
    sc.colsum.resize(BW);
    sc.w = W, sc.h = H, sc.r = r, sc.border = border;
  }
  dst.create(H, W, CV_32FC1);
  const double scale = 1.0 / ((double) k * k);
  double *col = sc.colsum.data();
  const int *xmap = sc.xmap.data(), *ymap = sc.ymap.data();
  // Column sums of the first output row's k bordered rows; then each row slides them by one.
  std::fill(col, col + BW, 0.0);
  for (int i = 0; i < k; ++i) {
    const float *row = src.ptr<float>(ymap[i]);
    for (int x = 0; x < BW; ++x) col[x] += row[xmap[x]];
  }
  // The horizontal running sum is a chain of dependent adds; four chains over four parts
  // of the row run side by side (each starts its own window).
  const int parts = W >= 64 ? 4 : 1, part = (W + parts - 1) / parts;
  for (int y = 0; y < H; ++y) {
    if (y > 0) {
      const float *add = src.ptr<float>(ymap[y + 2 * r]), *sub = src.ptr<float>(ymap[y - 1]);
      double *mid = col + r;
      for (int x = 0; x < W; ++x) mid[x] += (double) add[x] - (double) sub[x];
      for (int x = 0; x < r; ++x) col[x] += (double) add[xmap[x]] - (double) sub[xmap[x]];
      for (int x = r + W; x < BW; ++x) col[x] += (double) add[xmap[x]] - (double) sub[xmap[x]];
    }
    float *out = dst.ptr<float>(y);
    double s[4] = {0, 0, 0, 0};
    int x0[4], x1[4];
    for (int q = 0; q < parts; ++q) {
      x0[q] = std::min(W, q * part);
      x1[q] = std::min(W, x0[q] + part);
      for (int i = 0; i < k; ++i) s[q] += col[x0[q] + i];
    }
    if (parts == 4) {
      // Output x covers bordered columns x .. x + 2r.
      for (int d = 0; d < part; ++d) {
        for (int q = 0; q < 4; ++q) {
          const int x = x0[q] + d;
          if (x >= x1[q]) continue;
          out[x] = (float) (s[q] * scale);
          if (x + 1 < W) s[q] += col[x + k] - col[x];
        }
      }
    } else {
      for (int x = 0; x < W; ++x) {
        out[x] = (float) (s[0] * scale);
        if (x + 1 < W) s[0] += col[x + k] - col[x];
      }
    }
  }
}

}  // namespace uwar::imgproc
