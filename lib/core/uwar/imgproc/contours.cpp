#include "uwar/imgproc/contours.hpp"

#include <algorithm>
#include <cstring>

#include <opencv2/core/hal/intrin.hpp>

namespace uwar::imgproc {

namespace {

// Neighbour k of a pixel, counter-clockwise from "right" (y grows downwards), as steps in
// the image and as points; the table is repeated so that searches can run past 7.
struct Neighbours {
  int offset[16];
  Neighbours(int step) {
    const int base[8] = {1, -step + 1, -step, -step - 1, -1, step - 1, step, step + 1};
    for (int k = 0; k < 16; ++k) offset[k] = base[k & 7];
  }
};
const cv::Point kDirection[8] = {{1, 0}, {1, -1}, {0, -1}, {-1, -1}, {-1, 0}, {-1, 1}, {0, 1}, {1, 1}};

// Marks: 1 a foreground pixel not yet on a border, kVisited one on a border, kRightEdge
// one on a border whose right side is background (OpenCV's nbd and nbd | -128).
constexpr int8_t kVisited = 2;
constexpr int8_t kRightEdge = static_cast<int8_t>(kVisited | -128);

}  // namespace

void ContourFinder::follow(int8_t *i0, const int *offset, cv::Point pt, bool hole) {
  const int first = static_cast<int>(points_.size());
  // The first neighbour of the start, searched clockwise from the background side.
  int s_end = hole ? 0 : 4, s = s_end;
  int8_t *i1;
  do {
    s = (s - 1) & 7;
    i1 = i0 + offset[s];
  } while (*i1 == 0 && s != s_end);
  if (s == s_end) {  // a single pixel
    *i0 = kRightEdge;
    points_.push_back(pt);
  } else {
    int8_t *i3 = i0, *i4 = nullptr;
    for (;;) {
      s_end = s;
      // The next border pixel: counter-clockwise from the one we came from.
      while (s < 15) {
        i4 = i3 + offset[++s];
        if (*i4 != 0) break;
      }
      s &= 7;
      if (static_cast<unsigned>(s - 1) < static_cast<unsigned>(s_end)) *i3 = kRightEdge;
      else if (*i3 == 1) *i3 = kVisited;
      points_.push_back(pt);
      pt += kDirection[s];
      if (i4 == i0 && i3 == i1) break;
      i3 = i4;
      s = (s + 4) & 7;
    }
  }
  spans_.emplace_back(first, static_cast<int>(points_.size()) - first);
}

void ContourFinder::find(cv::Mat &image) {
  CV_Assert(image.type() == CV_8UC1 && image.rows >= 3 && image.cols >= 3);
  points_.clear();
  spans_.clear();
  const Neighbours n(static_cast<int>(image.step[0]));
  const int width = image.cols - 1, height = image.rows - 1;  // the frame is not scanned
  // The frame must be background for the border following to stay inside the image.
  std::memset(image.ptr<uint8_t>(0), 0, image.cols);
  std::memset(image.ptr<uint8_t>(image.rows - 1), 0, image.cols);
  for (int y = 1; y < height; ++y) image.at<uint8_t>(y, 0) = image.at<uint8_t>(y, width) = 0;
  for (int y = 1; y < height; ++y) {  // foreground as 1, as OpenCV thresholds it
    uint8_t *row = image.ptr<uint8_t>(y);
    for (int x = 1; x < width; ++x) row[x] = row[x] != 0;
  }
  for (int y = 1; y < height; ++y) {
    int8_t *row = reinterpret_cast<int8_t *>(image.ptr<uint8_t>(y));
    int prev = 0;
    for (int x = 1; x < width; ++x) {
      // Skip the run of pixels equal to prev, 16 at a time where possible (as OpenCV does).
#if CV_SIMD128
      const cv::v_int8x16 run = cv::v_setall_s8(static_cast<int8_t>(prev));
      while (x + 16 <= width && cv::v_check_all(cv::v_load(row + x) == run)) x += 16;
#endif
      while (x < width && row[x] == prev) ++x;
      if (x >= width) break;
      const int p = row[x];
      if (prev == 0 && p == 1) {  // an outer border starts at x
        follow(row + x, n.offset, cv::Point(x - 1, y - 1), false);
        prev = row[x];  // its mark
      } else if (p == 0 && prev >= 1) {  // a hole's border starts at x - 1 (unless followed on its right)
        follow(row + x - 1, n.offset, cv::Point(x - 2, y - 1), true);
        prev = 0;
      } else {
        prev = p;
      }
    }
  }
  // cv::findContours lists them last found first (each new one goes to the front).
  std::reverse(spans_.begin(), spans_.end());
}

}  // namespace uwar::imgproc
