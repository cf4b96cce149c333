// Border following (Suzuki & Abe 1985) as OpenCV's cv::findContours(RETR_LIST,
// CHAIN_APPROX_NONE) does it on 8-bit images: the same contours, point for point, in the
// same order (tested), kept in buffers that are reused from frame to frame, so that a
// search allocates nothing once they have grown.
#pragma once

#include <utility>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

class ContourFinder {
 public:
  // image: CV_8UC1 whose one-pixel frame is taken as background (set to 0 here); non-zero
  // pixels inside are foreground. It is overwritten (marks of the border following). Points are in the coordinates of
  // the image inside the frame (offset -1, -1).
  void find(cv::Mat &image);

  size_t size() const { return spans_.size(); }
  const cv::Point *points(size_t i) const { return points_.data() + spans_[i].first; }
  int length(size_t i) const { return spans_[i].second; }

 private:
  // offset: the 8 neighbours' steps in the image, twice over.
  void follow(int8_t *start, const int *offset, cv::Point origin, bool hole);

  std::vector<cv::Point> points_;
  std::vector<std::pair<int, int>> spans_;  // first point, count
};

}  // namespace uwar::imgproc
