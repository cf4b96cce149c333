// Synthetic underwater scene: see scene.hpp and docs/uwscenesrc.md (image formation model).
#include "uwar/scene/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/dictionary.hpp"
#include "uwar/files.hpp"
#include "uwar/marker.hpp"
#include "uwar/parallel_rows.hpp"

namespace uwar {
namespace scene {

namespace {

// Channels are B, G, R throughout (OpenCV order).
struct Water {
  const char *name;
  double kd[3];  // diffuse attenuation of downwelling light K_d, 1/m, at ~475/525/600 nm
  double b;      // scattering coefficient, 1/m (wavelength-flat)
};

// Approximate, rounded K_d of Jerlov's water types (Jerlov 1976, as tabulated by Solonenko &
// Mobley 2015, Appl. Opt. 54(17)); b grows with the particle load from oceanic I to coastal 9C.
const Water kWaters[] = {
    {"I", {0.018, 0.044, 0.22}, 0.03},   {"IA", {0.024, 0.049, 0.24}, 0.04},
    {"IB", {0.030, 0.055, 0.25}, 0.06},  {"II", {0.056, 0.072, 0.27}, 0.10},
    {"III", {0.103, 0.106, 0.30}, 0.20}, {"1C", {0.15, 0.12, 0.31}, 0.30},
    {"3C", {0.25, 0.17, 0.36}, 0.50},    {"5C", {0.38, 0.24, 0.43}, 0.80},
    {"7C", {0.60, 0.36, 0.53}, 1.20},    {"9C", {0.94, 0.55, 0.70}, 1.80},
};

const Water &water_of(const std::string &name) {
  for (const Water &w : kWaters)
    if (name == w.name) return w;
  std::string all;
  for (const Water &w : kWaters) all += std::string(all.empty() ? "" : ", ") + w.name;
  throw Error("unknown water type '" + name + "' (choose one of " + all + ")");
}

// Reflectance of the printed sheet's white and black.
constexpr double kPaperWhite = 0.85, kInkBlack = 0.04;
// Texels per marker cell at the finest texture level; a power of two so that every cell
// edge lies on a texel edge at every mip level (box-filtered edges stay where they are).
constexpr int kTexelsPerCell = 32;
// (levels go down to one texel per cell: 6 levels at 32)
// Sensor: full-well electrons at unit gain and read noise (electrons).
constexpr double kFullWell = 2000.0, kReadNoise = 3.0, kMaxGain = 16.0;

uint64_t mix64(uint64_t x) {  // splitmix64: decorrelates seed + frame
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Marker bitmap (0 black, 255 white), `cells` x `cells` cells of kTexelsPerCell.
struct MarkerArt {
  std::string family;
  int cells = 0;
  int count = 0;
  cv::Ptr<cv::aruco::Dictionary> aruco;
  apriltag_family_t *april = nullptr;
  void (*april_destroy)(apriltag_family_t *) = nullptr;

  ~MarkerArt() {
    if (april) april_destroy(april);
  }
  void draw(int id, cv::Mat &out) const {
    const int side = cells * kTexelsPerCell;
    if (aruco) {
      cv::aruco::drawMarker(aruco, id, side, out, 1);
      return;
    }
    // AprilTag: black square of width_at_border cells; data bits white where set
    // (libapriltag's own tag image layout, bit_x/bit_y relative to the border corner).
    cv::Mat small(cells, cells, CV_8UC1, cv::Scalar(0));
    const uint64_t code = april->codes[id];
    for (uint32_t i = 0; i < april->nbits; ++i)
      if (code & (uint64_t(1) << (april->nbits - i - 1)))
        small.at<uint8_t>((int) april->bit_y[i], (int) april->bit_x[i]) = 255;
    cv::resize(small, out, cv::Size(side, side), 0, 0, cv::INTER_NEAREST);
  }
};

void load_art(const std::string &name, MarkerArt &art) {
  art.family = name;
  if (name == "tag36h11" || name == "tag25h9" || name == "tag16h5") {
    if (name == "tag36h11") {
      art.april = tag36h11_create();
      art.april_destroy = tag36h11_destroy;
    } else if (name == "tag25h9") {
      art.april = tag25h9_create();
      art.april_destroy = tag25h9_destroy;
    } else {
      art.april = tag16h5_create();
      art.april_destroy = tag16h5_destroy;
    }
    art.cells = art.april->width_at_border;
    art.count = (int) art.april->ncodes;
    return;
  }
  if (!is_aruco_dictionary_name(name))
    throw Error("unknown dictionary '" + name +
                "' (an OpenCV ArUco dictionary name such as DICT_6X6_50, or tag36h11, tag25h9, tag16h5)");
  art.aruco = aruco_dictionary(name);
  art.cells = art.aruco->markerSize + 2;
  art.count = art.aruco->bytesList.rows;
}

cv::Matx33d look_at(const cv::Vec3d &eye, const cv::Vec3d &at, double roll) {
  // Camera-to-target rotation: columns are the camera's x (right), y (down), z (forward).
  cv::Vec3d z = cv::normalize(at - eye);
  cv::Vec3d x = cv::normalize(cv::Vec3d(0, 1, 0).cross(z));
  cv::Vec3d y = z.cross(x);
  const double c = std::cos(roll), s = std::sin(roll);
  cv::Vec3d xr = c * x + s * y, yr = -s * x + c * y;
  return cv::Matx33d(xr[0], yr[0], z[0], xr[1], yr[1], z[1], xr[2], yr[2], z[2]);
}

// Runs fn(y0, y1) over fixed stripes of kStripeRows rows, in parallel on OpenCV's pool.
// Fixed stripes (not OpenCV's own split) keep per-stripe random streams, and so every
// frame, identical whatever the number of threads.
constexpr int kStripeRows = 32;
template <typename Fn>
void for_stripes(int rows, const Fn &fn) {
  const int n = (rows + kStripeRows - 1) / kStripeRows;
  uwar::parallel_rows(cv::Range(0, n), [&](const cv::Range &r) {
    for (int i = r.start; i < r.end; ++i) fn(i, i * kStripeRows, std::min(rows, (i + 1) * kStripeRows));
  }, n);
}

std::string trim(const std::string &s) {
  size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

}  // namespace

const std::vector<std::string> &water_type_names() {
  static const auto &names = *new std::vector<std::string>([] {
    std::vector<std::string> v;
    for (const Water &w : kWaters) v.push_back(w.name);
    return v;
  }());
  return names;
}

const char *path_name(Path p) {
  switch (p) {
    case Path::Approach: return "approach";
    case Path::Orbit: return "orbit";
    case Path::Handheld: return "handheld";
    case Path::File: return "file";
  }
  return "?";
}

Path path_from_name(const std::string &name) {
  for (Path p : {Path::Approach, Path::Orbit, Path::Handheld, Path::File})
    if (name == path_name(p)) return p;
  throw Error("unknown camera path '" + name + "' (choose approach, orbit, handheld or file)");
}

constexpr double kMaxTrajectoryValue = 1000;

std::vector<PoseSample> load_trajectory(const std::string &path) {
  // A regular file of at most kMaxTrajectoryFileBytes, counted as read (uwar/files.hpp).
  std::istringstream in(read_regular_file(path, "trajectory file", kMaxTrajectoryFileBytes));
  std::vector<PoseSample> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::replace(t.begin(), t.end(), ',', ' ');
    std::istringstream ss(t);
    double v[7];
    int n = 0;
    while (n < 7 && ss >> v[n]) ++n;
    std::string rest;
    const bool extra = bool(ss >> rest);
    const std::string where = "trajectory file '" + path + "' line " + std::to_string(lineno);
    if (n != 7 || extra)
      throw Error(where + ": expected 7 numbers 't, x, y, z, rx, ry, rz', got '" + excerpt(trim(line)) + "'");
    for (double x : v)
      if (!std::isfinite(x)) throw Error(where + ": value is not finite");
    // Beyond this the projected corners overflow float (and pixel arithmetic int).
    for (int k = 1; k < 7; ++k)
      if (std::abs(v[k]) > kMaxTrajectoryValue)
        throw Error(where + ": position (m) and rotation (rad) must be within +-" +
                    std::to_string((int) kMaxTrajectoryValue));
    if (!out.empty() && v[0] <= out.back().t)
      throw Error(where + ": time " + std::to_string(v[0]) + " does not increase");
    out.push_back({v[0], {v[1], v[2], v[3]}, {v[4], v[5], v[6]}});
  }
  if (out.empty()) throw Error("trajectory file '" + path + "' holds no pose");
  return out;
}

const std::vector<std::string> &target_preset_names() {
  static const auto &n = *new std::vector<std::string>{"sheet", "baiae", "single"};
  return n;
}

void apply_target_preset(SceneParams &p) {
  if (p.target == "sheet") {  // A4 with 2 x 3 markers of 7 cm, 1 cm apart
    p.marker_size = 0.07; p.columns = 3; p.rows = 2; p.gap = 0.01; p.margin = 0.02;
    p.sheet_width = 0.297; p.sheet_height = 0.210;
  } else if (p.target == "baiae") {  // nine DICT_6X6_50 markers of 19 cm, ~5 cm apart
    p.marker_size = 0.19; p.columns = 3; p.rows = 3; p.gap = 0.05; p.margin = 0.05;
    p.sheet_width = 0.0; p.sheet_height = 0.0;
    p.dictionary = "DICT_6X6_50";
  } else if (p.target == "single") {  // one ~15 cm marker on its own A4 sheet
    p.marker_size = 0.15; p.columns = 1; p.rows = 1; p.gap = 0.0; p.margin = 0.03;
    p.sheet_width = 0.297; p.sheet_height = 0.210;
  } else {
    throw Error("unknown target preset '" + p.target + "' (choose sheet, baiae or single)");
  }
}

const std::vector<std::string> &environment_names() {
  static const auto &n = *new std::vector<std::string>{"env1", "env2", "env3", "env4", "custom"};
  return n;
}

void apply_environment(const std::string &env, SceneParams &p) {
  // Distances: start where the markers are ~20 px wide, end where they are ~1/4 of the
  // frame height. Lens fields of view are in water (the housing's port narrows them).
  auto distances = [&p](double start_px, double end_frac) {
    const double f = p.width / (2.0 * std::tan(p.hfov_deg * CV_PI / 360.0));
    p.far_distance = p.marker_size * f / start_px;
    p.near_distance = p.marker_size * f / (end_frac * p.height);
  };
  if (env == "custom") return;
  if (env == "env1") {  // moderate turbidity, 5-7 m, GoPro, 1080p 29.97 fps, 31 s
    p.water_type = "3C"; p.turbidity = 1.0; p.depth = 6.0;
    p.width = 1920; p.height = 1080; p.fps = 30000.0 / 1001.0; p.path_seconds = 31.0;
    p.hfov_deg = 94.0; p.k1 = -0.12; p.k2 = 0.02;
    p.target = "sheet"; p.path = Path::Approach; p.particles = 1.0; p.caustics = 0.3;
  } else if (env == "env2") {  // high turbidity, 5-6 m, iPad Pro 9.7, 1080p 30 fps, 85 s (Baiae)
    // Turbidity 0.8 of type 5C (beam attenuation ~0.8/m in green): like the chapter's site,
    // plain ARUco finds the board only in the last metres and enhancers matter.
    p.water_type = "5C"; p.turbidity = 0.8; p.depth = 5.5;
    p.width = 1920; p.height = 1080; p.fps = 30.0; p.path_seconds = 85.0;
    p.hfov_deg = 56.0; p.k1 = 0.0; p.k2 = 0.0;
    p.target = "baiae"; p.path = Path::Approach; p.particles = 2.0; p.caustics = 0.2;
  } else if (env == "env3") {  // moderate turbidity, 20-22 m, GARMIN VIRB XE, 1920x1440 24 fps, 160 s
    p.water_type = "1C"; p.turbidity = 1.0; p.depth = 21.0;
    p.width = 1920; p.height = 1440; p.fps = 24.0; p.path_seconds = 160.0;
    p.hfov_deg = 100.0; p.k1 = -0.15; p.k2 = 0.03;
    p.target = "single"; p.path = Path::Orbit; p.particles = 1.0; p.caustics = 0.0;
  } else if (env == "env4") {  // low turbidity, 7-9 m, NVIDIA SHIELD tablet, 1080p/720p 30 fps, 81 s
    p.water_type = "II"; p.turbidity = 0.7; p.depth = 8.0;
    p.width = 1920; p.height = 1080; p.fps = 30.0; p.path_seconds = 81.0;
    p.hfov_deg = 60.0; p.k1 = 0.0; p.k2 = 0.0;
    p.target = "sheet"; p.path = Path::Handheld; p.particles = 0.6; p.caustics = 0.5;
  } else {
    throw Error("unknown environment '" + env + "' (choose env1, env2, env3, env4 or custom)");
  }
  apply_target_preset(p);
  distances(20.0, 0.25);
}

std::string truth_json(const FrameTruth &t, int64_t pts_ns) {
  std::ostringstream o;
  o.precision(9);
  o << "{\"frame\":" << t.frame << ",\"pts\":" << pts_ns << ",\"time\":" << t.time;
  o << ",\"camera\":{\"matrix\":[";
  for (int i = 0; i < 9; ++i) o << (i ? "," : "") << t.camera_matrix.val[i];
  o << "],\"distortion\":[";
  for (int i = 0; i < 5; ++i) o << (i ? "," : "") << t.distortion[i];
  o << "],\"rvec\":[" << t.rvec[0] << "," << t.rvec[1] << "," << t.rvec[2] << "],\"tvec\":["
    << t.tvec[0] << "," << t.tvec[1] << "," << t.tvec[2] << "]},\"markers\":[";
  for (size_t i = 0; i < t.markers.size(); ++i) {
    const TruthMarker &m = t.markers[i];
    o << (i ? "," : "") << "{\"id\":" << m.id << ",\"family\":\"" << m.family << "\",\"corners\":[";
    for (int k = 0; k < 4; ++k)
      o << (k ? "," : "") << "[" << m.corners[k].x << "," << m.corners[k].y << "]";
    o << "],\"visible\":" << m.visible_fraction << ",\"distance\":" << m.distance << "}";
  }
  o << "]}";
  return o.str();
}

// ---------------------------------------------------------------------------------------

struct SceneRenderer::Impl {
  MarkerArt art;
  std::vector<cv::Mat> mips;       // target reflectance texture, level 0 finest (8U)
  double texel = 0.0;              // metres per level-0 texel
  double x0 = 0.0, y0 = 0.0;       // target-frame position of the texture's top-left
  double sheet_w = 0.0, sheet_h = 0.0;
  cv::Vec<double, 5> dist;
  cv::Mat ray_x, ray_y, ray_len;   // undistorted normalised ray of every pixel, and |ray|
  std::vector<PoseSample> trajectory;
  // Water.
  double beta[3], bscat, light[3], veil[3], gain;
  cv::Mat backdrop;                // CV_32FC3, 0..1, already exposed
  // Marine snow: a fixed population drifting in the camera's view volume.
  struct Flake { double u, v, z, vu, vv, vz, size, phase; };
  std::vector<Flake> flakes;
  // Per-frame scratch (reused).
  cv::Mat map_x, map_y, dist_m, on_target, refl, trans[3], radiance, blurred, noise, occluded,
      poly_mask, hidden;
};

SceneRenderer::SceneRenderer(const SceneParams &params) : p_(params), impl_(new Impl) {
  Impl &m = *impl_;
  try {
    const SceneParams &p = p_;
    auto range = [](const char *name, double v, double lo, double hi) {
      if (!(v >= lo && v <= hi))
        throw Error(std::string(name) + " " + std::to_string(v) + " is out of range [" +
                    std::to_string(lo) + ", " + std::to_string(hi) + "]");
    };
    range("width", p.width, 16, 8192);
    range("height", p.height, 16, 8192);
    range("fps", p.fps, 0.1, 1000);
    range("marker-size", p.marker_size, 0.005, 5);
    range("columns", p.columns, 1, 20);
    range("rows", p.rows, 1, 20);
    range("gap", p.gap, 0, 5);
    range("turbidity", p.turbidity, 0, 10);
    range("depth", p.depth, 0, 200);
    range("noise", p.noise, 0, 10);
    range("particles", p.particles, 0, 20);
    range("caustics", p.caustics, 0, 1);
    range("fov", p.hfov_deg, 5, 170);
    range("k1", p.k1, -1, 1);
    range("k2", p.k2, -1, 1);
    range("near-distance", p.near_distance, 0.05, 1000);
    range("far-distance", p.far_distance, 0.05, 1000);

    load_art(p.dictionary, m.art);
    const int n_markers = p.columns * p.rows;
    if (p.first_id < 0 || p.first_id + n_markers > m.art.count)
      throw Error("first-id " + std::to_string(p.first_id) + " with " + std::to_string(n_markers) +
                  " markers exceeds dictionary " + p.dictionary + " (" +
                  std::to_string(m.art.count) + " ids)");

    if (p.path == Path::File) {
      if (p.trajectory_location.empty())
        throw Error("path 'file' needs trajectory-location");
      m.trajectory = load_trajectory(p.trajectory_location);
    }

    // Target layout, snapped to the cell grid (see kTexelsPerCell).
    const double cell = p.marker_size / m.art.cells;
    auto cells_of = [cell](double metres) { return (int) std::lround(metres / cell); };
    const int marker_c = m.art.cells, gap_c = cells_of(p.gap);
    const int margin_c = std::max(cells_of(std::max(p.margin, 0.2 * p.marker_size)),
                                  (int) std::ceil(0.2 * marker_c));
    const int grid_w = p.columns * marker_c + (p.columns - 1) * gap_c;
    const int grid_h = p.rows * marker_c + (p.rows - 1) * gap_c;
    int sheet_wc = std::max(grid_w + 2 * margin_c, cells_of(p.sheet_width));
    int sheet_hc = std::max(grid_h + 2 * margin_c, cells_of(p.sheet_height));
    const int mx0 = (sheet_wc - grid_w) / 2, my0 = (sheet_hc - grid_h) / 2;
    m.sheet_w = sheet_wc * cell;
    m.sheet_h = sheet_hc * cell;
    m.x0 = -m.sheet_w / 2;
    m.y0 = -m.sheet_h / 2;
    // Texels per cell: what the frame can show. render() samples level 0 only while a texel
    // at the target centre spans more than 0.75 px, so level 0 needs no more texels per cell
    // than 4/3 of the most pixels a cell spans there over the whole path (sampled; 2x for
    // margin, as a power of two): the frames are the same as with kTexelsPerCell. And level 0
    // stays within kMaxTextureTexels (a huge sheet then looks softer up close).
    const double focal = p.focal_px > 0 ? p.focal_px : p.width / (2.0 * std::tan(p.hfov_deg * CV_PI / 360.0));
    const double need = 2 * focal * cell * max_centre_scale(m.trajectory);
    int cell_tex = kTexelsPerCell;
    while (cell_tex > 1 && cell_tex / 2 >= need) cell_tex /= 2;
    while (cell_tex > 1 && (double) sheet_wc * sheet_hc * cell_tex * cell_tex > kMaxTextureTexels) cell_tex /= 2;
    m.texel = cell / cell_tex;
    cv::Mat tex(sheet_hc * cell_tex, sheet_wc * cell_tex, CV_8UC1, cv::Scalar(255));
    cv::Mat art;
    for (int r = 0; r < p.rows; ++r)
      for (int c = 0; c < p.columns; ++c) {
        const int id = p.first_id + r * p.columns + c;
        const int cx = mx0 + c * (marker_c + gap_c), cy = my0 + r * (marker_c + gap_c);
        m.art.draw(id, art);
        // Halved as the pyramid below halves (2x2 means, block-aligned): the same texels.
        while (art.cols > marker_c * cell_tex)
          cv::resize(art, art, cv::Size(art.cols / 2, art.rows / 2), 0, 0, cv::INTER_AREA);
        art.copyTo(tex(cv::Rect(cx * cell_tex, cy * cell_tex, art.cols, art.rows)));
        const float X0 = (float) (m.x0 + cx * cell), Y0 = (float) (m.y0 + cy * cell);
        const float S = (float) (marker_c * cell);
        obj_corners_.push_back({cv::Point3f(X0, Y0, 0), cv::Point3f(X0 + S, Y0, 0),
                                cv::Point3f(X0 + S, Y0 + S, 0), cv::Point3f(X0, Y0 + S, 0)});
        ids_.push_back(id);
      }
    // Box-filtered pyramid: each level averages 2x2 texels, so an edge's 50% crossing stays put.
    m.mips.push_back(tex);
    for (int l = 1; (1 << l) <= cell_tex; ++l) {  // down to one texel per cell
      const cv::Mat &prev = m.mips.back();
      cv::Mat next;
      cv::resize(prev, next, cv::Size(prev.cols / 2, prev.rows / 2), 0, 0, cv::INTER_AREA);
      m.mips.push_back(next);
    }

    // Camera.
    const double f = p.focal_px > 0 ? p.focal_px
                                     : p.width / (2.0 * std::tan(p.hfov_deg * CV_PI / 360.0));
    K_ = cv::Matx33d(f, 0, (p.width - 1) / 2.0, 0, f, (p.height - 1) / 2.0, 0, 0, 1);
    m.dist = cv::Vec<double, 5>(p.k1, p.k2, 0, 0, 0);
    m.ray_x.create(p.height, p.width, CV_32F);
    m.ray_y.create(p.height, p.width, CV_32F);
    m.ray_len.create(p.height, p.width, CV_32F);
    std::vector<cv::Point2f> pix, und;
    if (p.k1 != 0 || p.k2 != 0) {
      pix.reserve((size_t) p.width * p.height);
      for (int y = 0; y < p.height; ++y)
        for (int x = 0; x < p.width; ++x) pix.emplace_back((float) x, (float) y);
      cv::undistortPoints(pix, und, K_, m.dist, cv::noArray(), cv::noArray(),
                          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-10));
    }
    for (int y = 0; y < p.height; ++y) {
      float *rx = m.ray_x.ptr<float>(y), *ry = m.ray_y.ptr<float>(y), *rl = m.ray_len.ptr<float>(y);
      for (int x = 0; x < p.width; ++x) {
        float ux, uy;
        if (und.empty()) {
          ux = (float) ((x - K_(0, 2)) / f);
          uy = (float) ((y - K_(1, 2)) / f);
        } else {
          ux = und[(size_t) y * p.width + x].x;
          uy = und[(size_t) y * p.width + x].y;
        }
        rx[x] = ux; ry[x] = uy; rl[x] = std::sqrt(ux * ux + uy * uy + 1.f);
      }
    }

    // Water: beam attenuation beta = turbidity * (K_d + b); sunlight at depth exp(-K_d z);
    // veiling light B = 0.5 E b / (K_d + b) (single-scattering albedo of the water times light).
    const Water &w = water_of(p.water_type);
    m.bscat = p.turbidity * w.b;
    double lmax = 0;
    for (int c = 0; c < 3; ++c) {
      m.beta[c] = p.turbidity * (w.kd[c] + w.b);
      m.light[c] = std::exp(-w.kd[c] * p.depth);
      lmax = std::max(lmax, m.light[c]);
    }
    // Auto exposure: paper white at zero distance reaches 0.8 in its brightest channel, up
    // to kMaxGain (beyond it the picture darkens; noise grows with the gain either way).
    m.gain = std::min(kMaxGain, 0.8 / (kPaperWhite * lmax));
    for (int c = 0; c < 3; ++c) m.veil[c] = 0.5 * m.light[c] * w.b / (w.kd[c] + w.b);

    // Backdrop, already in exposed units.
    cv::RNG rng(mix64(p.seed ^ 0xB4C4D809ull));
    if (!p.backdrop_location.empty()) {
      // A regular file of at most kMaxBackdropFileBytes (uwar/files.hpp): imread would wait
      // on a FIFO forever.
      const std::string bytes = read_regular_file(p.backdrop_location, "backdrop-location", kMaxBackdropFileBytes);
      cv::Mat photo = cv::imdecode(cv::Mat(1, (int) bytes.size(), CV_8UC1, (void *) bytes.data()), cv::IMREAD_COLOR);
      if (photo.empty())
        throw Error("cannot read backdrop image '" + p.backdrop_location + "'");
      cv::resize(photo, photo, cv::Size(p.width, p.height), 0, 0, cv::INTER_AREA);
      photo.convertTo(m.backdrop, CV_32FC3, 1.0 / 255);
    } else {
      // Procedural sea floor: water colour brighter towards the surface, mottled sand below.
      cv::Mat sand(std::max(4, p.height / 24), std::max(4, p.width / 24), CV_32F);
      rng.fill(sand, cv::RNG::NORMAL, 0, 1);
      cv::GaussianBlur(sand, sand, cv::Size(), 1.5);
      cv::resize(sand, sand, cv::Size(p.width, p.height), 0, 0, cv::INTER_CUBIC);
      m.backdrop.create(p.height, p.width, CV_32FC3);
      for (int y = 0; y < p.height; ++y) {
        const double v = (double) y / p.height;
        const double level = 1.3 - 0.7 * v;
        const float *s = sand.ptr<float>(y);
        cv::Vec3f *o = m.backdrop.ptr<cv::Vec3f>(y);
        for (int x = 0; x < p.width; ++x) {
          const double floor_mix = std::clamp((v - 0.55) * 3.0, 0.0, 1.0);
          for (int c = 0; c < 3; ++c) {
            const double water = m.veil[c] * level;
            const double ground = m.light[c] * 0.35 * (1.0 + 0.25 * s[x]);
            o[x][c] = (float) std::clamp(m.gain * ((1 - floor_mix) * water + floor_mix * ground), 0.0, 1.0);
          }
        }
      }
    }

    // Marine snow population: (u, v) in normalised image coordinates, depth z in metres.
    const int n_flakes = (int) std::lround(p.particles * 300.0);
    for (int i = 0; i < n_flakes; ++i) {
      Impl::Flake fl;
      fl.u = rng.uniform(-0.1, 1.1);
      fl.v = rng.uniform(-0.1, 1.1);
      fl.z = 0.15 + 6.0 * std::pow(rng.uniform(0.0, 1.0), 1.5);
      fl.vu = rng.uniform(-0.01, 0.01);
      fl.vv = rng.uniform(0.0, 0.015);  // slow sinking
      fl.vz = rng.uniform(-0.03, 0.03);
      fl.size = rng.uniform(0.0008, 0.004);
      fl.phase = rng.uniform(0.0, 2 * CV_PI);
      m.flakes.push_back(fl);
    }
  } catch (const cv::Exception &e) {
    delete impl_;
    throw Error(std::string("scene set-up failed: ") + e.what());
  } catch (...) {
    delete impl_;
    throw;
  }
}

SceneRenderer::~SceneRenderer() { delete impl_; }

size_t SceneRenderer::texture_bytes() const {
  size_t n = 0;
  for (const cv::Mat &l : impl_->mips) n += l.total() * l.elemSize();
  return n;
}

int SceneRenderer::texels_per_cell() const {
  return (int) std::lround(p_.marker_size / impl_->art.cells / impl_->texel);
}

// The largest cos(view) / distance of the target centre seen from the camera over the path
// (render()'s mip footprint, per metre of target and pixel of focal length): sampled over
// the path and 200 s beyond its start (the handheld path's slowest drift has a 70 s period),
// at the trajectory's samples and between them for path=file.
double SceneRenderer::max_centre_scale(const std::vector<PoseSample> &trajectory) const {
  auto scale = [](const cv::Vec3d &C) {
    const double dc = cv::norm(C);
    const double cosv = std::max(0.05, std::abs(C[2]) / std::max(dc, 1e-9));
    return cosv / std::max(dc, 1e-6);
  };
  double best = 0;
  if (p_.path == Path::File) {
    for (size_t i = 0; i < trajectory.size(); ++i) {
      const cv::Vec3d a = trajectory[i].position;
      const cv::Vec3d b = trajectory[std::min(i + 1, trajectory.size() - 1)].position;
      for (int k = 0; k < 8; ++k) best = std::max(best, scale(a + (k / 8.0) * (b - a)));
    }
    return best;
  }
  const double span = std::max(p_.path_seconds, 200.0);
  constexpr int kSamples = 8192;
  for (int k = 0; k <= kSamples; ++k) {
    cv::Vec3d rvec, tvec;
    pose_at(span * k / kSamples, rvec, tvec);
    cv::Matx33d Rcw;
    cv::Rodrigues(rvec, Rcw);
    best = std::max(best, scale(-(Rcw.t() * tvec)));
  }
  return best;
}

void SceneRenderer::pose_at(double t, cv::Vec3d &rvec, cv::Vec3d &tvec) const {
  const SceneParams &p = p_;
  const double T = std::max(p.path_seconds, 1e-3);
  cv::Vec3d eye;
  cv::Matx33d Rwc;  // camera to target
  // Deterministic wobble phases from the seed, so handheld shake differs between seeds.
  const double ph = (double) (mix64(p.seed) % 10000) / 10000.0 * 2 * CV_PI;
  switch (p.path) {
    case Path::Approach: {
      // Far to near at constant speed, slight curve and view from the side, then hold.
      const double u = std::clamp(t / T, 0.0, 1.0);
      const double d = p.far_distance + (p.near_distance - p.far_distance) * u;
      const double az = (0.35 - 0.25 * u) + 0.05 * std::sin(0.4 * t + ph);
      const double el = 0.12 + 0.04 * std::sin(0.27 * t + 2 * ph);
      eye = d * cv::Vec3d(std::sin(az) * std::cos(el), -std::sin(el), -std::cos(az) * std::cos(el));
      Rwc = look_at(eye, cv::Vec3d(0, 0, 0), 0.05 * std::sin(0.3 * t + ph));
      break;
    }
    case Path::Orbit: {
      // Around the target: azimuth +-60 deg, elevation +-25 deg, distance between near and
      // the middle of near..far, one cycle per path_seconds.
      const double w = 2 * CV_PI * t / T;
      const double az = 1.05 * std::sin(w);
      const double el = 0.45 * std::sin(2 * w + 0.5);
      const double mid = 0.5 * (p.near_distance + p.far_distance);
      const double d = p.near_distance + (mid - p.near_distance) * (0.5 - 0.5 * std::cos(3 * w));
      eye = d * cv::Vec3d(std::sin(az) * std::cos(el), -std::sin(el), -std::cos(az) * std::cos(el));
      Rwc = look_at(eye, cv::Vec3d(0, 0, 0), 0.1 * std::sin(w + ph));
      break;
    }
    case Path::Handheld: {
      // A diver holding still at a few marker sizes' distance: slow drift plus hand shake.
      const double d = std::max(p.near_distance * 2.0, 0.3);
      cv::Vec3d drift(0.15 * d * std::sin(0.21 * t + ph), 0.1 * d * std::sin(0.13 * t + 2 * ph),
                      -d * (1.0 + 0.25 * std::sin(0.09 * t + 3 * ph)));
      cv::Vec3d shake(0.004 * std::sin(7.3 * t + ph) + 0.002 * std::sin(13.1 * t),
                      0.004 * std::sin(6.1 * t + 2 * ph) + 0.002 * std::sin(11.7 * t + 1),
                      0.003 * std::sin(5.3 * t + 3 * ph));
      eye = drift + shake;
      cv::Vec3d at(0.03 * d * std::sin(9.1 * t + ph) + 0.02 * d * std::sin(0.17 * t),
                   0.03 * d * std::sin(8.3 * t + 2 * ph), 0);
      Rwc = look_at(eye, at, 0.02 * std::sin(4.7 * t + ph) + 0.08 * std::sin(0.11 * t));
      break;
    }
    case Path::File: {
      const auto &tr = impl_->trajectory;
      size_t i = 0;
      while (i + 1 < tr.size() && tr[i + 1].t <= t) ++i;
      const PoseSample &a = tr[i];
      const PoseSample &b = tr[std::min(i + 1, tr.size() - 1)];
      const double u = (b.t > a.t) ? std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0) : 0.0;
      eye = a.position + u * (b.position - a.position);
      // Rotation: a * exp(u * log(a^T b)), the geodesic between the two samples.
      cv::Matx33d Ra, Rb, Rd;
      cv::Rodrigues(a.rotation, Ra);
      cv::Rodrigues(b.rotation, Rb);
      cv::Vec3d rd;
      cv::Rodrigues(Ra.t() * Rb, rd);
      cv::Rodrigues(u * rd, Rd);
      Rwc = Ra * Rd;
      break;
    }
  }
  const cv::Matx33d Rcw = Rwc.t();
  cv::Rodrigues(Rcw, rvec);
  tvec = -(Rcw * eye);
}

void SceneRenderer::render(uint64_t index, cv::Mat &out, FrameTruth &truth, bool rgb) {
  Impl &m = *impl_;
  const SceneParams &p = p_;
  const int W = p.width, H = p.height;
  const double t = index / p.fps;
  cv::Vec3d rvec, tvec;
  pose_at(t, rvec, tvec);
  cv::Matx33d Rcw;
  cv::Rodrigues(rvec, Rcw);
  const cv::Matx33d Rwc = Rcw.t();
  const cv::Vec3d C = -(Rwc * tvec);  // camera centre in the target frame

  truth.frame = index;
  truth.time = t;
  truth.camera_matrix = K_;
  truth.distortion = m.dist;
  truth.rvec = rvec;
  truth.tvec = tvec;
  truth.markers.clear();

  // Mip level: texel footprint at the target centre (foreshortened by the view angle).
  const double dc = cv::norm(C);
  const double cosv = std::max(0.05, std::abs(C[2]) / std::max(dc, 1e-9));
  const double px_per_texel = K_(0, 0) * m.texel * cosv / std::max(dc, 1e-6);
  int level = 0;
  while (level + 1 < (int) m.mips.size() && px_per_texel * (1 << (level + 1)) <= 1.5) ++level;
  const double tx = m.texel * (1 << level);
  const cv::Mat &tex = m.mips[level];

  // 1. Cast every pixel's ray onto the target plane z = 0.
  m.map_x.create(H, W, CV_32F);
  m.map_y.create(H, W, CV_32F);
  m.dist_m.create(H, W, CV_32F);
  m.on_target.create(H, W, CV_8U);
  const float c0x = (float) Rwc(0, 0), c0y = (float) Rwc(1, 0), c0z = (float) Rwc(2, 0);
  const float c1x = (float) Rwc(0, 1), c1y = (float) Rwc(1, 1), c1z = (float) Rwc(2, 1);
  const float c2x = (float) Rwc(0, 2), c2y = (float) Rwc(1, 2), c2z = (float) Rwc(2, 2);
  const float Cx = (float) C[0], Cy = (float) C[1], Cz = (float) C[2];
  const float inv_tx = (float) (1.0 / tx), ox = (float) m.x0, oy = (float) m.y0;
  const float sw = (float) m.sheet_w, sh = (float) m.sheet_h;
  for_stripes(H, [&](int, int ya, int yb) {
  for (int y = ya; y < yb; ++y) {
    const float *rx = m.ray_x.ptr<float>(y), *ry = m.ray_y.ptr<float>(y), *rl = m.ray_len.ptr<float>(y);
    float *mx = m.map_x.ptr<float>(y), *my = m.map_y.ptr<float>(y), *dd = m.dist_m.ptr<float>(y);
    uint8_t *on = m.on_target.ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      const float dx = c0x * rx[x] + c1x * ry[x] + c2x;
      const float dy = c0y * rx[x] + c1y * ry[x] + c2y;
      const float dz = c0z * rx[x] + c1z * ry[x] + c2z;
      const float s = (dz != 0.f) ? -Cz / dz : -1.f;
      const float X = Cx + s * dx - ox, Y = Cy + s * dy - oy;
      const bool hit = s > 0.f && X >= 0.f && Y >= 0.f && X < sw && Y < sh;
      on[x] = hit ? 255 : 0;
      // Texel i covers [i, i+1) x tx, so its centre is at (i + 0.5) tx.
      mx[x] = hit ? X * inv_tx - 0.5f : -1.f;
      my[x] = hit ? Y * inv_tx - 0.5f : -1.f;
      dd[x] = hit ? s * rl[x] : 0.f;
    }
  }
  });
  cv::remap(tex, m.refl, m.map_x, m.map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);

