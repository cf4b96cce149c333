// UWARUco: ArUco's square-marker detection adapted to underwater images, after Čejka,
// Bruno, Skarlatos and Liarokapis, "Detecting Square Markers in Underwater Environments",
// Remote Sensing 11(4):459, 2019. Our own implementation (not cv::aruco::detectMarkers):
// several adaptive-threshold passes, each masked by a block-wise brightness and noise
// mask whose thresholds follow the markers of the previous frame; contours -> convex
// quads -> bits (uwar::MarkerDecoder); passes merged; sub-pixel corners.
// docs/uwaruco.md says which parts follow the paper and which are our reading of it.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/detect/detector.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/imgproc/resize.hpp"
#include "uwar/imgproc/contours.hpp"
#include "uwar/marker.hpp"
#include "uwar/detect/marker_bits.hpp"

namespace uwar::detect {

// Every length in pixels is given for an image whose longer side is reference_side
// (1920: 1080p) and scaled linearly with the actual image (a 640x480 frame uses a third).
struct UwArucoParams {
  int reference_side = 1920;

  // Frames whose longer side exceeds this are searched for contours in a copy shrunk to it
  // (INTER_AREA); bits and sub-pixel corners are still read in the full frame. 0: never.
  // Windows and blocks scale with the searched image. 960 halves 1080p.
  int max_search_side = 960;

  // The searched image is smoothed by a box of this side (searched pixels; 0 or 1: not) before
  // the threshold passes: at a low threshold_constant the sensor noise makes most of the
  // contours (uwtrack's acquisition, docs/uwtrack.md). Bits and corners are read unsmoothed.
  int search_blur = 0;

  // Adaptive-threshold passes: a pixel is foreground when it is darker than the mean of its
  // window minus threshold_constant. The 1080p windows 9/39/69 become ArUco's own 3/13/23
  // at 640x480. Scaled windows are odd and at least 3.
  std::vector<int> threshold_windows{9, 39, 69};
  double threshold_constant = 4.0;  // grey levels, not scaled (ArUco: 7)
  // In dark water the constant shrinks with the local mean above the frame's black level:
  // min(threshold_constant, 1 + floor((mean - black) / 4)), a contrast relative to the light
  // (Weber's), below 4 x (constant - 1) grey levels above black. black: the 0.5th percentile
  // of the searched image (video's black is 16, not 0). A marker on a torch's spot's dim side
  // has 7-8 grey levels between its black border (Y 17) and the sheet (24): with a constant of
  // 4 only the pixels whose window is more than half sheet count as dark, and its outline
  // never closes.
  bool dark_threshold = false;

  // Mask: the image is cut into blocks of block_size pixels; a block's minimum and maximum
  // are taken over itself and mask_radius blocks around it. A block is kept when
  // max >= brightness threshold and max - min >= noise threshold.
  int block_size = 12;   // -> 4 px at 640x480 (the paper's quarter-size min/max images)
  int mask_radius = 1;   // blocks on each side

  // Frame-to-frame feedback: the thresholds come from the markers found in the previous
  // frame: brightness = brightness_factor x the dimmest marker's maximum, noise =
  // noise_factor x the lowest marker contrast (max - min). No marker last frame: no mask.
  bool feedback = true;
  double brightness_factor = 0.5;
  // 0.4, not 0.5: in env2's haze (docs/performance.md) the next-farther markers of an
  // approach have less than half the lowest contrast of those found, and 0.5 masked 20 %
  // of the markers found without a mask (98 against 124 of 2,687); 0.4 keeps 122.
  double noise_factor = 0.4;
  // ... and at most these (grey levels): about what a marker needs to be found at all (no
  // outline closes below 12-14 grey levels of contrast with the constant of 4). Under a
  // diver's torch the markers found first are those in the spot, ten times brighter than the
  // others: 0.5 x the dimmest one's maximum masked every marker outside the spot in every later
  // frame (the still scenes' env3 board: the centre marker found, the eight others never).
  // 8 / 6 found the same on the still scenes and cost 1.4 ms more per 1080p frame (the mask
  // then keeps the seabed's texture), 32 / 16 found 3 % fewer in env2 (docs/uwaruco.md).
  double brightness_cap = 24.0;
  double noise_cap = 12.0;
  // Fixed thresholds used when feedback is off (0 and 0: no mask at all).
  double fixed_brightness_threshold = 0.0;
  double fixed_noise_threshold = 0.0;

