#include "uwar/imgproc/gaussian_blur.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/core/softfloat.hpp>
#include <opencv2/imgproc.hpp>


namespace uwar::imgproc {

namespace {

// The vertically filtered rows are stored minus kOffset = 2^15 - 2^7, which brings their
// range [0, 255 * 256] into int16's and turns the horizontal pass's rounding and the
// offset's removal into one exclusive-or with 0x80 (below).
constexpr int kOffset = (1 << 15) - (1 << 7);

// cv::BORDER_REFLECT_101 (cv::borderInterpolate), reflecting as often as needed when the
// kernel is longer than the image.
inline int reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * (n - 1) - i;
  return i;
}

// The vertical pass: t[x] = sum_k ky[k] * rows[k][x] - kOffset, in 16 bits. The true sum is
// at most 255 * 256, so wrapping adds and multiplies give it exactly; the taps are
// symmetric, so each pair of rows is added before its multiply. c: ky[k] in 8 lanes for
// each k. kR: the radius when known at compile time (small kernels, unrolled), 0 otherwise.
// save (in place): where row y's original goes for the rows below; the pass stores its
// centre row there when kR is 1 (sigma up to 0.58: measured 5 % faster than a memcpy
// after it; slower for larger kernels), and does nothing with it otherwise.
template <int kR>
void vertical(const uint8_t *const *rows, const int16_t *c, const int16_t *ky, int r_run,
              int16_t *t, int cols, uint8_t *save) {
  const int r = kR ? kR : r_run;
  auto coef = [c](int k) { return cv::v_reinterpret_as_u16(cv::v_load_aligned(c + 8 * k)); };
  auto block = [&](int x) {
    const cv::v_uint16x8 bias = cv::v_setall_u16((uint16_t) -kOffset), cr = coef(r);
    cv::v_uint16x8 a0, a1;
    const cv::v_uint8x16 centre = cv::v_load(rows[r] + x);
    if constexpr (kR == 1)
      if (save) cv::v_store(save + x, centre);
    cv::v_expand(centre, a0, a1);
    a0 = cv::v_add_wrap(bias, cv::v_mul_wrap(a0, cr));
    a1 = cv::v_add_wrap(bias, cv::v_mul_wrap(a1, cr));
    // Unrolled by 3, not fully (-O3 would): measured 5-10 % faster at sigma 1-2.8.
#pragma GCC unroll 3
    for (int k = 0; k < r; ++k) {
      const cv::v_uint16x8 ck = coef(k);
      cv::v_uint16x8 u0, u1, d0, d1;
      cv::v_expand(cv::v_load(rows[k] + x), u0, u1);
      cv::v_expand(cv::v_load(rows[2 * r - k] + x), d0, d1);
      a0 = cv::v_add_wrap(a0, cv::v_mul_wrap(cv::v_add_wrap(u0, d0), ck));
      a1 = cv::v_add_wrap(a1, cv::v_mul_wrap(cv::v_add_wrap(u1, d1), ck));
    }
    cv::v_store(t + x, cv::v_reinterpret_as_s16(a0));
    cv::v_store(t + x + 8, cv::v_reinterpret_as_s16(a1));
  };
  if (cols >= 16) {
    int x = 0;
    for (; x + 16 <= cols; x += 16) block(x);
    if (x < cols) block(cols - 16);  // the last 16 again: same values, no scalar tail
    return;
  }
  if constexpr (kR == 1)
    if (save) std::memcpy(save, rows[r], cols);
  for (int x = 0; x < cols; ++x) {
    int s = ky[r] * rows[r][x];
    for (int k = 0; k < r; ++k) s += ky[k] * (rows[k][x] + rows[2 * r - k][x]);
    t[x] = (int16_t) (s - kOffset);
  }
}

// The horizontal pass: out[x] = (sum_k kx[k] * (t[x + k] + kOffset) + 2^15) >> 16 (t already
// shifted by the kernel radius), in 32 bits. Each multiply-add (v_dotprod) takes two
// neighbouring taps, c: (kx[2m], kx[2m + 1]) in 4 lane pairs for each m, from t + 2m on the
// even outputs and from t + 2m + 1 on the odd ones, so nothing is interleaved. As the taps
// sum to 256, sum_k kx[k] * (t[x + k] + kOffset) + 2^15 = s + 2^23 with s the sum over t
// alone: the output is (s >> 16) + 128, s >> 16 being in [-128, 127]: a signed byte whose
// top bit is flipped. kP: the number of pairs when known at compile time, 0 otherwise.
template <int kP>
void horizontal(const int16_t *t, const int16_t *c, int p_run, const int16_t *kx, int n,
                uint8_t *out, int cols) {
  const int np = kP ? kP : p_run;
  auto block = [&](int x) {
    const int16_t *p = t + x;
    cv::v_int16x8 cm = cv::v_load_aligned(c);
    cv::v_int32x4 e0 = cv::v_dotprod(cv::v_load(p), cm), o0 = cv::v_dotprod(cv::v_load(p + 1), cm);
    cv::v_int32x4 e1 = cv::v_dotprod(cv::v_load(p + 8), cm), o1 = cv::v_dotprod(cv::v_load(p + 9), cm);
    // Not unrolled: -O3's full unrolling of the 8- and 9-pair kernels measured 20 % slower.
#pragma GCC unroll 1
    for (int m = 1; m < np; ++m) {
      p += 2;
      cm = cv::v_load_aligned(c + 8 * m);
      e0 = e0 + cv::v_dotprod(cv::v_load(p), cm);
      o0 = o0 + cv::v_dotprod(cv::v_load(p + 1), cm);
      e1 = e1 + cv::v_dotprod(cv::v_load(p + 8), cm);
      o1 = o1 + cv::v_dotprod(cv::v_load(p + 9), cm);
    }
    // s >> 16 is the upper half of each 32-bit lane: the even outputs shifted down and the
    // odd ones masked in place are the 16-bit results in order.
    const cv::v_int32x4 hi = cv::v_setall_s32((int) 0xffff0000);
    const cv::v_int32x4 r0 = cv::v_reinterpret_as_s32(cv::v_reinterpret_as_u32(e0) >> 16) | (o0 & hi);
    const cv::v_int32x4 r1 = cv::v_reinterpret_as_s32(cv::v_reinterpret_as_u32(e1) >> 16) | (o1 & hi);
    const cv::v_int8x16 r = cv::v_pack(cv::v_reinterpret_as_s16(r0), cv::v_reinterpret_as_s16(r1));
    cv::v_store(out + x, cv::v_reinterpret_as_u8(r) ^ cv::v_setall_u8(0x80));
  };
  if (cols >= 16) {
    int x = 0;
    for (; x + 16 <= cols; x += 16) block(x);
    if (x < cols) block(cols - 16);  // t is separate from out: recomputing is harmless
    return;
  }
  for (int x = 0; x < cols; ++x) {
    int s = 0;
    for (int k = 0; k < n; ++k) s += kx[k] * t[x + k];
    out[x] = (uint8_t) ((s >> 16) + 128);
  }
}

// OpenCV's kernel, with the zero taps at both ends dropped; returns the radius.
int trimmed_kernel(int n, double sigma, std::vector<int16_t> &k) {
  const std::vector<int> full = GaussianBlur::fixed_kernel(n, sigma);
  int first = 0;
  while (full[first] == 0) ++first;  // the taps sum to 256: one of them is not 0
  k.assign(full.begin() + first, full.end() - first);
  return n / 2 - first;
}

// The passes with the radius a constant for the small kernels (sigma up to about 3).
GaussianBlur::VerticalFn vertical_for(int r) {
  switch (r) {
    case 0: return vertical<0>;
    case 1: return vertical<1>;
    case 2: return vertical<2>;
    case 3: return vertical<3>;
    case 4: return vertical<4>;
    case 5: return vertical<5>;
    case 6: return vertical<6>;
    case 7: return vertical<7>;
    case 8: return vertical<8>;
    default: return vertical<0>;
  }
}
GaussianBlur::HorizontalFn horizontal_for(int np) {
  switch (np) {
    case 1: return horizontal<1>;
    case 2: return horizontal<2>;
    case 3: return horizontal<3>;
    case 4: return horizontal<4>;
    case 5: return horizontal<5>;
    case 6: return horizontal<6>;
    case 7: return horizontal<7>;
    case 8: return horizontal<8>;
    case 9: return horizontal<9>;
    default: return horizontal<0>;
  }
}

}  // namespace