  // 2. Water: direct signal attenuated exp(-beta d), plus backscatter B (1 - exp(-beta d)).
  for (int c = 0; c < 3; ++c) m.trans[c].create(H, W, CV_32F);
  const bool caustics = p.caustics > 0;
  const double caus_amp = p.caustics * std::exp(-p.depth / 10.0);
  const float g = (float) m.gain;
  const float E[3] = {(float) m.light[0], (float) m.light[1], (float) m.light[2]};
  const float B[3] = {(float) m.veil[0], (float) m.veil[1], (float) m.veil[2]};
  const float bdist = 2.0f;  // the backdrop photo is seen through 2 m of water
  float bT[3];
  for (int c = 0; c < 3; ++c) bT[c] = std::exp(-(float) m.beta[c] * bdist);
  const bool photo = !p.backdrop_location.empty();
  m.radiance.create(H, W, CV_32FC3);
  for_stripes(H, [&](int, int ya, int yb) {
  for (int c = 0; c < 3; ++c) {
    cv::Mat tr = m.trans[c].rowRange(ya, yb);
    cv::multiply(m.dist_m.rowRange(ya, yb), cv::Scalar(-m.beta[c]), tr);
    cv::exp(tr, tr);
  }
  for (int y = ya; y < yb; ++y) {
    const uint8_t *on = m.on_target.ptr<uint8_t>(y), *J = m.refl.ptr<uint8_t>(y);
    const float *T0 = m.trans[0].ptr<float>(y), *T1 = m.trans[1].ptr<float>(y),
                *T2 = m.trans[2].ptr<float>(y);
    const float *mx = m.map_x.ptr<float>(y), *my = m.map_y.ptr<float>(y);
    const cv::Vec3f *bd = m.backdrop.ptr<cv::Vec3f>(y);
    cv::Vec3f *o = m.radiance.ptr<cv::Vec3f>(y);
    for (int x = 0; x < W; ++x) {
      if (!on[x]) {
        if (photo)
          for (int c = 0; c < 3; ++c) o[x][c] = bd[x][c] * bT[c] + g * B[c] * (1 - bT[c]);
        else
          o[x] = bd[x];
        continue;
      }
      float rho = (float) (kInkBlack + (kPaperWhite - kInkBlack) * J[x] / 255.0);
      if (caustics) {
        // Sunlight focused by surface waves: a moving interference of three wave trains.
        const float X = (mx[x] + 0.5f) * (float) tx, Y = (my[x] + 0.5f) * (float) tx;
        const float k = 40.f, ww = (float) t;
        const float a = std::sin(k * (X + 0.3f * Y) + 1.1f * ww) +
                        std::sin(k * (-0.5f * X + Y) + 1.7f * ww) +
                        std::sin(k * (0.8f * X - 0.6f * Y) - 0.9f * ww);
        rho *= (float) (1.0 + caus_amp * (a * a / 4.5 - 0.33));
      }
      const float T[3] = {T0[x], T1[x], T2[x]};
      for (int c = 0; c < 3; ++c) o[x][c] = g * (rho * E[c] * T[c] + B[c] * (1 - T[c]));
    }
  }
  });