  // Candidate quads, as ArUco's DetectorParameters of the same names.
  double min_marker_perimeter_rate = 0.03;   // of the longer image side
  double max_marker_perimeter_rate = 4.0;
  double polygonal_approx_accuracy_rate = 0.03;
  double min_corner_distance_rate = 0.05;    // of the perimeter
  int min_distance_to_border = 3;            // pixels, not scaled

  // Sub-pixel corners: cv::cornerSubPix with a half-window of subpix_window_rate x the
  // marker's cell side (at least 2 px), so that it never reaches the next cell's corner.
  bool subpix = true;
  double subpix_window_rate = 0.4;
  int subpix_max_iterations = 30;
  double subpix_accuracy = 0.01;
  // A refined corner further than this from its contour corner is not trusted (pixels of
  // the searched image).
  double subpix_max_shift = 1.0;
  // ... unless the marker is large: a corner may move up to this fraction of its cell (full
  // frame pixels) when the marker still reads as its id on the refined corners, no worse. A
  // large marker's contour corner from the half-size search is off by more than 2 px under
  // motion blur (the still underwater scenes: 280-px markers 7-8 px off, no corner refined).
  double subpix_max_shift_cell = 0.2;
  // Markers whose cells are smaller than this (pixels) keep their contour corners.
  double subpix_min_cell = 6.0;

  DecodeParams decode;
};

// What the mask of the next frame will use; exposed for tests and debugging.
struct UwArucoFeedback {
  bool masking = false;
  double brightness_threshold = 0.0;
  double noise_threshold = 0.0;
};

class UwArucoDetector final : public MarkerDetector {
 public:
  // Throws uwar::Error naming the bad value when params are unusable.
  UwArucoDetector(cv::Ptr<cv::aruco::Dictionary> dict, const UwArucoParams &params);
  void detect(const cv::Mat &gray, Markers &out) override;

  // Forgets the previous frame's markers: the next frame is searched without a mask
  // (unless fixed thresholds are set).
  void reset() override;
  // The candidate quads of the last detect() that did not decode (contour order, full-frame
  // pixels), one per place: a candidate inside a decoded marker or inside an earlier
  // rejected one (the same quad seen by another threshold pass) is left out.
  const std::vector<Quad> &rejected() const override { return rejected_; }

  const UwArucoFeedback &feedback() const { return next_; }
  const UwArucoParams &parameters() const { return params_; }

 private:
  struct Candidate {
    std::array<cv::Point2f, 4> quad;
    float perimeter;  // contour pixels
    float area;       // of the quad
  };
  struct Found {
    Marker marker;
    float perimeter, area;
    int order;  // index of its candidate
  };

  void build_mask(const cv::Mat &gray, const UwArucoFeedback &fb, int block);
  void threshold_pass(const cv::Mat &gray, int window, bool masked);
  int black_level(const cv::Mat &search) const;
  void collect_candidates(const cv::Mat &search, cv::Point2f to_full);
  void decode_and_merge(const cv::Mat &gray, Markers &out);
  void refine_corners(const cv::Mat &gray, Markers &markers, cv::Point2f to_full);
  void update_feedback(const cv::Mat &gray, const Markers &markers);

  cv::Ptr<cv::aruco::Dictionary> dict_;
  UwArucoParams params_;
  MarkerDecoder decoder_;
  UwArucoFeedback next_;  // thresholds for the next frame

  // Scratch reused across frames (reallocated only when the frame size changes).
  cv::Mat block_min_, block_max_, block_min_e_, block_max_d_, block_mask_, mask_;
  cv::Mat row_min_, row_max_;
  cv::Mat threshold_lut_;  // v -> v - threshold_constant, saturated, as cv::subtract does
  cv::Mat frame_lut_;      // the same with the dark threshold of this frame's black level
  int black_ = 0;          // this frame's black level (dark_threshold)
  std::vector<int> colsum_;
  imgproc::AreaResizeScratch area_scratch_;
  cv::Mat search_, smooth_, mean_;
  // The threshold image with a 1-pixel frame of zeros (what findContours needs), and its
  // interior, which the passes write.
  cv::Mat bordered_, binary_;
  // Contours as cv::findContours(RETR_LIST, CHAIN_APPROX_NONE) finds them, in buffers kept
  // across frames (OpenCV's allocated 281 times per 1080p frame).
  imgproc::ContourFinder contours_;
  std::vector<cv::Point> approx_;
  std::vector<Candidate> candidates_;
  std::vector<Found> found_;
  std::vector<Quad> rejected_;
  std::vector<std::pair<float, int>> out_area_;  // area and order of each output's quad
  std::vector<cv::Point2f> refine_;
};

}  // namespace uwar::detect
