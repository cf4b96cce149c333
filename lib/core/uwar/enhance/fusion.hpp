// Multi-scale fusion enhancement after Ancuti, Ancuti, Haber, Bekaert, "Enhancing
// underwater images and videos by fusion" (CVPR 2012). GStreamer-free, on cv::Mat.
//
// Two inputs derived from the frame itself:
//   input 1 = gray-world white balance of the frame,
//   input 2 = bilateral filter, then CLAHE on the Lab luminance, of input 1;
//   (bilateral kernel radius: FusionParams::bilateral_radius)
// one weight map per input:
//   W_k = |Laplacian(L_k)| + saliency_k + exposedness_k   (L_k in [0,1])
//   saliency_k   = || mean(Lab_k) - Gaussian5x5(Lab_k) || / 255   (8-bit Lab, Achanta)
//   exposedness_k = exp(-(L_k - 0.5)^2 / (2 sigma^2))
// normalised per pixel (sum over k is one), and a Laplacian-pyramid blend:
//   R_l = sum_k G_l{W_k} * L_l{I_k},  output = collapse(R).
#pragma once

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/imgproc/clahe.hpp"
#include "uwar/imgproc/pyramid.hpp"

namespace uwar::enhance {

struct FusionParams {
  int levels = 5;                      // requested pyramid levels (capped for small frames)
  double bilateral_sigma_color = 20;   // grey levels (8-bit)
  double bilateral_sigma_space = 2;    // pixels
  // Bilateral kernel radius in pixels; 0: round(sigma_space) (at least 1). OpenCV's own
  // choice (d = -1) is round(1.5 sigma_space): 3 at sigma 2, 29 taps instead of 13 and
  // 2.3x the time; the fused output differs by under 1 grey level on average, 99 % of
  // the values by at most 6 (tested on the real photos, docs/uwfusion.md).
  int bilateral_radius = 0;
  double clahe_clip_limit = 2.0;       // OpenCV CLAHE clip limit (x the mean bin height)
  int clahe_tiles = 8;                 // CLAHE grid is tiles x tiles
  double exposedness_sigma = 0.25;     // width of the Gaussian around L = 0.5

  bool operator==(const FusionParams &o) const {
    return levels == o.levels && bilateral_sigma_color == o.bilateral_sigma_color &&
           bilateral_sigma_space == o.bilateral_sigma_space && bilateral_radius == o.bilateral_radius &&
           clahe_clip_limit == o.clahe_clip_limit && clahe_tiles == o.clahe_tiles &&
           exposedness_sigma == o.exposedness_sigma;
  }
  bool operator!=(const FusionParams &o) const { return !(*this == o); }
};

// Gray-world white balance of an 8-bit BGR image: channel c is scaled by
// mean(all channels) / mean(c), saturating at 255. out may be in.
void gray_world(const cv::Mat &bgr, cv::Mat &out);

// Pyramid levels actually used for a frame: the requested number, capped so the
// coarsest level keeps at least 8 pixels on its shorter side; at least 1.
int fusion_levels(cv::Size size, int requested);

// Scratch of fusion_weight, reused across frames.
struct WeightScratch {
  cv::Mat luma, laplacian, blurred;
  // Sizes the images for lab8 images of this size (fusion_weight does it too).
  void reserve(cv::Size size) {
    luma.create(size, CV_8UC1);
    laplacian.create(size, CV_16SC1);
    blurred.create(size, CV_8UC3);
  }
  float exposedness_lut[256];
  double lut_sigma = -1;
};

// The (unnormalised) weight of one input, from its 8-bit Lab image (OpenCV's 8-bit
// Lab: L scaled to 0..255, a and b offset by 128). weight: CV_32F, same size.
void fusion_weight(const cv::Mat &lab8, double exposedness_sigma, cv::Mat &weight,
                   WeightScratch &scratch);

// Makes the weights sum to one at every pixel: W_k = (W_k + eps) / (sum + n eps), so
// a pixel where every weight is zero gets equal shares. CV_32F, all the same size.
void normalize_weights(std::vector<cv::Mat> &weights);

// Laplacian-pyramid blending of CV_32FC3 inputs with CV_32F weights (which should sum
// to one per pixel). Keeps its pyramids across calls.
class PyramidBlender {
 public:
  void blend(const std::vector<cv::Mat> &inputs, const std::vector<cv::Mat> &weights, int levels,
             cv::Mat &out);

  // The same blend for two 8-bit BGR inputs whose weights are w0 and 1 - w0, into 8-bit
  // BGR (rounded, saturated). The Laplacian pyramid is linear and collapses back to its
  // image, so sum_k G{W_k} L{I_k} = L{I1} + G{W0} L{I0 - I1} collapses to
  // I1 + collapse(G{W0} L{I0 - I1}): one Laplacian and one weight pyramid instead of
  // two of each, no float copies of the inputs. Equal to blend() up to float rounding
  // (at most one grey level on the 8-bit output).
  void blend_pair(const cv::Mat &in0, const cv::Mat &in1, const cv::Mat &w0, int levels, cv::Mat &out);

  // Sizes blend_pair's images for inputs of this size (blend_pair does it too).
  void reserve(cv::Size size, int levels);

 private:
  std::vector<cv::Mat> gauss_, weight_pyr_, result_;
  std::vector<cv::Mat> up_;  // blend()'s upsampled images, one per level (one Mat would be
                             // reallocated at every size)
  cv::Mat diff_;
  std::vector<float> band_rows_;  // blend_pair's rows, per parallel stripe
};

// The whole method on 8-bit BGR frames, all scratch kept between frames.
class FusionEnhancer {
 public:
  explicit FusionEnhancer(const FusionParams &params = FusionParams());
  void set_params(const FusionParams &params);
  const FusionParams &params() const { return params_; }

  // out: 8-bit BGR, same size; out must not share memory with bgr.
  void apply(const cv::Mat &bgr, cv::Mat &out);

  // After apply: the two 8-bit inputs and their normalised weights (for tests).
  const cv::Mat &input(int k) const { return inputs8_[k]; }
  const cv::Mat &weight(int k) const { return weights_[k]; }
  int levels_used() const { return levels_used_; }
  // The bilateral kernel radius these params give (pixels).
  static int bilateral_radius_of(const FusionParams &p);

 private:
  FusionParams params_;
  imgproc::Clahe clahe_;  // ours: OpenCV's result without its per-call allocations
  cv::Mat inputs8_[2], lab8_[2], bilateral_, lab_l_;
  std::vector<cv::Mat> weights_;
  WeightScratch weight_scratch_;
  PyramidBlender blender_;
  int levels_used_ = 0;
  cv::Size reserved_size_;
  int reserved_levels_ = 0;
};

}  // namespace uwar::enhance
