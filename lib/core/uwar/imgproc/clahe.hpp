// CLAHE of an 8-bit plane, in place and without per-frame heap allocation: OpenCV 4.6's
// cv::CLAHE allocates its LUT bodies, index buffers and (when the size is not a multiple of
// the grid) a bordered copy of the frame on every call.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/error.hpp"

namespace uwar::imgproc {

// The arguments of Clahe::apply, checked alike by both builds (uwar's and the reference
// build's cv::CLAHE): throws uwar::Error on another type than CV_8UC1, a grid under 1x1, or
// a clip limit whose bin limit does not fit in an int. Returns OpenCV's bin limit:
// clip_limit x tile area / 256 truncated, at least 1, the tiles those of the padded image
// (see the class); 0 for no limit (clip_limit <= 0) or an empty image.
inline int clahe_bin_limit(const cv::Mat &y, double clip_limit, int tiles_x, int tiles_y) {
  if (y.type() != CV_8UC1) throw Error("CLAHE: the image must be 8-bit single-channel");
  if (tiles_x < 1 || tiles_y < 1)
    throw Error("CLAHE: the tile grid must be at least 1x1, not " + std::to_string(tiles_x) + "x" +
                std::to_string(tiles_y));
  if (y.empty() || !(clip_limit > 0.0)) return 0;
  // OpenCV pads by tiles - size % tiles in both directions as soon as one is not a multiple.
  const bool padded = y.cols % tiles_x != 0 || y.rows % tiles_y != 0;
  const double tile_area = (double) (y.cols / tiles_x + padded) * (y.rows / tiles_y + padded);
  const double c = clip_limit * tile_area / 256;
  if (!(c < 2147483648.0)) throw Error("CLAHE: clip limit " + std::to_string(clip_limit) + " is too large");
  return std::max((int) c, 1);
}

// Contrast-limited adaptive histogram equalization on a tiles_x x tiles_y grid, bit-identical
// to cv::createCLAHE(clip_limit, {tiles_x, tiles_y})->apply(y, y) of OpenCV 4.6 for CV_8UC1,
// OpenCV's quirks included: a size that is not a multiple of the grid is padded (histograms
// only) with BORDER_REFLECT_101 by tiles - size % tiles in *both* directions, so the tiles are
// then size / tiles + 1 pixels; clip limits are clip_limit x tile area / 256 truncated, at
// least 1, and clip_limit <= 0 is no limit.
//
// One difference from OpenCV: the view is always isolated. On a ROI of a larger Mat OpenCV's
// padding reads the parent's pixels beyond the ROI; here it reflects inside the view (as
// OpenCV does on a plain header over a plane, which is what the elements pass).
//
// All scratch (LUTs, histograms, column tables) is kept in the object and reused: nothing is
// allocated once a frame of the same size and grid has been seen.
class Clahe {
 public:
  // y: CV_8UC1, any size and stride, written in place. tiles_x, tiles_y >= 1; any size is
  // accepted, also one smaller than the grid (OpenCV pads it as above). Throws uwar::Error
  // on another type, tiles < 1, or a clip limit whose bin limit does not fit in an int.
  void apply(cv::Mat &y, double clip_limit, int tiles_x, int tiles_y);

 private:
  void configure(int width, int height, int tiles_x, int tiles_y);
  void build_luts(const cv::Mat &y, int clip);
  void interpolate(cv::Mat &y);

  // Geometry of the current configuration.
  int width_ = -1, height_ = -1, tiles_x_ = 0, tiles_y_ = 0;
  int tile_w_ = 0, tile_h_ = 0;  // of the padded image

  // Column runs between tile centres: pixels [x0, x1) blend the LUTs of tiles c1 and c2.
  struct Span {
    int x0, x1, c1, c2;
  };
  std::vector<Span> spans_;
  std::vector<float> xa_, xa1_;  // per column, OpenCV's weights
  // Padded columns beyond the width: their source column (reflected) and tile column.
  std::vector<int> pad_src_, pad_tile_;
  std::vector<int> hist_;                 // tiles_x x 256, one tile row at a time
  std::vector<uint8_t> lut_;              // tiles_x * tiles_y x 256
  std::vector<uint32_t> quad_table_;      // per span: the 4 LUT bytes of each value, packed
  std::vector<uint32_t> row_quads_;       // per column of the current row
};

}  // namespace uwar::imgproc
