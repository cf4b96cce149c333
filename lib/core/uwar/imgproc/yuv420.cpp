#include "uwar/imgproc/yuv420.hpp"

#include <opencv2/imgproc.hpp>

namespace uwar::imgproc {

// True when y, u, v already are OpenCV's I420 layout in one block: then cvtColor reads
// and writes the frame itself, no copy (e.g. GStreamer's I420 when width % 8 == 0).
bool Yuv420Rgb::view_as_packed(const Yuv420Views &f, cv::Mat &packed) const {
  if (f.u.empty() || f.v.empty()) return false;
  const int w = f.y.cols, h = f.y.rows;
  const uint8_t *y = f.y.data;
  if (f.y.step[0] != (size_t) w || f.u.step[0] != (size_t) w / 2 || f.v.step[0] != (size_t) w / 2 ||
      f.u.data != y + (size_t) w * h || f.v.data != f.u.data + (size_t) (w / 2) * (h / 2))
    return false;
  packed = cv::Mat(h * 3 / 2, w, CV_8UC1, const_cast<uint8_t *>(y));
  return true;
}

void Yuv420Rgb::to_rgb(const Yuv420Views &f, cv::Mat &rgb) {
  CV_Assert(f.y.type() == CV_8UC1 && supported(f.y.cols, f.y.rows));
  if (!f.uv.empty()) {  // NV12: OpenCV takes the two planes with their own strides
    cv::cvtColorTwoPlane(f.y, f.uv, rgb, f.v_first ? cv::COLOR_YUV2RGB_NV21 : cv::COLOR_YUV2RGB_NV12);
    return;
  }
  cv::Mat packed;
  if (!view_as_packed(f, packed)) {
    const int w = f.y.cols, h = f.y.rows;
    packed_.create(h * 3 / 2, w, CV_8UC1);
    f.y.copyTo(packed_.rowRange(0, h));
    f.u.copyTo(cv::Mat(h / 2, w / 2, CV_8UC1, packed_.ptr(h)));
    f.v.copyTo(cv::Mat(h / 2, w / 2, CV_8UC1, packed_.ptr(h) + (size_t) (w / 2) * (h / 2)));
    packed = packed_;
  }
  cv::cvtColor(packed, rgb, cv::COLOR_YUV2RGB_I420);
}

void Yuv420Rgb::from_rgb(const cv::Mat &rgb, Yuv420Views &f) {
  CV_Assert(rgb.type() == CV_8UC3 && rgb.cols == f.y.cols && rgb.rows == f.y.rows);
  cv::Mat packed;
  if (view_as_packed(f, packed)) {
    cv::cvtColor(rgb, packed, cv::COLOR_RGB2YUV_I420);  // same size and type: written in place
    CV_Assert(packed.data == f.y.data);
    return;
  }
  const int w = f.y.cols, h = f.y.rows;
  cv::cvtColor(rgb, packed_, cv::COLOR_RGB2YUV_I420);
  packed_.rowRange(0, h).copyTo(f.y);
  const cv::Mat u(h / 2, w / 2, CV_8UC1, packed_.ptr(h));
  const cv::Mat v(h / 2, w / 2, CV_8UC1, packed_.ptr(h) + (size_t) (w / 2) * (h / 2));
  if (!f.uv.empty()) {
    const cv::Mat planes[2] = {f.v_first ? v : u, f.v_first ? u : v};
    cv::merge(planes, 2, f.uv);  // interleave into the NV12/NV21 chroma plane
  } else {
    u.copyTo(f.u);
    v.copyTo(f.v);
  }
}

}  // namespace uwar::imgproc