std::vector<int> GaussianBlur::fixed_kernel(int n, double sigma) {
  // cv::getGaussianKernel's values are OpenCV's soft-float ones; the rounding to 1/256
  // with the error carried to the next tap, in soft-float too, is OpenCV's
  // getGaussianKernelFixedPoint_ED.
  const cv::Mat k = cv::getGaussianKernel(n, sigma, CV_64F);
  std::vector<int> r(n);
  cv::softdouble err = cv::softdouble::zero();
  const cv::softdouble scale(256.0);
  int sum = 0;
  for (int i = 0; i < n / 2; ++i) {
    const cv::softdouble v = cv::softdouble(k.at<double>(i)) * scale + err;
    const int q = cvRound(v);
    err = v - cv::softdouble(q);
    r[i] = r[n - 1 - i] = q;
    sum += q;
  }
  r[n / 2] = 256 - 2 * sum;
  return r;
}

void GaussianBlur::configure(int cols, int rows, double sigma) {
  // OpenCV's size for 8U (3 sigma each side); a dimension of length 1 is not filtered.
  const int n = cvRound(sigma * 3 * 2 + 1) | 1;
  rx_ = trimmed_kernel(cols == 1 ? 1 : n, sigma, kx_);
  ry_ = trimmed_kernel(rows == 1 ? 1 : n, sigma, ky_);
  // Coefficients in SIMD lanes, 8 int16 each: the vertical taps one by one, the
  // horizontal ones in pairs (taps 0 .. 2 rx_, and a zero one after them).
  const int npairs = rx_ + 1;
  vcoef_.assign((size_t) 8 * (ry_ + 1), 0);
  for (int k = 0; k <= ry_; ++k) std::fill_n(vcoef_.begin() + 8 * k, 8, ky_[k]);
  hcoef_.assign((size_t) 8 * npairs, 0);
  for (int m = 0; m < npairs; ++m)
    for (int l = 0; l < 8; l += 2) {
      hcoef_[8 * m + l] = kx_[2 * m];
      hcoef_[8 * m + l + 1] = 2 * m + 1 < (int) kx_.size() ? kx_[2 * m + 1] : 0;
    }
  vertical_ = vertical_for(ry_);
  horizontal_ = horizontal_for(npairs);
  // + 16: the last pair's zero tap reads one element past the padding.
  row_.assign(cols + 2 * rx_ + 16, 0);
  // The coefficients are read with aligned loads (operator new aligns to 16 on x86-64).
  CV_Assert(((uintptr_t) vcoef_.data() & 15) == 0 && ((uintptr_t) hcoef_.data() & 15) == 0);
  ring_.resize((size_t) (ry_ + 1) * cols);
  rows_in_.resize(2 * ry_ + 1);
  cols_ = cols;
  rows_ = rows;
  sigma_ = sigma;
}

