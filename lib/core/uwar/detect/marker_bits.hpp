// Reading a square marker's bits from a grey image, as ArUco does: the quad is
// unwarped to a canonical square, split by Otsu's threshold, and each cell's centre
// region voted. Shared by uwaruco (decoding its candidates) and the OpenCV-based
// detectors (to report hamming distance and confidence the same way for all).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "uwar/detect/opencv_aruco.hpp"

namespace uwar::detect {

// The homography taking src[i] to dst[i] (i = 0..3), as cv::getPerspectiveTransform
// computes it (h33 = 1, the 8x8 system solved by LU), on the stack: no heap allocation.
cv::Matx33d quad_homography(const cv::Point2f *src, const cv::Point2f *dst);

struct DecodeParams {
  int pixels_per_cell = 4;            // canonical image resolution (ArUco: perspectiveRemovePixelPerCell)
  double ignored_margin_per_cell = 0.13;
  double max_erroneous_border_rate = 0.35;
  double min_otsu_stddev = 5.0;
  double error_correction_rate = 0.6; // fraction of the dictionary's correctable bits accepted
};

struct Decoded {
  int id = -1;
  int hamming = 0;
  float margin = 0.f;  // min(mean white margin, mean black margin) in grey levels
};

// A dictionary's codes as 64-bit words, one per marker and rotation, for matching a
// candidate's bits without allocating (cv::aruco::Dictionary::identify and
// getDistanceToId build a byte list on the heap per call). Same results as those two:
// the same bit packing (row-major, 8 bits per byte), the same first-match-in-id-order
// rule and the same rotation index. Dictionaries of more than 64 bits fall back to them.
class DictionaryCodes {
 public:
  DictionaryCodes() = default;
  explicit DictionaryCodes(const cv::aruco::Dictionary &dict);

  // bits: markerSize x markerSize CV_8UC1 of 0/1 (any stride). As Dictionary::identify.
  bool identify(const cv::Mat &bits, double max_correction_rate, int &idx, int &rotation) const;
  // As Dictionary::getDistanceToId(bits, id, true).
  int distance(const cv::Mat &bits, int id) const;

 private:
  uint64_t pack(const cv::Mat &bits) const;
  const cv::aruco::Dictionary *dict_ = nullptr;
  std::vector<uint64_t> codes_;  // [4 * id + rotation]; empty: fall back to OpenCV
  int max_correction_bits_ = 0;
};

class MarkerDecoder {
 public:
  MarkerDecoder() = default;
  MarkerDecoder(cv::Ptr<cv::aruco::Dictionary> dict, const DecodeParams &params)
      : dict_(std::move(dict)), params_(params), codes_(*dict_) {}

  // Decodes the quad (its corners in the contour's order). On success returns true, fills
  // out and rotates quad into ArUco order (TL, TR, BR, BL of the marker as printed).
  bool decode(const cv::Mat &gray, std::array<cv::Point2f, 4> &quad, Decoded &out);

  // For a marker already identified (corners in ArUco order): its hamming distance to id
  // and its decision margin. Returns false when the quad cannot be read.
  bool measure(const cv::Mat &gray, const std::array<cv::Point2f, 4> &corners, int id,
               Decoded &out);

  const cv::Ptr<cv::aruco::Dictionary> &dictionary() const { return dict_; }

 private:
  // Unwarps and reads the cells (border included) into bits_; margin into margin.
  bool read_cells(const cv::Mat &gray, const std::array<cv::Point2f, 4> &quad, float &margin);

  cv::Ptr<cv::aruco::Dictionary> dict_;
  DecodeParams params_;
  DictionaryCodes codes_;
  // Scratch, reused from quad to quad.
  cv::Mat canonical_, bits_, inner_;
};

}  // namespace uwar::detect
