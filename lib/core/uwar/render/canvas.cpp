#include "uwar/render/canvas.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

namespace uwar::render {

namespace {
constexpr int kShift = 4;  // fractional bits of OpenCV's fixed-point drawing

// BT.601 limited range, as videoconvert uses for SD and our tests' frames.
cv::Vec3d bgr_to_yuv(const cv::Scalar &bgr) {
  const double b = bgr[0], g = bgr[1], r = bgr[2];
  const double y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255;
  const double u = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255;
  const double v = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255;
  return {y, u, v};
}
}  // namespace

void Canvas::set_packed(const cv::Mat &view, const imgproc::PackedLayout &layout) {
  targets_.clear();
  Target t;
  t.view = view;
  t.layout = layout;
  targets_.push_back(t);
  width_ = view.cols;
  height_ = view.rows;
}

void Canvas::set_planar(const cv::Mat &y, const cv::Mat &u, const cv::Mat &v) {
  targets_.clear();
  targets_.push_back({y, 1.0, 1.0, Target::Y, {}});
  targets_.push_back({u, (double) u.cols / y.cols, (double) u.rows / y.rows, Target::U, {}});
  targets_.push_back({v, (double) v.cols / y.cols, (double) v.rows / y.rows, Target::V, {}});
  width_ = y.cols;
  height_ = y.rows;
}

void Canvas::set_gray(const cv::Mat &y) {
  targets_.clear();
  targets_.push_back({y, 1.0, 1.0, Target::Y, {}});
  width_ = y.cols;
  height_ = y.rows;
}

void Canvas::set_nv(const cv::Mat &y, const cv::Mat &uv, bool v_first) {
  targets_.clear();
  targets_.push_back({y, 1.0, 1.0, Target::Y, {}});
  targets_.push_back({uv, (double) uv.cols / y.cols, (double) uv.rows / y.rows, v_first ? Target::VU : Target::UV, {}});
  width_ = y.cols;
  height_ = y.rows;
}

cv::Scalar Canvas::colour_for(const Target &t, const cv::Scalar &bgr) const {
  if (t.kind == Target::PACKED) {
    cv::Scalar c(255, 255, 255, 255);  // alpha / padding byte opaque
    c[t.layout.r] = bgr[2];
    c[t.layout.g] = bgr[1];
    c[t.layout.b] = bgr[0];
    return c;
  }
  const cv::Vec3d yuv = bgr_to_yuv(bgr);
  switch (t.kind) {
    case Target::Y: return cv::Scalar(yuv[0]);
    case Target::U: return cv::Scalar(yuv[1]);
    case Target::V: return cv::Scalar(yuv[2]);
    case Target::UV: return cv::Scalar(yuv[1], yuv[2]);
    default: return cv::Scalar(yuv[2], yuv[1]);
  }
}

void Canvas::to_fixed(const std::vector<cv::Point2f> &pts, double sx, double sy) {
  fixed_.resize(pts.size());
  // Pixel centres: x' + 0.5 = (x + 0.5) * scale.
  for (size_t i = 0; i < pts.size(); ++i)
    fixed_[i] = cv::Point((int) std::lround(((pts[i].x + 0.5) * sx - 0.5) * (1 << kShift)),
                          (int) std::lround(((pts[i].y + 0.5) * sy - 0.5) * (1 << kShift)));
}

// Lines keep their full width along the plane's finer axis (a 4:2:2 chroma line is as wide
// as the luma line vertically and covers it horizontally).
static int plane_thickness(int thickness, double sx, double sy) {
  return std::max(1, (int) std::lround(thickness * std::max(sx, sy)));
}

void Canvas::line(cv::Point2f a, cv::Point2f b, const cv::Scalar &bgr, int thickness) {
  polyline({a, b}, false, bgr, thickness);
}

void Canvas::polyline(const std::vector<cv::Point2f> &pts, bool closed, const cv::Scalar &bgr, int thickness) {
  if (pts.size() < 2) return;
  for (Target &t : targets_) {
    to_fixed(pts, t.sx, t.sy);
    const cv::Point *p = fixed_.data();
    const int n = (int) fixed_.size();
    cv::polylines(t.view, &p, &n, 1, closed, colour_for(t, bgr), plane_thickness(thickness, t.sx, t.sy),
                  cv::LINE_AA, kShift);
  }
}

void Canvas::fill(const std::vector<cv::Point2f> &pts, const cv::Scalar &bgr) {
  if (pts.size() < 3) return;
  for (Target &t : targets_) {
    to_fixed(pts, t.sx, t.sy);
    const cv::Point *p = fixed_.data();
    const int n = (int) fixed_.size();
    cv::fillPoly(t.view, &p, &n, 1, colour_for(t, bgr), cv::LINE_AA, kShift);
  }
}

void Canvas::text(const std::string &s, cv::Point2f org, double scale, const cv::Scalar &bgr, int thickness) {
  for (Target &t : targets_) {
    if (std::abs(t.sx - t.sy) > 1e-9) {
      text_resampled(t, s, cv::Point((int) std::lround(org.x), (int) std::lround(org.y)), scale, colour_for(t, bgr),
                     thickness);
      continue;
    }
    const cv::Point o((int) std::lround(org.x * t.sx), (int) std::lround(org.y * t.sy));
    cv::putText(t.view, s, o, cv::FONT_HERSHEY_SIMPLEX, scale * t.sx, colour_for(t, bgr),
                std::max(1, (int) std::lround(thickness * t.sx)), cv::LINE_AA);
  }
}

void Canvas::text_resampled(Target &t, const std::string &s, cv::Point org, double scale, const cv::Scalar &colour,
                            int thickness) {
  // Integer subsampling factors (4:2:2: 2 x 1), the text's box at full resolution on
  // multiples of them, so the box maps onto whole plane pixels.
  const int fx = std::max(1, (int) std::lround(1 / t.sx)), fy = std::max(1, (int) std::lround(1 / t.sy));
  int baseline = 0;
  const cv::Size size = cv::getTextSize(s, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline);
  const int m = thickness + 2;
  int x0 = org.x - m, y0 = org.y - size.height - m, x1 = org.x + size.width + m, y1 = org.y + baseline + m;
  x0 = std::max(0, x0 - ((x0 % fx) + fx) % fx);
  y0 = std::max(0, y0 - ((y0 % fy) + fy) % fy);
  x1 = std::min(t.view.cols * fx, x1 + (fx - x1 % fx) % fx);
  y1 = std::min(t.view.rows * fy, y1 + (fy - y1 % fy) % fy);
  if (x1 <= x0 || y1 <= y0) return;
  if (mask_.rows < t.view.rows * fy || mask_.cols < t.view.cols * fx) mask_.create(t.view.rows * fy, t.view.cols * fx, CV_8UC1);
  if (cmask_.rows < t.view.rows || cmask_.cols < t.view.cols) cmask_.create(t.view.rows, t.view.cols, CV_8UC1);
  const cv::Rect box(x0, y0, x1 - x0, y1 - y0), cbox(x0 / fx, y0 / fy, (x1 - x0) / fx, (y1 - y0) / fy);
  cv::Mat mask = mask_(box), cmask = cmask_(cbox);
  mask.setTo(0);
  cv::putText(mask, s, org - box.tl(), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255), thickness, cv::LINE_AA);
  cv::resize(mask, cmask, cbox.size(), 0, 0, cv::INTER_AREA);  // into the scratch: no allocation
  const int channels = t.view.channels();
  for (int r = 0; r < cbox.height; ++r) {
    const uint8_t *a = cmask.ptr<uint8_t>(r);
    uint8_t *p = t.view.ptr<uint8_t>(cbox.y + r) + (size_t) cbox.x * channels;
    for (int c = 0; c < cbox.width; ++c, p += channels) {
      if (!a[c]) continue;
      for (int k = 0; k < channels; ++k)
        p[k] = cv::saturate_cast<uint8_t>(p[k] + (colour[k] - p[k]) * (a[c] / 255.0));
    }
  }
}

