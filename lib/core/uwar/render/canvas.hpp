// Drawing on a video frame in place, whatever its layout: packed RGB (3 or 4 bytes a pixel)
// planar YUV (4:2:0, 4:2:2, 4:4:4), semi-planar 4:2:0 or grey, where every primitive is
// drawn on the luma plane and, at the chroma planes' scale, on the chroma plane(s) with the
// colour converted to BT.601 YUV. No copy of the frame; colours are given as BGR.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/render/model.hpp"

namespace uwar::render {

class Canvas {
 public:
  void set_packed(const cv::Mat &view, const imgproc::PackedLayout &layout);
  // I420/YV12 (u and v separate) or NV12/NV21 (uv interleaved, v_first for NV21).
  void set_yuv420(const cv::Mat &y, const cv::Mat &u, const cv::Mat &v) { set_planar(y, u, v); }
  // Any planar Y'CbCr: the chroma scale is taken from the planes' sizes (Y42B: half width,
  // full height; Y444: full size).
  void set_planar(const cv::Mat &y, const cv::Mat &u, const cv::Mat &v);
  // GRAY8: the colour's BT.601 luma only.
  void set_gray(const cv::Mat &y);
  void set_nv(const cv::Mat &y, const cv::Mat &uv, bool v_first);

  int width() const { return width_; }
  int height() const { return height_; }
  void line(cv::Point2f a, cv::Point2f b, const cv::Scalar &bgr, int thickness);
  void polyline(const std::vector<cv::Point2f> &pts, bool closed, const cv::Scalar &bgr, int thickness);
  void fill(const std::vector<cv::Point2f> &pts, const cv::Scalar &bgr);  // any simple polygon
  void text(const std::string &s, cv::Point2f org, double scale, const cv::Scalar &bgr, int thickness);

 private:
  struct Target {
    cv::Mat view;
    double sx = 1, sy = 1;  // plane size / frame size
    enum Kind { PACKED, Y, U, V, UV, VU } kind = PACKED;
    imgproc::PackedLayout layout;
  };
  cv::Scalar colour_for(const Target &t, const cv::Scalar &bgr) const;
  void to_fixed(const std::vector<cv::Point2f> &pts, double sx, double sy);
  // Text on a plane scaled differently along x and y (4:2:2 chroma): drawn at full
  // resolution into mask_, averaged down into cmask_ and blended in.
  void text_resampled(Target &t, const std::string &s, cv::Point org, double scale, const cv::Scalar &colour,
                      int thickness);
  std::vector<Target> targets_;
  std::vector<cv::Point> fixed_;  // scratch, 4 fractional bits
  cv::Mat mask_, cmask_;          // scratch, frame and plane sized (reallocated when those change)
  int width_ = 0, height_ = 0;
};

// Projects and draws things in 3D. Keeps its scratch buffers across frames.
class SceneDrawer {
 public:
  // Model pose in the target frame: p = R(rotation_deg, X then Y then Z) * (scale * v) + offset.
  void set_model(Model model, double scale, const cv::Vec3d &offset, const cv::Vec3d &rotation_deg);
  const Model &model() const { return model_; }
  // Filled faces, Lambert-shaded with a fixed light, painted far to near.
  void draw_model(Canvas &canvas, const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec);
  // X red, Y green, Z blue, `length` metres.
  void draw_axes(Canvas &canvas, const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                 double length, int thickness);
  // The pixels the model's placed vertices project to (for tests and debugging).
  void project_model(const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                     std::vector<cv::Point2f> &out);

 private:
  Model model_;
  std::vector<cv::Point3f> placed_;  // model vertices in the target frame
  std::vector<cv::Point3f> cam_;     // in the camera frame
  std::vector<cv::Point2f> px_;
  std::vector<std::pair<float, int>> order_;
  std::vector<cv::Point2f> poly_;
  std::vector<cv::Point3f> axes_obj_;
  std::vector<cv::Point2f> axes_px_;
};

}  // namespace uwar::render
