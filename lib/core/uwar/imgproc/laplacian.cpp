#include "uwar/imgproc/laplacian.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/imgproc/parallel_rows.hpp"

namespace uwar::imgproc {

void laplacian4(const cv::Mat &src, cv::Mat &dst) {
  CV_Assert(src.type() == CV_8UC1 && !src.empty() && dst.data != src.data);
  const int W = src.cols, H = src.rows;
  dst.create(H, W, CV_16SC1);
  parallel_rows(cv::Range(0, H), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      const uint8_t *up = src.ptr<uint8_t>(std::max(y - 1, 0)), *mid = src.ptr<uint8_t>(y),
                    *down = src.ptr<uint8_t>(std::min(y + 1, H - 1));
      int16_t *out = dst.ptr<int16_t>(y);
      auto at = [&](int x) {
        const int l = mid[std::max(x - 1, 0)], rr = mid[std::min(x + 1, W - 1)];
        out[x] = (int16_t) (up[x] + down[x] + l + rr - 4 * mid[x]);
      };
      at(0);
      int x = 1;
#if CV_SIMD128
      // Eight pixels a step in 16 bits (|value| <= 1020).
      for (; x + 9 <= W; x += 8) {
        const cv::v_int16x8 s = cv::v_reinterpret_as_s16(cv::v_load_expand(up + x) + cv::v_load_expand(down + x) +
                                                         cv::v_load_expand(mid + x - 1) + cv::v_load_expand(mid + x + 1));
        const cv::v_int16x8 c = cv::v_reinterpret_as_s16(cv::v_load_expand(mid + x));
        cv::v_store(out + x, s - (c << 2));
      }
#endif
      for (; x < W; ++x) at(x);
    }
  });
}

}  // namespace uwar::imgproc
