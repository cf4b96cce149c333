// Bright channel prior restoration after Gao, Wang, Li, Zhang, "Underwater image
// enhancement using bright channel prior" (2016). GStreamer-free, on cv::Mat.
//
// With the image I in [0,1] and I' = (R, 1-G, 1-B) (red kept, green and blue inverted):
//   bright channel   J_bcp(x) = max_{y in window(x)} max_c I'_c(y)
//   background light A: among the `dark_fraction` pixels with the lowest J_bcp, the one
//                    whose window (same size as the bright channel's) has the least grey
//                    variance; A = the mean colour of that window
//   transmittance    t(x) = mean_c (J_bcp(x) - A'_c) / (1 - A'_c),  A' = (A_R, 1-A_G, 1-A_B)
//                    clipped to [0,1], refined by a guided filter (guide: grey of I),
//                    clamped below by t_min
//   restored         J_c = (I_c - A_c) / t + A_c, clipped to [0,1].
// docs/uwbcp.md explains why A' (not A) appears in t and the other readings we chose.
#pragma once

#include <opencv2/core.hpp>

#include "uwar/imgproc/box_filter.hpp"

namespace uwar::enhance {

struct BcpParams {
  int window = 15;              // side of the bright-channel window (pixels, odd)
  int guide_radius = 30;        // guided-filter radius (pixels)
  double guide_eps = 1e-3;      // guided-filter regularisation, on [0,1] intensities
  double t_min = 0.1;           // lower bound of the transmittance
  double dark_fraction = 0.01;  // share of darkest bright-channel pixels searched for A

  bool operator==(const BcpParams &o) const {
    return window == o.window && guide_radius == o.guide_radius && guide_eps == o.guide_eps &&
           t_min == o.t_min && dark_fraction == o.dark_fraction;
  }
  bool operator!=(const BcpParams &o) const { return !(*this == o); }
};

// Bright channel of an 8-bit BGR image, 8-bit (exact: max and 255-x commute with the
// scaling), window x window. out: CV_8U, same size. scratch is reused.
struct BrightChannelScratch {
  cv::Mat channel;
};
void bright_channel(const cv::Mat &bgr, int window, cv::Mat &out, BrightChannelScratch &scratch);

// Scratch of estimate_background_light, reused across frames.
struct BackgroundScratch {
  cv::Mat gray_f, gray_sq, mean, mean_sq;
  imgproc::BoxMeanF32Scratch box;
};

// Background light A (B, G, R order, in [0,1]) from the image, its grey (CV_8U) and its
// bright channel: the candidates are the dark_fraction darkest bright-channel pixels
// (all pixels tied at the cut-off level included), the winner the one whose
// window x window neighbourhood has the least grey variance (a smooth patch of water,
// not a dark object), A the mean colour of that neighbourhood.
cv::Vec3f estimate_background_light(const cv::Mat &bgr, const cv::Mat &gray, const cv::Mat &bright,
                                    double dark_fraction, int window, BackgroundScratch &scratch);

// Raw transmittance from the bright channel and A (before the guided filter): CV_32F.
void raw_transmittance(const cv::Mat &bright, const cv::Vec3f &background, cv::Mat &t);

// He, Sun, Tang's guided filter with a one-channel CV_32F guide I and input p (CV_32F),
// radius r (box windows of (2r+1)^2), regularisation eps: the same computation as
// cv::ximgproc::guidedFilter(I, p, q, r, eps, CV_32F), but with its six box filters
// and two fused per-pixel passes on scratch kept between frames (ximgproc builds a new
// filter object with its own buffers on every call). Float rounding aside, equal.
class GrayGuidedFilter {
 public:
  void apply(const cv::Mat &guide, const cv::Mat &p, int r, double eps, cv::Mat &q);

 private:
  cv::Mat mean_i_, mean_p_, corr_ip_, corr_ii_, product_, a_, b_, mean_a_, mean_b_;
  imgproc::BoxMeanF32Scratch box_;
};

class BcpEnhancer {
 public:
  explicit BcpEnhancer(const BcpParams &params = BcpParams());
  void set_params(const BcpParams &params);
  const BcpParams &params() const { return params_; }

  // out: 8-bit BGR of the same size, must not share memory with bgr.
  void apply(const cv::Mat &bgr, cv::Mat &out);

  // After apply: A (BGR, [0,1]) and the refined, clamped transmittance (CV_32F).
  cv::Vec3f background_light() const { return background_; }
  const cv::Mat &transmittance() const { return refined_; }
  const cv::Mat &bright() const { return bright_; }

 private:
  BcpParams params_;
  cv::Mat bright_, gray_, guide_, raw_, refined_;
  BrightChannelScratch bright_scratch_;
  BackgroundScratch background_scratch_;
  GrayGuidedFilter guided_;
  cv::Vec3f background_{0, 0, 0};
};

}  // namespace uwar::enhance