  // 3. Forward scattering: part 1 - exp(-b d / 2) of the direct light arrives blurred
  // with a spread that grows with the distance travelled (small-angle scattering).
  if (m.bscat > 0) {
    cv::Scalar mean_d = cv::mean(m.dist_m, m.on_target);
    const double sigma = std::clamp(0.6 * m.bscat * mean_d[0] * K_(0, 0) / 1000.0, 0.0, 6.0);
    if (sigma > 0.3) {
      cv::GaussianBlur(m.radiance, m.blurred, cv::Size(), sigma);
      const float half_b = (float) (0.5 * m.bscat);
      for_stripes(H, [&](int, int ya, int yb) {
      for (int y = ya; y < yb; ++y) {
        const uint8_t *on = m.on_target.ptr<uint8_t>(y);
        const float *dd = m.dist_m.ptr<float>(y);
        const cv::Vec3f *bl = m.blurred.ptr<cv::Vec3f>(y);
        cv::Vec3f *o = m.radiance.ptr<cv::Vec3f>(y);
        for (int x = 0; x < W; ++x) {
          const float w = on[x] ? 1.f - std::exp(-half_b * dd[x]) : 0.6f;
          o[x] += w * (bl[x] - o[x]);
        }
      }
      });
    }
  }

  // 4. Marine snow: lit flakes, attenuated by the water in front of them; a flake hides
  // the target where it is opaque and nearer than the target.
  m.occluded.create(H, W, CV_8U);
  m.occluded.setTo(0);
  const double fx = K_(0, 0);
  for (const Impl::Flake &fl : m.flakes) {
    auto wrap = [](double v, double lo, double hi) {
      const double span = hi - lo;
      return lo + std::fmod(std::fmod(v - lo, span) + span, span);
    };
    const double u = wrap(fl.u + fl.vu * t + 0.003 * std::sin(0.7 * t + fl.phase), -0.1, 1.1);
    const double v = wrap(fl.v + fl.vv * t, -0.1, 1.1);
    const double z = wrap(fl.z + fl.vz * t, 0.15, 6.15);
    const double px = u * W, py = v * H;
    // Out of focus near the lens: grows and fades.
    const double r = std::max(0.6, fl.size * fx / z) * (z < 0.4 ? 2.5 : 1.0);
    const double alpha0 = (z < 0.4 ? 0.35 : 0.9);
    const int R = (int) std::ceil(2.5 * r);
    const cv::Rect box = cv::Rect((int) px - R, (int) py - R, 2 * R + 1, 2 * R + 1) &
                         cv::Rect(0, 0, W, H);
    if (box.empty()) continue;
    float L[3];
    for (int c = 0; c < 3; ++c) {
      const double Tz = std::exp(-m.beta[c] * z);
      L[c] = (float) (m.gain * (0.9 * m.light[c] * Tz + m.veil[c] * (1 - Tz)));
    }
    const double inv2s2 = 1.0 / (2.0 * r * r * 0.36);
    for (int yy = box.y; yy < box.y + box.height; ++yy) {
      cv::Vec3f *o = m.radiance.ptr<cv::Vec3f>(yy);
      const float *dd = m.dist_m.ptr<float>(yy);
      const uint8_t *on = m.on_target.ptr<uint8_t>(yy);
      uint8_t *occ = m.occluded.ptr<uint8_t>(yy);
      for (int xx = box.x; xx < box.x + box.width; ++xx) {
        const double r2 = (xx - px) * (xx - px) + (yy - py) * (yy - py);
        const float a = (float) (alpha0 * std::exp(-r2 * inv2s2));
        if (a < 0.01f) continue;
        const bool in_front = !on[xx] || z < dd[xx];
        if (!in_front) continue;
        for (int c = 0; c < 3; ++c) o[xx][c] += a * (L[c] - o[xx][c]);
        if (a > 0.5f && on[xx]) occ[xx] = 255;
      }
    }
  }

