#include "uwar/pose/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

#include "uwar/io/storage_file.hpp"
#include "uwar/error.hpp"

namespace uwar::pose {

namespace {

[[noreturn]] void fail(const std::string &path, const std::string &what) {
  throw Error("calibration file '" + path + "': " + what);
}

std::string trim(const std::string &s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool parse_number(const std::string &text, double *out) {
  const std::string t = trim(text);
  if (t.empty()) return false;
  char *end = nullptr;
  *out = std::strtod(t.c_str(), &end);
  return end && *end == '\0' && std::isfinite(*out);
}

// Image sizes beyond this are not a camera's (and would overflow int arithmetic later).
constexpr double kMaxDimension = 1 << 20;

void check(const Calibration &c, const std::string &path) {
  // NaN/inf would pass the focal-length tests below and poison every pose.
  for (double v : c.camera_matrix.val)
    if (!std::isfinite(v)) fail(path, "camera_matrix: every entry must be a finite number");
  for (double v : c.distortion)
    if (!std::isfinite(v)) fail(path, "distortion_coefficients: every entry must be a finite number");
  if (!(c.fx() > 0)) fail(path, "camera_matrix: focal length fx must be positive (is " + std::to_string(c.fx()) + ")");
  if (!(c.fy() > 0)) fail(path, "camera_matrix: focal length fy must be positive (is " + std::to_string(c.fy()) + ")");
  if (c.width < 0 || c.height < 0) fail(path, "image_width/image_height must not be negative");
}

// camera_matrix / distortion_coefficients: an OpenCV matrix (!!opencv-matrix or type_id,
// with rows, cols, dt and data), ROS's {rows, cols, data}, or a plain list of numbers.
std::vector<double> read_numbers(const io::StorageNode &root, const std::string &key, size_t min_count,
                                 size_t max_count, const std::string &path) {
  const io::StorageNode *n = root.find(key);
  if (!n) fail(path, "missing key '" + key + "'");
  auto bad = [&](int line, const std::string &why) { fail(path, "line " + std::to_string(line) + ": " + key + ": " + why); };
  const std::string entries = "rows x cols must be 1 to " + std::to_string(max_count) + " entries";
  const io::StorageNode *data = n;
  long long rows = -1, cols = -1;
  if (n->is_map()) {
    const bool opencv = n->type == "opencv-matrix";
    for (const char *dim : {"rows", "cols"}) {
      const io::StorageNode *d = n->find(dim);
      long long v = 0;
      if (!d && opencv) bad(n->line, std::string("an opencv-matrix needs '") + dim + "'");
      // (an empty matrix, rows or cols 0, is what OpenCV and ROS write for no distortion)
      if (d && !d->integer(&v, min_count == 0 ? 0 : 1, (long long) max_count)) bad(d->line, entries);
      (dim[0] == 'r' ? rows : cols) = d ? v : -1;
    }
    if (rows > 0 && cols > 0 && rows * cols > (long long) max_count) bad(n->line, entries);
    const io::StorageNode *dt = n->find("dt");
    if (dt && (!dt->is_scalar() || dt->text.size() != 1 || !std::strchr("ucwsifd", dt->text[0])))
      bad(dt->line, "dt must be one type letter (u, c, w, s, i, f, d)");
    if (!dt && opencv) bad(n->line, "an opencv-matrix needs 'dt'");
    data = n->find("data");
    if (!data) bad(n->line, "missing 'data: [...]'");
  }
  std::vector<const io::StorageNode *> values;
  if (data->is_scalar()) values.push_back(data);
  else if (!data->is_sequence() && data->kind != io::StorageNode::Kind::Empty) bad(data->line, "expected a list of numbers");
  for (const io::StorageNode &v : data->items) {  // a flat list, or a list of rows
    if (v.is_sequence()) for (const io::StorageNode &w : v.items) values.push_back(&w);
    else values.push_back(&v);
    if (values.size() > max_count) break;
  }
  if (values.size() < min_count || values.size() > max_count)
    bad(data->line, "expected " + std::to_string(min_count) +
                        (min_count == max_count ? "" : " to " + std::to_string(max_count)) + " numbers, got " +
                        (values.size() > max_count ? "more" : std::to_string(values.size())));
  if (rows > 0 && cols > 0 && (size_t) (rows * cols) != values.size())
    bad(data->line, "rows x cols is " + std::to_string(rows * cols) + " but data holds " + std::to_string(values.size()));
  std::vector<double> out;
  for (const io::StorageNode *v : values) {
    double x;
    if (!v->number(&x))
      bad(v->line, "every entry must be a finite number ('" + io::shown(v->text) + "' is not" +
                       (v->quoted ? ": it is quoted, a text)" : v->is_scalar() ? ")" : ": it is a list or map)"));
    out.push_back(x);
  }
  return out;
}

}  // namespace

Calibration Calibration::scaled_to(int new_width, int new_height) const {
  if (width <= 0 || height <= 0 || (width == new_width && height == new_height)) return *this;
  Calibration c = *this;
  const double sx = (double) new_width / width, sy = (double) new_height / height;
  // Pixel centres: x' + 0.5 = (x + 0.5) * s.
  c.camera_matrix(0, 0) *= sx;
  c.camera_matrix(0, 1) *= sx;
  c.camera_matrix(0, 2) = (cx() + 0.5) * sx - 0.5;
  c.camera_matrix(1, 1) *= sy;
  c.camera_matrix(1, 2) = (cy() + 0.5) * sy - 0.5;
  c.width = new_width;
  c.height = new_height;
  return c;
}

Calibration load_calibration(const std::string &path) {
  const io::StorageNode root = io::read_storage_file(path, "calibration file");
  if (!root.is_map()) fail(path, "expected keys camera_matrix and distortion_coefficients at the top level");
  Calibration c;
  const std::vector<double> k = read_numbers(root, "camera_matrix", 9, 9, path);
  for (int i = 0; i < 9; ++i) c.camera_matrix(i / 3, i % 3) = k[i];
  // uwar's poses use OpenCV's standard model (k1, k2, p1, p2, k3): a calibration of another
  // model (fisheye, or rational with k4..k6 set) would give wrong poses, so it is refused.
  if (const io::StorageNode *model = root.find("distortion_model")) {
    const std::string m = model->is_scalar() ? model->text : "";
    if (m != "plumb_bob" && m != "rational_polynomial" && m != "radtan")
      fail(path, "line " + std::to_string(model->line) + ": distortion_model '" + io::shown(m) +
                     "' is not supported (uwar uses OpenCV's standard model: plumb_bob / radtan)");
  }
  const std::vector<double> d = read_numbers(root, "distortion_coefficients", 0, 14, path);
  for (size_t i = 0; i < std::min<size_t>(5, d.size()); ++i) c.distortion[i] = d[i];
  for (size_t i = 5; i < d.size(); ++i)
    if (d[i] != 0)
      fail(path, "line " + std::to_string(root.find("distortion_coefficients")->line) +
                     ": distortion_coefficients: coefficient " + std::to_string(i + 1) + " is " + std::to_string(d[i]) +
                     "; uwar uses OpenCV's standard model (k1, k2, p1, p2, k3), so coefficients beyond the 5th must be 0");
  for (const char *key : {"image_width", "image_height"}) {
    const io::StorageNode *n = root.find(key);
    long long v = 0;
    if (!n) continue;
    if (!n->integer(&v, 0, (long long) kMaxDimension))
      fail(path, "line " + std::to_string(n->line) + ": " + key + ": '" + io::shown(n->text) + "' is not an integer in 0.." +
                     std::to_string((long long) kMaxDimension));
    (std::string(key) == "image_width" ? c.width : c.height) = (int) v;
  }
  check(c, path);
  return c;
}

std::array<double, 5> parse_distortion(const std::string &text) {
  std::array<double, 5> d{};
  if (trim(text).empty()) return d;
  std::stringstream ss(text);
  std::string item;
  size_t i = 0;
  while (std::getline(ss, item, ',')) {
    if (i >= 5) throw Error("distortion '" + text + "': more than 5 values (k1,k2,p1,p2,k3)");
    double v;
    if (!parse_number(item, &v)) throw Error("distortion '" + text + "': '" + trim(item) + "' is not a number");
    d[i++] = v;
  }
  return d;
}

Calibration calibration_from_values(double fx, double fy, double cx, double cy,
                                    const std::string &distortion) {
  if (!(fx > 0) || !(fy > 0))
    throw Error("focal length must be positive (fx " + std::to_string(fx) + ", fy " + std::to_string(fy) + ")");
  Calibration c;
  c.camera_matrix = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  c.distortion = parse_distortion(distortion);
  return c;
}

Calibration calibration_from_fov(double fov_deg, int width, int height) {
  if (!(fov_deg > 0 && fov_deg < 180)) throw Error("approximate-fov " + std::to_string(fov_deg) + " is not in (0, 180) degrees");
  const double f = 0.5 * width / std::tan(0.5 * fov_deg * CV_PI / 180.0);
  Calibration c;
  c.camera_matrix = cv::Matx33d(f, 0, 0.5 * (width - 1), 0, f, 0.5 * (height - 1), 0, 0, 1);
  c.width = width;
  c.height = height;
  return c;
}

}  // namespace uwar::pose