void GaussianBlur::apply(const cv::Mat &src, cv::Mat &dst, double sigma) {
  if (!gaussian_blur_prepare(src, dst, sigma)) return;
  const int cols = src.cols, rows = src.rows;
  if (cols != cols_ || rows != rows_ || sigma != sigma_) configure(cols, rows, sigma);
  const bool in_place = dst.data == src.data;
  if (rx_ == 0 && ry_ == 0) {  // small sigma: the kernel is [256], the identity
    if (!in_place) src.copyTo(dst);
    return;
  }
  int16_t *t = row_.data() + rx_;
  for (int y = 0; y < rows; ++y) {
    // In place, rows above y have been written already: their originals are in ring_.
    for (int k = 0; k <= 2 * ry_; ++k) {
      const int j = reflect101(y - ry_ + k, rows);
      rows_in_[k] = in_place && j < y ? ring_.data() + (size_t) (j % (ry_ + 1)) * cols : src.ptr<uint8_t>(j);
    }
    // Row y's original goes into ring_ (by the vertical pass itself, or after it), in the
    // slot of row y - ry_ - 1, which no row reads any more.
    uint8_t *save = in_place && ry_ > 0 ? ring_.data() + (size_t) (y % (ry_ + 1)) * cols : nullptr;
    vertical_(rows_in_.data(), vcoef_.data(), ky_.data(), ry_, t, cols, save);
    for (int i = 1; i <= rx_; ++i) {
      t[-i] = t[reflect101(-i, cols)];
      t[cols - 1 + i] = t[reflect101(cols - 1 + i, cols)];
    }
    if (save && ry_ > 1) std::memcpy(save, src.ptr<uint8_t>(y), cols);
    horizontal_(row_.data(), hcoef_.data(), (int) hcoef_.size() / 8, kx_.data(), (int) kx_.size(),
                dst.ptr<uint8_t>(y), cols);
  }
}

}  // namespace uwar::imgproc