void SceneDrawer::set_model(Model model, double scale, const cv::Vec3d &offset, const cv::Vec3d &rotation_deg) {
  model_ = std::move(model);
  const double d = CV_PI / 180;
  cv::Matx33d rx, ry, rz;
  cv::Rodrigues(cv::Vec3d(rotation_deg[0] * d, 0, 0), rx);
  cv::Rodrigues(cv::Vec3d(0, rotation_deg[1] * d, 0), ry);
  cv::Rodrigues(cv::Vec3d(0, 0, rotation_deg[2] * d), rz);
  const cv::Matx33d r = rz * ry * rx;  // X first
  placed_.resize(model_.vertices.size());
  for (size_t i = 0; i < placed_.size(); ++i) {
    const cv::Vec3d v(model_.vertices[i].x, model_.vertices[i].y, model_.vertices[i].z);
    const cv::Vec3d p = r * (v * scale) + offset;
    placed_[i] = cv::Point3f((float) p[0], (float) p[1], (float) p[2]);
  }
}

void SceneDrawer::project_model(const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                                std::vector<cv::Point2f> &out) {
  cv::projectPoints(placed_, rvec, tvec, camera.camera_matrix, camera.distortion_mat(), out);
}

void SceneDrawer::draw_model(Canvas &canvas, const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec) {
  if (placed_.empty()) return;
  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  cam_.resize(placed_.size());
  for (size_t i = 0; i < placed_.size(); ++i) {
    const cv::Vec3d p = r * cv::Vec3d(placed_[i].x, placed_[i].y, placed_[i].z) + tvec;
    cam_[i] = cv::Point3f((float) p[0], (float) p[1], (float) p[2]);
  }
  cv::projectPoints(placed_, rvec, tvec, camera.camera_matrix, camera.distortion_mat(), px_);
  order_.clear();
  for (size_t f = 0; f < model_.faces.size(); ++f) {
    const auto &idx = model_.faces[f].vertices;
    float z = 0;
    bool in_front = true;
    for (int v : idx) {
      z += cam_[v].z;
      in_front &= cam_[v].z > 1e-3f;
    }
    if (in_front) order_.emplace_back(z / idx.size(), (int) f);
  }
  // Painter's algorithm: far faces first, near ones painted over them.
  std::sort(order_.begin(), order_.end(), [](const auto &a, const auto &b) { return a.first > b.first; });
  const cv::Vec3f light = cv::normalize(cv::Vec3f(-0.4f, -0.7f, -0.6f));  // towards the light, camera frame
  for (const auto &entry : order_) {
    const Model::Face &face = model_.faces[entry.second];
    const cv::Point3f a = cam_[face.vertices[0]];
    cv::Vec3f n(0, 0, 0);
    for (size_t k = 1; k + 1 < face.vertices.size(); ++k) {
      const cv::Point3f e1 = cam_[face.vertices[k]] - a, e2 = cam_[face.vertices[k + 1]] - a;
      n += cv::Vec3f(e1.cross(e2));
    }
    const float len = (float) cv::norm(n);
    if (len < 1e-12f) continue;
    n /= len;
    const float lambert = std::abs(n.dot(light));  // two-sided: OBJ windings vary
    const double shade = 0.35 + 0.65 * lambert;
    poly_.clear();
    for (int v : face.vertices) poly_.push_back(px_[v]);
    canvas.fill(poly_, face.bgr * shade);
  }
}

void SceneDrawer::draw_axes(Canvas &canvas, const pose::Calibration &camera, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                            double length, int thickness) {
  const float l = (float) length;
  axes_obj_.assign({{0, 0, 0}, {l, 0, 0}, {0, l, 0}, {0, 0, l}});
  cv::projectPoints(axes_obj_, rvec, tvec, camera.camera_matrix, camera.distortion_mat(), axes_px_);
  const auto &px = axes_px_;
  canvas.line(px[0], px[1], cv::Scalar(0, 0, 255), thickness);
  canvas.line(px[0], px[2], cv::Scalar(0, 255, 0), thickness);
  canvas.line(px[0], px[3], cv::Scalar(255, 0, 0), thickness);
}

}  // namespace uwar::render