  // 5. Sensor: shot noise (variance ~ signal x gain) and read noise (~ gain), quantised.
  const bool noisy = p.noise > 0;
  if (noisy) m.noise.create(H, W, CV_32FC3);
  out.create(H, W, CV_8UC3);
  const float shot = (float) (m.gain / kFullWell);
  const float read2 = (float) std::pow(kReadNoise * m.gain / kFullWell, 2);
  const float ns = (float) p.noise;
  const int ci[3] = {rgb ? 2 : 0, 1, rgb ? 0 : 2};
  const uint64_t frame_seed = mix64(p.seed * 0x100000001B3ull + index);
  for_stripes(H, [&](int stripe, int ya, int yb) {
  if (noisy) {
    cv::RNG rng(mix64(frame_seed + (uint64_t) stripe));  // one stream per stripe
    cv::Mat n = m.noise.rowRange(ya, yb);
    rng.fill(n, cv::RNG::NORMAL, 0, 1);
  }
  for (int y = ya; y < yb; ++y) {
    const cv::Vec3f *s = m.radiance.ptr<cv::Vec3f>(y);
    const cv::Vec3f *n = noisy ? m.noise.ptr<cv::Vec3f>(y) : nullptr;
    uint8_t *o = out.ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      for (int c = 0; c < 3; ++c) {
        float v = s[x][c];
        if (noisy) v += ns * std::sqrt(std::max(v, 0.f) * shot + read2) * n[x][c];
        o[3 * x + ci[c]] = cv::saturate_cast<uint8_t>(v * 255.f);
      }
    }
  }
  });

  // 6. Truth: projected corners (with the distortion), distance, visible fraction.
  std::vector<cv::Point3f> obj(4);
  std::vector<cv::Point2f> img;
  const std::vector<cv::Point2f> frame_poly = {{-0.5f, -0.5f}, {W - 0.5f, -0.5f},
                                               {W - 0.5f, H - 0.5f}, {-0.5f, H - 0.5f}};
  for (size_t i = 0; i < obj_corners_.size(); ++i) {
    bool in_front = true;
    cv::Point3f centre(0, 0, 0);
    for (int k = 0; k < 4; ++k) {
      obj[k] = obj_corners_[i][k];
      centre += obj[k] * 0.25f;
      const cv::Vec3d pc = Rcw * cv::Vec3d(obj[k].x, obj[k].y, obj[k].z) + tvec;
      if (pc[2] < 0.02) in_front = false;
    }
    if (!in_front) continue;
    cv::projectPoints(obj, rvec, tvec, K_, m.dist, img);
    TruthMarker tm;
    tm.id = ids_[i];
    tm.family = m.art.family;
    for (int k = 0; k < 4; ++k) tm.corners[k] = img[k];
    tm.distance = (float) cv::norm(cv::Vec3d(centre.x, centre.y, centre.z) - C);
    // Inside the frame: exact area of the quad clipped to the image rectangle.
    std::vector<cv::Point2f> quad(img.begin(), img.end()), clipped;
    const double full = std::abs(cv::contourArea(quad));
    double inside = 0;
    if (full > 1e-6 && cv::isContourConvex(quad))
      inside = cv::intersectConvexConvex(quad, frame_poly, clipped, true);
    double frac = full > 1e-6 ? std::clamp(inside / full, 0.0, 1.0) : 0.0;
    // Not hidden by particles: share of the quad's in-frame pixels left uncovered.
    if (frac > 0 && !m.flakes.empty()) {
      cv::Rect box = cv::boundingRect(quad) & cv::Rect(0, 0, W, H);
      if (!box.empty()) {
        m.poly_mask.create(box.size(), CV_8U);
        m.poly_mask.setTo(0);
        std::vector<cv::Point> ipoly;
        for (const auto &q : quad)
          ipoly.emplace_back(cv::Point(cvRound((q.x - box.x) * 16), cvRound((q.y - box.y) * 16)));
        cv::fillConvexPoly(m.poly_mask, ipoly, cv::Scalar(255), cv::LINE_8, 4);
        const int total = cv::countNonZero(m.poly_mask);
        if (total > 0) {
          cv::bitwise_and(m.poly_mask, m.occluded(box), m.hidden);
          frac *= 1.0 - (double) cv::countNonZero(m.hidden) / total;
        }
      }
    }
    tm.visible_fraction = (float) frac;
    truth.markers.push_back(tm);
  }
}

}  // namespace scene
}  // namespace uwar
