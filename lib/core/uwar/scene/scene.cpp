// Synthetic underwater scene: see scene.hpp and docs/uwscenesrc.md (image formation model).
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/error.hpp"
#include "uwar/scene/scene.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>

#include <time.h>

#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/detect/dictionary.hpp"
#include "uwar/io/files.hpp"
#include "uwar/marker.hpp"
#include "uwar/imgproc/parallel_rows.hpp"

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
      detect::cvaruco::draw_marker(*aruco, id, side, out, 1);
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
  if (!detect::is_aruco_dictionary_name(name))
    throw Error("unknown dictionary '" + name +
                "' (an OpenCV ArUco dictionary name such as DICT_6X6_50, or tag36h11, tag25h9, tag16h5)");
  art.aruco = detect::aruco_dictionary(name);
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
  uwar::imgproc::parallel_rows(cv::Range(0, n), [&](const cv::Range &r) {
    for (int i = r.start; i < r.end; ++i) fn(i, i * kStripeRows, std::min(rows, (i + 1) * kStripeRows));
  }, n);
}

std::string trim(const std::string &s) {
  size_t a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

}  // namespace

std::array<double, 3> camera_white_balance_gains(const SceneParams &p) {
  // The camera's auto white balance settles on what fills most underwater frames, the open
  // water: its veiling light (0.5 E_c b / (K_c + b), E_c = exp(-K_c depth)) made grey by
  // gains >= 1 on the channels the water leaves weak, raised to white_balance (a partial
  // correction: the chapter's cameras left a cast) and held to the camera's range.
  std::array<double, 3> g{1.0, 1.0, 1.0};
  if (p.white_balance <= 0) return g;
  const Water &w = water_of(p.water_type);
  double veil[3], vmax = 0;
  for (int c = 0; c < 3; ++c) {
    veil[c] = std::exp(-w.kd[c] * p.depth) * w.b / (w.kd[c] + w.b);
    vmax = std::max(vmax, veil[c]);
  }
  for (int c = 0; c < 3; ++c)
    g[c] = std::min(kMaxCameraWbGain, std::pow(vmax / std::max(veil[c], 1e-12), p.white_balance));
  return g;
}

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
  // A regular file of at most kMaxTrajectoryFileBytes, counted as read (uwar/io/files.hpp).
  std::istringstream in(io::read_regular_file(path, "trajectory file", kMaxTrajectoryFileBytes));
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
      throw Error(where + ": expected 7 numbers 't, x, y, z, rx, ry, rz', got '" + io::excerpt(trim(line)) + "'");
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
  // Where the path starts (marker width in px) and ends (marker side / frame height).
  double start_px = 20.0, end_frac = 0.25;
  // The cameras' video is denoised and compressed: what is left of the sensor's noise is
  // about half of a raw 2000 e- pixel's (docs/uwscenesrc.md, Calibration).
  p.noise = 0.5;
  if (env == "env1") {  // moderate turbidity, 5-7 m, GoPro, 1080p 29.97 fps, 31 s
    // Turbidity 1.4 of type 3C (beam attenuation ~0.94/m in green): the approach starts at
    // 1.6 m (markers ~40 px), where the haze still hides them from ARUco's threshold. 1.4, not
    // 1.3 (session 8, findings.toml): in the far third the enhancers then gain (+21.5 markers
    // on average, -21.6 at 1.3: histogram equalisation and WB 3/97 lose less where the original
    // finds less) and CLAHE 6 no longer raises AprilTag's count (1441 -> 1439, was 1493 -> 1514).
    p.water_type = "3C"; p.turbidity = 1.4; p.depth = 6.0;
    start_px = 40.0;
    p.width = 1920; p.height = 1080; p.fps = 30000.0 / 1001.0; p.path_seconds = 31.0;
    p.hfov_deg = 94.0; p.k1 = -0.12; p.k2 = 0.02;
    p.target = "sheet"; p.path = Path::Approach; p.particles = 1.0; p.caustics = 0.3;
    p.floor_depth = 1.5; p.hand = true; p.fish = 1.0; p.torch = 0.0; p.vignetting = 0.35;
    p.motion_blur = 0.5; p.grain = 0.6;
  } else if (env == "env2") {  // high turbidity, 5-6 m, iPad Pro 9.7, 1080p 30 fps, 85 s (Baiae)
    // Turbidity 0.6 of type 5C (beam attenuation ~0.6/m in green): like the chapter's site,
    // plain ARUco finds the board only in the last metres and enhancers matter. The diver
    // swims down to the board from ~6 m (markers 60 px wide; farther the haze hides it) and
    // stays 1.6 m above it (markers 1/5 of the frame height, the whole board in view).
    // 0.62, not 0.6 (session 8, findings.toml): ARUco on the original 12.6 % of AprilTag (16.0 %
    // at 0.6, the chapter < 15 %) while AprilTag's best enhancer stays within 5 % (0.68: +10 %).
    p.water_type = "5C"; p.turbidity = 0.62; p.depth = 5.5;
    start_px = 60.0; end_frac = 0.2;
    p.width = 1920; p.height = 1080; p.fps = 30.0; p.path_seconds = 85.0;
    p.hfov_deg = 56.0; p.k1 = 0.0; p.k2 = 0.0;
    p.target = "baiae"; p.path = Path::Approach; p.particles = 2.0; p.caustics = 0.2;
    p.floor_depth = 0.0; p.hand = false; p.fish = 1.5; p.torch = 0.0; p.vignetting = 0.2;
    p.motion_blur = 0.5; p.grain = 0.7;
  } else if (env == "env3") {  // moderate turbidity, 20-22 m, GARMIN VIRB XE, 1920x1440 24 fps, 160 s
    p.water_type = "1C"; p.turbidity = 1.0; p.depth = 21.0;
    p.width = 1920; p.height = 1440; p.fps = 24.0; p.path_seconds = 160.0;
    p.hfov_deg = 100.0; p.k1 = -0.15; p.k2 = 0.03;
    // A sheet of six markers: the chapter's 5847 markers in 3840 frames are 1.5 per frame.
    p.target = "sheet"; p.path = Path::Orbit; p.particles = 1.0; p.caustics = 0.0;
    // Vignetting: at 0.3 (the corners at 82 %) the brighter far sheet gave uwaruco's rejected-
    // candidate retry 2 false markers of 4 in RetryRejected.AddsNoFalseMarkerOnSceneClutter
    // (session 7, which kept 0.8).
    // Session 8 (findings.toml): a diver's video light (torch-angle 50, not a 23-degree spot) and
    // vignetting 0.5 light more of the frame, so WB 3/97's percentiles are less often below the
    // far sheet's ink: ARUco WB 3/97 -37 % of the original (-46 % with the spot and 0.8).
    // Markers from ~24 px at the far end (20 before): the orbit's farthest markers ~45 px.
    // Session 9 (findings.toml): the light 0.6 of the sun's at 1 m (1 before) and vignetting 0.4
    // (0.5): the lit sheet stands less far above the frame's 97th percentile, so WB 3/97 bleaches
    // less of it: ARUco WB 3/97 -33 % -> -21 % of the original; CLAHE 2 still lowers ARUco's count
    // (1360 -> 1354; with the light at 0.7 it raised it, 1356 -> 1358).
    start_px = 24.0;
    p.floor_depth = 1.0; p.hand = true; p.fish = 0.5; p.torch = 0.6; p.torch_angle = 50.0; p.vignetting = 0.4;
    p.motion_blur = 0.5; p.grain = 0.5;
  } else if (env == "env4") {  // low turbidity, 7-9 m, NVIDIA SHIELD tablet, 1080p/720p 30 fps, 81 s
    p.water_type = "II"; p.turbidity = 0.7; p.depth = 8.0;
    p.width = 1920; p.height = 1080; p.fps = 30.0; p.path_seconds = 81.0;
    p.hfov_deg = 60.0; p.k1 = 0.0; p.k2 = 0.0;
    // Held at arm's length and beyond: the handheld path keeps twice the near distance,
    // markers ~55 px wide (the chapter's ARUco found 4.1 markers per frame).
    p.target = "sheet"; p.path = Path::Handheld; p.particles = 0.6; p.caustics = 0.5;
    end_frac = 0.1;
    p.floor_depth = 1.2; p.hand = true; p.fish = 1.0; p.torch = 0.0; p.vignetting = 0.2;
    // A short exposure (a tenth of the frame period, ~1/300 s): at 7-9 m in clear water the
    // tablet has light to spare, unlike the other sites' half period. Session 9 (findings.toml):
    // with 0.5 the hand's shake (~15 deg/s) smeared the 54-px markers by ~7 px, a cell, and WB
    // 3/97 lost 42 % of ARUco's markers, deblurring w4 36 % (the chapter's -4 % and +4 %); with
    // 0.1 -9 % and -27 %, CLAHE 2 still lowers ARUco's count (1618 -> 1600).
    p.motion_blur = 0.1; p.grain = 0.6;
  } else {
    throw Error("unknown environment '" + env + "' (choose env1, env2, env3, env4 or custom)");
  }
  apply_target_preset(p);
  distances(start_px, end_frac);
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
    o << "],\"visible\":" << m.visible_fraction << ",\"occluded\":" << (m.occluded ? "true" : "false")
      << ",\"distance\":" << m.distance << "}";
  }
  o << "]}";
  return o.str();
}

// ---------------------------------------------------------------------------------------

namespace {

// std::floor of a float, exactly, without the libm sequence the compiler emits for x86-64's
// baseline (no SSE4.1 round instruction): truncation, then one down for a negative fraction.
// Floats of magnitude 2^23 and more are integers already (and NaN passes through).
inline float floor_exact(float v) {
  if (!(std::abs(v) < 8388608.f)) return v;
  const float t = (float) (int32_t) v;
  return t > v ? t - 1.f : t;
}

// A tiling colour texture (power-of-two square levels, 8-bit BGR reflectance x 255) and
// bilinear sampling with wrap-around; level chosen by the caller.
struct TileTexture {
  std::vector<cv::Mat> mips;  // CV_8UC3, level 0 finest
  double texel = 0.004;       // metres per level-0 texel
  void build(const cv::Mat &level0, double metres_per_texel) {
    texel = metres_per_texel;
    mips.clear();
    mips.push_back(level0);
    while (mips.back().cols > 8) {
      cv::Mat next;
      cv::resize(mips.back(), next, cv::Size(mips.back().cols / 2, mips.back().rows / 2), 0, 0,
                 cv::INTER_AREA);
      mips.push_back(next);
    }
  }
  // Reflectance (0..1) at (X, Y) metres, with texels of at least `footprint` metres.
  inline void sample(float X, float Y, float footprint, float out[3]) const {
    int level = 0;
    float tx = (float) texel;
    while (level + 1 < (int) mips.size() && tx * 1.5f < footprint) { tx *= 2; ++level; }
    const cv::Mat &t = mips[level];
    const float u = X / tx - 0.5f, v = Y / tx - 0.5f;
    const float fu = floor_exact(u), fv = floor_exact(v);
    const float au = u - fu, av = v - fv;
    const int mask = t.cols - 1;  // square, power of two
    const int x0 = (int) ((int64_t) fu & mask), y0 = (int) ((int64_t) fv & mask);
    const int x1 = (x0 + 1) & mask, y1 = (y0 + 1) & mask;
    const uint8_t *r0 = t.ptr<uint8_t>(y0), *r1 = t.ptr<uint8_t>(y1);
    for (int c = 0; c < 3; ++c) {
      const float top = r0[3 * x0 + c] + au * (r0[3 * x1 + c] - r0[3 * x0 + c]);
      const float bot = r1[3 * x0 + c] + au * (r1[3 * x1 + c] - r1[3 * x0 + c]);
      out[c] = (top + av * (bot - top)) * (1.f / 255.f);
    }
  }
};

// Periodic smooth noise, n x n, zero mean, unit standard deviation, `cells` features per side.
cv::Mat periodic_noise(int n, int cells, cv::RNG &rng) {
  cv::Mat g(cells, cells, CV_32F), big, out;
  rng.fill(g, cv::RNG::NORMAL, 0, 1);
  // Wrapped by two cells (cubic interpolation reaches two), scaled, the middle cut out.
  cv::copyMakeBorder(g, big, 2, 2, 2, 2, cv::BORDER_WRAP);
  const int per = n / cells;
  cv::resize(big, big, cv::Size((cells + 4) * per, (cells + 4) * per), 0, 0, cv::INTER_CUBIC);
  big(cv::Rect(2 * per, 2 * per, n, n)).copyTo(out);
  cv::Scalar mean, sd;
  cv::meanStdDev(out, mean, sd);
  out = (out - mean[0]) / std::max(sd[0], 1e-6);
  return out;
}

float smoothstep(float a, float b, float x) {
  const float t = std::clamp((x - a) / (b - a), 0.f, 1.f);
  return t * t * (3 - 2 * t);
}

// Procedural seabed: rippled sand with rocks (4 mm texels, 4 m tile).
cv::Mat make_sand(cv::RNG &rng) {
  const int N = 1024;
  const cv::Mat n4 = periodic_noise(N, 4, rng), n16 = periodic_noise(N, 16, rng),
                n64 = periodic_noise(N, 64, rng), n256 = periodic_noise(N, 256, rng),
                rock = periodic_noise(N, 6, rng), rock2 = periodic_noise(N, 24, rng);
  cv::Mat out(N, N, CV_8UC3);
  for (int y = 0; y < N; ++y)
    for (int x = 0; x < N; ++x) {
      const float a = n4.at<float>(y, x), b = n16.at<float>(y, x), c = n64.at<float>(y, x),
                  d = n256.at<float>(y, x);
      // Ripples across the tile (period 8 cm, 51 per tile so they wrap), bent by the noise.
      const float ripple = std::sin(2 * (float) CV_PI * (51.f * (x + 0.3f * y) / N) + 1.5f * a);
      float sand = 0.36f + 0.05f * a + 0.03f * b + 0.025f * c + 0.03f * d + 0.035f * ripple;
      const float rk = smoothstep(1.0f, 1.25f, rock.at<float>(y, x) + 0.35f * rock2.at<float>(y, x));
      const float stone = 0.13f + 0.035f * c + 0.04f * d;
      const float v = std::clamp(sand + rk * (stone - sand), 0.02f, 0.9f);
      cv::Vec3b &o = out.at<cv::Vec3b>(y, x);
      const float tint[3] = {0.82f + 0.08f * rk, 0.94f + 0.04f * rk, 1.0f - 0.12f * rk};  // B, G, R
      for (int k = 0; k < 3; ++k) o[k] = cv::saturate_cast<uint8_t>(255.f * v * tint[k]);
    }
  return out;
}

// The Baiae mosaic floor: black-and-white tesserae of 2 cm in 64-cm panels (bands, a diamond
// and a centre square), weathered and half covered in sand (2.5 mm texels, 2.56 m tile).
cv::Mat make_mosaic(cv::RNG &rng, const cv::Mat &sand) {
  const int N = 1024, T = 8;  // texels per tessera
  const cv::Mat cover = periodic_noise(N, 5, rng), cover2 = periodic_noise(N, 20, rng);
  cv::Mat jitter(N / T, N / T, CV_32F);
  rng.fill(jitter, cv::RNG::UNIFORM, -1, 1);
  cv::Mat out(N, N, CV_8UC3);
  for (int y = 0; y < N; ++y)
    for (int x = 0; x < N; ++x) {
      const int i = x / T, j = y / T, a = i % 32, b = j % 32;
      const int man = std::abs(a - 17) + std::abs(b - 17);
      const bool black = a < 2 || b < 2 || (man >= 7 && man <= 8) ||
                         (std::abs(a - 17) < 3 && std::abs(b - 17) < 3) ||
                         ((a + b) % 8 == 0 && man > 11);
      const float jt = jitter.at<float>(j, i);
      float v = black ? 0.07f + 0.02f * jt : 0.58f + 0.06f * jt;
      if (x % T == 0 || y % T == 0) v *= 0.55f;  // grout
      const float sandy = smoothstep(0.2f, 0.9f, cover.at<float>(y, x) + 0.4f * cover2.at<float>(y, x));
      const cv::Vec3b s = sand.at<cv::Vec3b>(y % sand.rows, x % sand.cols);
      cv::Vec3b &o = out.at<cv::Vec3b>(y, x);
      const float tint[3] = {0.92f, 0.97f, 1.0f};
      for (int k = 0; k < 3; ++k)
        o[k] = cv::saturate_cast<uint8_t>((1 - sandy) * 255.f * v * tint[k] + sandy * s[k]);
    }
  return out;
}

// Caustic network: bright ridges where smooth noise crosses zero (256 texels, 0.5 m tile).
cv::Mat make_caustics(cv::RNG &rng, double &mean) {
  const int N = 256;
  const cv::Mat n = periodic_noise(N, 6, rng), n2 = periodic_noise(N, 12, rng);
  cv::Mat out(N, N, CV_8U);
  double sum = 0;
  for (int y = 0; y < N; ++y)
    for (int x = 0; x < N; ++x) {
      const float r = std::max(0.f, 1.f - std::abs(n.at<float>(y, x) + 0.3f * n2.at<float>(y, x)) / 0.45f);
      const float c = r * r * r;
      out.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(255.f * c);
      sum += c;
    }
  mean = sum / (N * N);
  return out;
}

// exp(x) for x <= 0 (relative error < 2e-5): 2^(x log2 e) as an exponent-field shift times a
// degree-5 polynomial of the fraction. The water's transmission is smooth; this is 5x libm's.
inline float fast_exp_neg(float x) {
  float y = std::max(x, -80.f) * 1.44269504f;
  const float fi = floor_exact(y), f = y - fi;
  const float p = 1.f + f * (0.69314718f + f * (0.24022651f + f * (0.05550411f + f * (0.00961813f + f * 0.00133336f))));
  int32_t bits;
  std::memcpy(&bits, &p, 4);
  bits += (int32_t) fi << 23;
  float r;
  std::memcpy(&r, &bits, 4);
  return r;
}

// The water model's per-pixel arithmetic, four pixels at a time (the same operations in the
// same order as the scalar code, so the same floats): for pixel k of a batch,
//   T_c = fast_exp_neg(-beta_c d), out_c = pre (rho_c (E_c L + tor T_c) T_c + (B_c vl + tl)(1 - T_c)).
// Inputs are gathered per row by the scalar pass (texture, caustics, torch), outputs scattered back.
struct WaterBatch {
  static constexpr int kMax = 256;
  int n = 0;
  int x[kMax];
  alignas(16) float pre[kMax], rho[3][kMax], L[kMax], tor[kMax], vl[kMax], tl[kMax], d[kMax];
  alignas(16) float out[3][kMax];
};

#if CV_SIMD128
inline cv::v_float32x4 v_fast_exp_neg(const cv::v_float32x4 &x) {
  const cv::v_float32x4 y = cv::v_max(x, cv::v_setall_f32(-80.f)) * cv::v_setall_f32(1.44269504f);
  const cv::v_int32x4 fi = cv::v_floor(y);
  const cv::v_float32x4 f = y - cv::v_cvt_f32(fi);
  const cv::v_float32x4 p =
      cv::v_setall_f32(1.f) +
      f * (cv::v_setall_f32(0.69314718f) +
           f * (cv::v_setall_f32(0.24022651f) +
                f * (cv::v_setall_f32(0.05550411f) + f * (cv::v_setall_f32(0.00961813f) + f * cv::v_setall_f32(0.00133336f)))));
  return cv::v_reinterpret_as_f32(cv::v_reinterpret_as_s32(p) + (fi << 23));
}
#endif

void water_batch(WaterBatch &b, const float E[3], const float B[3], const float beta[3], bool simd) {
  int k = 0;
#if CV_SIMD128
  for (; simd && k + 4 <= b.n; k += 4) {
    const cv::v_float32x4 d = cv::v_load(b.d + k), L = cv::v_load(b.L + k), tor = cv::v_load(b.tor + k),
                          vl = cv::v_load(b.vl + k), tl = cv::v_load(b.tl + k), pre = cv::v_load(b.pre + k),
                          one = cv::v_setall_f32(1.f);
    for (int c = 0; c < 3; ++c) {
      const cv::v_float32x4 T = v_fast_exp_neg(cv::v_setall_f32(-beta[c]) * d);
      const cv::v_float32x4 rho = cv::v_load(b.rho[c] + k);
      const cv::v_float32x4 v = pre * (rho * (cv::v_setall_f32(E[c]) * L + tor * T) * T +
                                       (cv::v_setall_f32(B[c]) * vl + tl) * (one - T));
      cv::v_store(b.out[c] + k, v);
    }
  }
#endif
  for (; k < b.n; ++k)
    for (int c = 0; c < 3; ++c) {
      const float T = fast_exp_neg(-beta[c] * b.d[k]);
      b.out[c][k] = b.pre[k] * (b.rho[c][k] * (E[c] * b.L[k] + b.tor[k] * T) * T + (B[c] * b.vl[k] + b.tl[k]) * (1 - T));
    }
}

// The batch's pixels computed and written back to their columns of the row; the batch emptied.
void flush_water_batch(WaterBatch &b, cv::Vec3f *row, const float E[3], const float B[3], const float beta[3],
                       bool simd) {
  water_batch(b, E, B, beta, simd);
  for (int k = 0; k < b.n; ++k)
    for (int c = 0; c < 3; ++c) row[b.x[k]][c] = b.out[c][k];
  b.n = 0;
}

// Bilinear upsampling as cv::resize INTER_LINEAR does it: source taps i0, i1 and weights
// w0 = 1 - f, w1 = f of one output column or row.
struct UpTap { int i0, i1; float w0, w1; };

// Source rows (3 floats a pixel) resampled to the output width, cv::resize's horizontal step,
// each once while two output rows read it (rows come top to bottom within a stripe).
struct HRowCache {
  std::vector<float> row[2];
  int of[2] = {-1, -1};
  const float *get(const cv::Mat &src, int j, int keep, const UpTap *ux, int W) {
    for (int k = 0; k < 2; ++k)
      if (of[k] == j) return row[k].data();
    // Replace the row not kept, else the one further up.
    const int k = of[0] == keep ? 1 : of[1] == keep ? 0 : of[0] < of[1] ? 0 : 1;
    row[k].resize(3 * (size_t) W);
    float *h = row[k].data();
    const float *b = src.ptr<float>(j);
    int x = 0;
#if CV_SIMD128
    // Four floats a pixel, the fourth lane overwritten by the next pixel's store: the same
    // products and sum per sample. Stops where a load would pass the source row's end or a
    // store the output row's.
    const int last_src = src.cols - 1;
    for (; x + 1 < W && ux[x].i0 < last_src && ux[x].i1 < last_src; ++x) {
      const cv::v_float32x4 a = cv::v_load(b + 3 * ux[x].i0), c = cv::v_load(b + 3 * ux[x].i1);
      cv::v_store(h + 3 * x, a * cv::v_setall_f32(ux[x].w0) + c * cv::v_setall_f32(ux[x].w1));
    }
#endif
    for (; x < W; ++x) {
      const int i0 = 3 * ux[x].i0, i1 = 3 * ux[x].i1;
      const float w0 = ux[x].w0, w1 = ux[x].w1;
      for (int c = 0; c < 3; ++c) h[3 * x + c] = b[i0 + c] * w0 + b[i1 + c] * w1;
    }
    of[k] = j;
    return h;
  }
};

// Squared distance from p to segment ab (2D).
inline float seg_dist2(float px, float py, float ax, float ay, float bx, float by) {
  const float vx = bx - ax, vy = by - ay, wx = px - ax, wy = py - ay;
  const float t = std::clamp((wx * vx + wy * vy) / (vx * vx + vy * vy + 1e-12f), 0.f, 1.f);
  const float dx = wx - t * vx, dy = wy - t * vy;
  return dx * dx + dy * dy;
}

// One row of the sensor: radiance s (3 floats a pixel, B, G, R) plus noise n (N(0,1) x 20 in
// 8 bit) times lut[radiance x 1024] (none when n is null), times the camera's white-balance
// gain k of the channel (B, G, R; 1 without one), x 255, rounded to nearest even and saturated
// to 8 bit, in B, G, R or (rgb) R, G, B order: cv::saturate_cast's result, 16 pixels at a time
// with OpenCV's universal intrinsics. (s + lut[s x 1024] n) k x 255: the noise's sigma is that
// of the raw signal s, so the weak channels' noise grows with their gain, as after a camera's
// digital WB; with k = 1 the factor is 255 exactly, the sensor without white balance.
void sensor_row(const float *s, const int8_t *n, const float *lut, const float *k, uint8_t *o, int W, bool rgb,
                bool simd) {
  int x = 0;
#if CV_SIMD128
  const cv::v_float32x4 k1024 = cv::v_setall_f32(1024.f), zero = cv::v_setzero_f32(),
                        top = cv::v_setall_f32(2048.f);
  const cv::v_float32x4 kc[3] = {cv::v_setall_f32(k[0] * 255.f), cv::v_setall_f32(k[1] * 255.f),
                                 cv::v_setall_f32(k[2] * 255.f)};
  for (; simd && x + 16 <= W; x += 16) {
    cv::v_uint8x16 ch[3];
    cv::v_int8x16 nb[3];
    if (n) cv::v_load_deinterleave(n + 3 * x, nb[0], nb[1], nb[2]);
    cv::v_float32x4 v[3][4];
    for (int q = 0; q < 4; ++q) cv::v_load_deinterleave(s + 3 * (x + 4 * q), v[0][q], v[1][q], v[2][q]);
    for (int c = 0; c < 3; ++c) {
      cv::v_int32x4 iv[4];
      cv::v_float32x4 nf[4];
      if (n) {
        cv::v_int16x8 lo, hi;
        cv::v_expand(nb[c], lo, hi);
        cv::v_int32x4 a, b, d, e;
        cv::v_expand(lo, a, b);
        cv::v_expand(hi, d, e);
        nf[0] = cv::v_cvt_f32(a); nf[1] = cv::v_cvt_f32(b); nf[2] = cv::v_cvt_f32(d); nf[3] = cv::v_cvt_f32(e);
      }
      for (int q = 0; q < 4; ++q) {
        cv::v_float32x4 val = v[c][q];
        if (n) {
          const cv::v_int32x4 idx = cv::v_trunc(cv::v_min(cv::v_max(val * k1024, zero), top));
          int ii[4];
          cv::v_store(ii, idx);
          const cv::v_float32x4 sg(lut[ii[0]], lut[ii[1]], lut[ii[2]], lut[ii[3]]);
          val = val + sg * nf[q];
        }
        iv[q] = cv::v_round(val * kc[c]);
      }
      ch[c] = cv::v_pack_u(cv::v_pack(iv[0], iv[1]), cv::v_pack(iv[2], iv[3]));
    }
    if (rgb) cv::v_store_interleave(o + 3 * x, ch[2], ch[1], ch[0]);
    else cv::v_store_interleave(o + 3 * x, ch[0], ch[1], ch[2]);
  }
#endif
  const int ci[3] = {rgb ? 2 : 0, 1, rgb ? 0 : 2};
  const float k255[3] = {k[0] * 255.f, k[1] * 255.f, k[2] * 255.f};
  for (; x < W; ++x)
    for (int c = 0; c < 3; ++c) {
      float v = s[3 * x + c];
      if (n) {
        const int i = (int) std::clamp(v * 1024.f, 0.f, 2048.f);
        v += lut[i] * (float) n[3 * x + c];
      }
      o[3 * x + ci[c]] = cv::saturate_cast<uint8_t>(v * k255[c]);
    }
}

// The calling thread's CPU time, ns.
inline int64_t thread_cpu_ns() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return (int64_t) ts.tv_sec * 1000000000 + ts.tv_nsec;
}

// Marks the end of a render stage on the calling thread's CPU clock (when timing is on).
class StageClock {
 public:
  explicit StageClock(RenderStageTimes *t) : t_(t) {
    if (t_) last_ = now();
  }
  void mark(RenderStageTimes::Stage s) {
    if (!t_) return;
    const double n = now();
    t_->ms[s] += n - last_;
    last_ = n;
  }
  ~StageClock() {
    if (t_) ++t_->frames;
  }

 private:
  double now() const {
    timespec ts;
    clock_gettime(t_->wall ? CLOCK_MONOTONIC : CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
  }
  RenderStageTimes *t_;
  double last_ = 0;
};

}  // namespace

const char *RenderStageTimes::name(int stage) {
  static const char *const names[kCount] = {"background", "target", "water", "motion blur",
                                            "scatter", "particles+fish", "sensor", "truth"};
  return stage >= 0 && stage < kCount ? names[stage] : "?";
}

struct SceneRenderer::Impl {
  MarkerArt art;
  std::vector<cv::Mat> mips;       // target reflectance texture, level 0 finest (8U)
  double texel = 0.0;              // metres per level-0 texel
  double x0 = 0.0, y0 = 0.0;       // target-frame position of the texture's top-left
  double sheet_w = 0.0, sheet_h = 0.0;
  cv::Vec<double, 5> dist;
  cv::Mat ray_x, ray_y, ray_len;   // undistorted normalised ray of every pixel, and |ray|
  cv::Mat ray2_x, ray2_y, ray2_len;  // the same at half resolution (background)
  cv::Mat lens;                    // per pixel: vignetting (CV_32F), 1 = none
  cv::Mat lens2;                   // half resolution: torch cone (CV_32F), 0..1
  cv::Mat lens_cone;               // full resolution torch cone
  std::vector<PoseSample> trajectory;
  // Water.
  double beta[3], bscat, light[3], veil[3], gain;
  cv::Mat backdrop;                // CV_32FC3, 0..1, already exposed (photo only)
  bool floor_on_target_plane = false;  // baiae: the board lies on the mosaic floor (z = 0)
  TileTexture floor_tex;
  cv::Mat caustic_tex;             // CV_8U, 256 x 256
  double caustic_mean = 0.3, caustic_texel = 0.5 / 256;
  double torch_light = 0.0;        // torch irradiance at 1 m, in units of the brightest sunlight
  // Hand: where it holds the sheet (target frame, m) and how far the thumb reaches.
  float hand_x = 0, hand_y = 0, thumb_min = 0, thumb_max = 0;
  // Marine snow: a fixed population drifting in the camera's view volume.
  struct Flake { double u, v, z, vu, vv, vz, size, phase; };
  std::vector<Flake> flakes;
  struct Fish { double u, v, z, speed, length, phase, shade; };
  std::vector<Fish> fish;
  // Where each flake and fish is in this frame (scratch, reserved once).
  struct FlakeAt { cv::Rect box; double px, py, alpha0; float L[3], inv2s2, z; };
  std::vector<FlakeAt> flakes_at;
  struct FishAt { cv::Rect box; double px, py, len, ht, dir, wag; float L[3], z; };
  std::vector<FishAt> fish_at;
  std::vector<double> stripe_dist_sum;   // per row stripe: the target pixels' distances, summed
  std::vector<int64_t> stripe_on_count;  // and counted
  cv::Mat noise_bank;              // CV_8SC3, (H + 64) x (W + 64), N(0, 1) x 20, grain applied
  std::vector<float> sigma_lut;    // noise sigma / 20 by radiance x 1024
  float camera_gain[3] = {1.f, 1.f, 1.f};  // the camera's white balance (B, G, R), 1: none
  // Per-frame scratch (reused).
  cv::Mat map_x, map_y, dist_m, on_target, refl, trans[3], radiance, small, small_blur,
      bg, occluded, poly_mask, hidden, mb_src, scatter_w;
  // Bilinear upsampling of the half-resolution background to the frame, as cv::resize
  // INTER_LINEAR does it (same taps and weights), per column and per row; and the full-resolution
  // pixels (first, last) each half-resolution column and row is read by.
  std::vector<UpTap> up_x, up_y;
  std::vector<UpTap> up4_x, up4_y;  // the same from the quarter-resolution scattering blur
  std::vector<std::array<int, 2>> up_support_x, up_support_y;
  bool lens_monotonic = true;      // radial distortion strictly increasing with the radius
  bool reference = false;          // set_reference_passes
  // The pixels that can see a convex polygon on the target plane: the bounding box of its
  // outline's projection, 2 px wider, within the frame; the whole frame when a corner is
  // (nearly) behind the camera or the distortion is not monotonic (the projected outline
  // would then not bound the polygon's pixels).
  cv::Rect image_box(const std::vector<cv::Point3f> &corners, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                     const cv::Matx33d &Rcw, const cv::Matx33d &K, int W, int H) const {
    const cv::Rect frame(0, 0, W, H);
    if (reference) return frame;
    for (const auto &q : corners)
      if ((Rcw * cv::Vec3d(q.x, q.y, q.z) + tvec)[2] <= 0.05) return frame;
    const bool distorted = dist[0] != 0 || dist[1] != 0;
    if (distorted && !lens_monotonic) return frame;
    std::vector<cv::Point3f> outline;
    const int per_edge = distorted ? 64 : 1;  // distortion bends the edges
    for (size_t k = 0; k < corners.size(); ++k) {
      const cv::Point3f &a = corners[k], &b = corners[(k + 1) % corners.size()];
      for (int i = 0; i < per_edge; ++i) outline.push_back(a + (b - a) * ((float) i / per_edge));
    }
    std::vector<cv::Point2f> img;
    cv::projectPoints(outline, rvec, tvec, K, dist, img);
    float x0 = 1e30f, y0 = 1e30f, x1 = -1e30f, y1 = -1e30f;
    for (const auto &q : img) {
      x0 = std::min(x0, q.x); y0 = std::min(y0, q.y); x1 = std::max(x1, q.x); y1 = std::max(y1, q.y);
    }
    // Far outside the frame (or not finite): nothing to clip against but the frame.
    if (!(x0 > -1e6f && y0 > -1e6f && x1 < 1e6f && y1 < 1e6f)) return frame;
    const int ix0 = (int) std::floor(x0) - 2, iy0 = (int) std::floor(y0) - 2;
    const int ix1 = (int) std::ceil(x1) + 3, iy1 = (int) std::ceil(y1) + 3;
    return cv::Rect(ix0, iy0, ix1 - ix0, iy1 - iy0) & frame;
  }
  // Thumb tip x at time t.
  float thumb_x(double t) const {
    // Out from t = 2 s for ~3 s of every 6.5 s, over the marker for about one of them.
    const double s = std::pow(std::max(0.0, std::sin(2 * CV_PI * (t - 2.0) / 6.5)), 4.0);
    return (float) (hand_x + thumb_min + (thumb_max - thumb_min) * s);
  }
  // Whether target-frame point (X, Y) on the sheet's plane is under the glove at time t.
  bool in_hand(float X, float Y, float tip) const {
    if (X > tip + 0.012f || Y < hand_y - 0.04f || X < hand_x - 0.7f || Y > hand_y + 0.37f) return false;
    if (seg_dist2(X, Y, hand_x - 0.004f, hand_y - 0.012f, tip, hand_y - 0.004f) < 0.011f * 0.011f) return true;  // thumb
    if (X > hand_x + 0.0f) return false;
    if (seg_dist2(X, Y, hand_x - 0.055f, hand_y + 0.01f, hand_x - 0.012f, hand_y) < 0.034f * 0.034f) return true;  // palm
    return seg_dist2(X, Y, hand_x - 0.07f, hand_y + 0.02f, hand_x - 0.65f, hand_y + 0.32f) < 0.045f * 0.045f;  // arm
  }
};

SceneRenderer::SceneRenderer(const SceneParams &params) : p_(params), impl_(new Impl) {
  Impl &m = *impl_;
  try {
    const SceneParams &p = p_;
    auto range = [](const char *name, double v, double lo, double hi) {
      auto shown = [](double x) {  // 8, 0.005, 1e+300: as written, not 8.000000
        char text[32];
        std::snprintf(text, sizeof text, "%.10g", x);
        return std::string(text);
      };
      if (!(v >= lo && v <= hi))
        throw Error(std::string(name) + " " + shown(v) + " is out of range [" + shown(lo) + ", " + shown(hi) + "]");
    };
    range("width", p.width, 16, 8192);
    range("height", p.height, 16, 8192);
    range("fps", p.fps, 0.1, 1000);
    range("frame-step", p.frame_step, 1, 100000);
    range("marker-size", p.marker_size, 0.005, 5);
    range("columns", p.columns, 1, 20);
    range("rows", p.rows, 1, 20);
    range("gap", p.gap, 0, 5);
    range("turbidity", p.turbidity, 0, 10);
    range("depth", p.depth, 0, 200);
    range("noise", p.noise, 0, 10);
    range("particles", p.particles, 0, 20);
    range("caustics", p.caustics, 0, 1);
    range("floor-depth", p.floor_depth, 0, 100);
    range("fish", p.fish, 0, 20);
    range("torch", p.torch, 0, 10);
    range("torch-angle", p.torch_angle, 5, 80);
    range("vignetting", p.vignetting, 0, 1);
    range("motion-blur", p.motion_blur, 0, 1);
    range("grain", p.grain, 0, 1);
    range("white-balance", p.white_balance, 0, 1);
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
    if (p.white_balance > 0) {
      const std::array<double, 3> k = camera_white_balance_gains(p);
      for (int c = 0; c < 3; ++c) m.camera_gain[c] = (float) k[c];
    }

    // Torch: a cone from the camera, white, its irradiance at 1 m `torch` times the brightest
    // sunlight; exposure set for paper at the path's middle distance under sun plus torch.
    m.torch_light = p.torch * lmax;
    if (p.torch > 0) {
      const double dmid = 0.5 * (p.near_distance + p.far_distance);
      double best = 0;
      for (int c = 0; c < 3; ++c)
        best = std::max(best, m.light[c] + m.torch_light * std::exp(-m.beta[c] * dmid) / (dmid * dmid));
      m.gain = std::min(kMaxGain, 0.8 / (kPaperWhite * best));
    }
    // Lens: vignetting (cos^4-like fall-off scaled by `vignetting`) and the torch's cone
    // (axis a little up and left of the optical axis, torch-angle half-width, the soft edge from
    // 0.75 to 1.25 times it).
    {
      const int W = p.width, H = p.height;
      m.lens.create(H, W, CV_32F);
      m.lens_cone.create(H, W, CV_32F);
      const float vg = (float) p.vignetting;
      const float ax = -0.06f, ay = -0.08f;
      const float an = 1.f / std::sqrt(ax * ax + ay * ay + 1.f);
      // 23 deg: full light within 0.30 rad, none beyond 0.50 rad (half at ~0.4 rad = 23 deg).
      const float cs = (float) (p.torch_angle / 23.0);
      const float c_in = std::cos(0.30f * cs), c_out = std::cos(std::min(0.50f * cs, 1.55f));
      for (int y = 0; y < H; ++y) {
        const float *rx = m.ray_x.ptr<float>(y), *ry = m.ray_y.ptr<float>(y), *rl = m.ray_len.ptr<float>(y);
        float *l = m.lens.ptr<float>(y), *cn = m.lens_cone.ptr<float>(y);
        for (int x = 0; x < W; ++x) {
          const float cosa = 1.f / rl[x];
          const float c4 = cosa * cosa * cosa * cosa;
          l[x] = 1.f - vg * 0.6f * std::min(1.f, (1.f - c4) / 0.55f);
          const float ct = (rx[x] * ax + ry[x] * ay + 1.f) * an / rl[x];
          cn[x] = p.torch > 0 ? smoothstep(c_out, c_in, ct) * (0.75f + 0.25f * ct) : 0.f;
        }
      }
      const cv::Size half((W + 1) / 2, (H + 1) / 2);
      cv::resize(m.ray_x, m.ray2_x, half, 0, 0, cv::INTER_AREA);
      cv::resize(m.ray_y, m.ray2_y, half, 0, 0, cv::INTER_AREA);
      cv::resize(m.ray_len, m.ray2_len, half, 0, 0, cv::INTER_AREA);
      cv::resize(m.lens_cone, m.lens2, half, 0, 0, cv::INTER_AREA);
      // cv::resize INTER_LINEAR's taps from the half-resolution background to the frame.
      auto taps = [](int dsize, int ssize, std::vector<UpTap> &up, std::vector<std::array<int, 2>> &support) {
        const double scale = (double) ssize / dsize;
        up.resize(dsize);
        support.assign(ssize, {INT32_MAX, -1});
        for (int d = 0; d < dsize; ++d) {
          float f = (float) ((d + 0.5) * scale - 0.5);
          int sx = (int) std::floor(f);
          f -= sx;
          if (sx < 0) { f = 0; sx = 0; }
          if (sx >= ssize - 1) { f = 0; sx = ssize - 1; }
          up[d] = {sx, std::min(sx + 1, ssize - 1), 1.f - f, f};
          for (int i : {up[d].i0, up[d].i1}) {
            support[i][0] = std::min(support[i][0], d);
            support[i][1] = std::max(support[i][1], d);
          }
        }
        for (auto &sp : support)
          if (sp[1] < 0) sp = {0, -1};  // read by no pixel
      };
      taps(W, half.width, m.up_x, m.up_support_x);
      taps(H, half.height, m.up_y, m.up_support_y);
      std::vector<std::array<int, 2>> unused;
      taps(W, std::max(1, W / 4), m.up4_x, unused);
      taps(H, std::max(1, H / 4), m.up4_y, unused);
      // 1 + 3 k1 r^2 + 5 k2 r^4 > 0 for every r: d(r (1 + k1 r^2 + k2 r^4))/dr.
      m.lens_monotonic = (p.k1 >= 0 && p.k2 >= 0) || (p.k2 > 0 && 9 * p.k1 * p.k1 < 20 * p.k2);
    }

    // Seabed (procedural sand and rock; for the Baiae board its mosaic floor) and caustics:
    // made once per seed and shared by every renderer of the process.
    cv::RNG rng(mix64(p.seed ^ 0xB4C4D809ull));
    m.floor_on_target_plane = p.target == "baiae";
    {
      struct Textures { TileTexture sand, mosaic; cv::Mat caustics; double caustic_mean; };
      static std::mutex lock;
      static std::map<uint64_t, std::shared_ptr<const Textures>> cache;
      std::shared_ptr<const Textures> tx;
      {
        std::lock_guard<std::mutex> g(lock);
        auto it = cache.find(p.seed);
        if (it != cache.end()) tx = it->second;
      }
      if (!tx) {
        auto made = std::make_shared<Textures>();
        cv::RNG trng(mix64(p.seed ^ 0x5EABEDull));
        const cv::Mat sand = make_sand(trng);
        made->sand.build(sand, 0.004);
        made->mosaic.build(make_mosaic(trng, sand), 0.0025);
        made->caustics = make_caustics(trng, made->caustic_mean);
        std::lock_guard<std::mutex> g(lock);
        if (cache.size() > 8) cache.clear();
        tx = cache.emplace(p.seed, made).first->second;
      }
      m.floor_tex = m.floor_on_target_plane ? tx->mosaic : tx->sand;
      m.caustic_tex = tx->caustics;
      m.caustic_mean = tx->caustic_mean;
    }
    if (!p.backdrop_location.empty()) {
      // A regular file of at most kMaxBackdropFileBytes (uwar/io/files.hpp): imread would wait
      // on a FIFO forever.
      const std::string bytes = io::read_regular_file(p.backdrop_location, "backdrop-location", kMaxBackdropFileBytes);
      cv::Mat photo = cv::imdecode(cv::Mat(1, (int) bytes.size(), CV_8UC1, (void *) bytes.data()), cv::IMREAD_COLOR);
      if (photo.empty())
        throw Error("cannot read backdrop image '" + p.backdrop_location + "'");
      cv::resize(photo, photo, cv::Size((p.width + 1) / 2, (p.height + 1) / 2), 0, 0, cv::INTER_AREA);
      photo.convertTo(m.backdrop, CV_32FC3, 1.0 / 255);
    }

    // The hand holds the sheet's left edge level with the first marker row; its thumb
    // reaches from half the quiet zone to a third of a marker past the marker's edge.
    if (p.hand && !obj_corners_.empty()) {
      m.hand_x = (float) m.x0;
      m.hand_y = 0.5f * (obj_corners_[0][0].y + obj_corners_[0][3].y);
      const float quiet = obj_corners_[0][0].x - m.hand_x;
      m.thumb_min = 0.45f * quiet;
      m.thumb_max = quiet + 0.3f * (float) p.marker_size;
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
    // Fish: cross the view at 0.4..3.5 m, now and then (their lane is 4 frame widths long).
    const int n_fish = (int) std::lround(p.fish * 4.0);
    for (int i = 0; i < n_fish; ++i) {
      Impl::Fish fi;
      fi.u = rng.uniform(0.0, 4.0);
      fi.v = rng.uniform(0.05, 0.95);
      fi.z = rng.uniform(0.4, 3.5);
      fi.speed = rng.uniform(0.25, 0.7) * (rng.uniform(0.0, 1.0) < 0.5 ? -1 : 1);  // m/s
      fi.length = rng.uniform(0.06, 0.22);
      fi.phase = rng.uniform(0.0, 2 * CV_PI);
      fi.shade = rng.uniform(0.12, 0.45);
      m.fish.push_back(fi);
    }
    m.flakes_at.reserve(m.flakes.size());
    m.fish_at.reserve(m.fish.size());

    // Sensor noise bank: N(0, 1) per pixel and channel, correlated over ~3 px by `grain` (the
    // camera's denoising and compression), stored x 20 in 8 bit; frames read it at a random
    // offset per stripe. A sigma table by radiance replaces the per-pixel square root.
    if (p.noise > 0) {
      const int bw = p.width + 64, bh = p.height + 64;
      cv::Mat white(bh, bw, CV_32FC3);
      cv::RNG nrng(mix64(p.seed ^ 0x4E015Eull));
      nrng.fill(white, cv::RNG::NORMAL, 0, 1);
      cv::Mat mixed = white;
      if (p.grain > 0) {
        cv::Mat blur;
        cv::GaussianBlur(white, blur, cv::Size(), 1.3);
        mixed = (1.0 - p.grain) * white + p.grain * 4.6 * blur;  // 4.6: blur's sd back to ~1
        cv::Scalar mean, sd;
        cv::meanStdDev(mixed.reshape(1), mean, sd);
        mixed = mixed / std::max(sd[0], 1e-6);
      }
      mixed.convertTo(m.noise_bank, CV_8SC3, 20.0);
      const float shot = (float) (m.gain / kFullWell);
      const float read2 = (float) std::pow(kReadNoise * m.gain / kFullWell, 2);
      m.sigma_lut.resize(2049);
      for (int i = 0; i <= 2048; ++i)
        m.sigma_lut[i] = (float) (p.noise * std::sqrt(i / 1024.0 * shot + read2) / 20.0);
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

void SceneRenderer::set_reference_passes(bool on) { impl_->reference = on; }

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
  const double t = (double) index * p.frame_step / p.fps;
  StageClock clock(stage_times_);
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

  const float c0x = (float) Rwc(0, 0), c0y = (float) Rwc(1, 0), c0z = (float) Rwc(2, 0);
  const float c1x = (float) Rwc(0, 1), c1y = (float) Rwc(1, 1), c1z = (float) Rwc(2, 1);
  const float c2x = (float) Rwc(0, 2), c2y = (float) Rwc(1, 2), c2z = (float) Rwc(2, 2);
  const float Cx = (float) C[0], Cy = (float) C[1], Cz = (float) C[2];
  // Auto exposure: with a torch it follows the light on the target at this frame's distance.
  double gain = m.gain;
  if (m.torch_light > 0) {
    const double dt = std::max(dc, 0.2);
    double best = 0;
    for (int c = 0; c < 3; ++c)
      best = std::max(best, m.light[c] + m.torch_light * std::exp(-m.beta[c] * dt) / (dt * dt));
    gain = std::min(kMaxGain, 0.8 / (kPaperWhite * best));
  }
  const float g = (float) gain;
  const float E[3] = {(float) m.light[0], (float) m.light[1], (float) m.light[2]};
  const float B[3] = {(float) m.veil[0], (float) m.veil[1], (float) m.veil[2]};
  const float beta[3] = {(float) m.beta[0], (float) m.beta[1], (float) m.beta[2]};
  const float torch = (float) m.torch_light;
  // Torch light scattered back by the water in its cone, against the veiling light.
  const float Bt = (float) (0.06 * torch * m.bscat / std::max(1e-6, m.bscat + 0.05));
  const double caus_amp = p.caustics * std::exp(-p.depth / 10.0);
  const bool caustics = caus_amp > 1e-4;
  const float camp = (float) caus_amp, cmean = (float) m.caustic_mean;
  const float ct_scale = (float) (1.0 / m.caustic_texel);
  const float tt = (float) t;
  // Caustics at a surface point (metres): two drifting ridge networks.
  auto caustic = [&](float X, float Y) {
    const cv::Mat &ct = m.caustic_tex;
    auto at = [&ct](float u, float v) {
      const int x = (int) ((int64_t) floor_exact(u) & 255), y = (int) ((int64_t) floor_exact(v) & 255);
      return (float) ct.at<uint8_t>(y, x);
    };
    const float a = at((X + 0.031f * tt) * ct_scale, (Y + 0.017f * tt) * ct_scale);
    const float b = at((X * 1.37f - 0.023f * tt + 0.3f) * ct_scale, (Y * 1.37f + 0.029f * tt) * ct_scale);
    return std::max(0.f, 1.f + camp * 2.5f * ((a + b) * (0.5f / 255.f) - cmean));
  };
  const float tip = p.hand ? m.thumb_x(t) : 0.f;

  // 1. The target plane at full resolution: which pixels see the sheet (or the glove),
  // their texture coordinates and distance; only within the image box of the sheet and of the
  // glove (image_box), the rest of the frame sees neither.
  m.map_x.create(H, W, CV_32F);
  m.map_y.create(H, W, CV_32F);
  m.dist_m.create(H, W, CV_32F);
  m.on_target.create(H, W, CV_8U);
  m.refl.create(H, W, CV_8U);
  const float inv_tx = (float) (1.0 / tx), ox = (float) m.x0, oy = (float) m.y0;
  const float sw = (float) m.sheet_w, sh = (float) m.sheet_h;
  const cv::Rect frame(0, 0, W, H);
  const cv::Rect sheet_box = m.image_box({{(float) m.x0, (float) m.y0, 0}, {(float) -m.x0, (float) m.y0, 0},
                                          {(float) -m.x0, (float) -m.y0, 0}, {(float) m.x0, (float) -m.y0, 0}},
                                         rvec, tvec, Rcw, K_, W, H);
  // The glove's pixels: within the image box of its target-plane box.
  bool hand = p.hand;
  cv::Rect hand_box = frame;
  if (hand) {
    hand_box = m.image_box({{m.hand_x - 0.72f, m.hand_y - 0.05f, 0}, {tip + 0.02f, m.hand_y - 0.05f, 0},
                            {tip + 0.02f, m.hand_y + 0.38f, 0}, {m.hand_x - 0.72f, m.hand_y + 0.38f, 0}},
                           rvec, tvec, Rcw, K_, W, H);
    hand = !hand_box.empty();
  }
  // The mean distance of the target's pixels (the forward scattering's spread), summed per
  // stripe here where the distances are written, added up in stripe order below.
  const int n_stripes = (H + kStripeRows - 1) / kStripeRows;
  m.stripe_dist_sum.assign(n_stripes, 0.0);
  m.stripe_on_count.assign(n_stripes, 0);
  for_stripes(H, [&](int stripe, int ya, int yb) {
  const int bx0 = sheet_box.x, bx1 = sheet_box.br().x;
  double dist_sum = 0;
  int64_t on_count = 0;
  for (int y = ya; y < yb; ++y) {
    const float *rx = m.ray_x.ptr<float>(y), *ry = m.ray_y.ptr<float>(y), *rl = m.ray_len.ptr<float>(y);
    float *mx = m.map_x.ptr<float>(y), *my = m.map_y.ptr<float>(y), *dd = m.dist_m.ptr<float>(y);
    uint8_t *on = m.on_target.ptr<uint8_t>(y);
    if (y < sheet_box.y || y >= sheet_box.br().y) {
      std::memset(on, 0, W);
    } else {
      std::memset(on, 0, bx0);
      std::memset(on + bx1, 0, W - bx1);
      for (int x = bx0; x < bx1; ++x) {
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
    if (hand && y >= hand_box.y && y < hand_box.br().y)
      for (int x = hand_box.x; x < hand_box.br().x; ++x) {
        const float dx = c0x * rx[x] + c1x * ry[x] + c2x;
        const float dy = c0y * rx[x] + c1y * ry[x] + c2y;
        const float dz = c0z * rx[x] + c1z * ry[x] + c2z;
        const float s = (dz != 0.f) ? -Cz / dz : -1.f;
        if (s <= 0.f) continue;
        const float X = Cx + s * dx, Y = Cy + s * dy;
        if (m.in_hand(X, Y, tip)) {
          on[x] = 128;
          dd[x] = s * rl[x];
          mx[x] = X;  // target-frame position for the glove's shading
          my[x] = Y;
        }
      }
    for (int x = 0; x < W; ++x)
      if (on[x]) {
        dist_sum += dd[x];
        ++on_count;
      }
  }
  m.stripe_dist_sum[stripe] = dist_sum;
  m.stripe_on_count[stripe] = on_count;
  });
  if (!sheet_box.empty()) {
    cv::Mat refl_box = m.refl(sheet_box);
    cv::remap(tex, refl_box, m.map_x(sheet_box), m.map_y(sheet_box), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  }
  clock.mark(RenderStageTimes::Target);

  // 2. Background at half resolution: the seabed (sand and rock, or the mosaic floor the
  // board lies on) through the water, or open water brighter towards the surface. Only where
  // a pixel off the target is interpolated from it (within the sheet's box the 4 x 4 pixels
  // each half-resolution pixel reaches are checked).
  const int W2 = m.ray2_x.cols, H2 = m.ray2_x.rows;
  if (m.bg.rows != H2 || m.bg.cols != W2) {
    // Pixels no off-target pixel reads are left as they were: defined once.
    m.bg.create(H2, W2, CV_32FC3);
    m.bg.setTo(0);
  }
  const bool photo = !m.backdrop.empty();
  const float f2 = (float) (K_(0, 0) / 2);
  // Up (towards the surface) in the target frame: -y for a sheet held upright, -z for the
  // board lying on the floor (the camera looks down at it).
  const bool flat = m.floor_on_target_plane;
  const float floor_y = (float) p.floor_depth;
  for_stripes(H2, [&](int, int ya, int yb) {
  thread_local WaterBatch wb;
  auto flush = [&](cv::Vec3f *o) { flush_water_batch(wb, o, E, B, beta, !m.reference); };
  for (int y = ya; y < yb; ++y) {
    const float *rx = m.ray2_x.ptr<float>(y), *ry = m.ray2_y.ptr<float>(y), *rl = m.ray2_len.ptr<float>(y);
    const float *cone = m.lens2.ptr<float>(y);
    cv::Vec3f *o = m.bg.ptr<cv::Vec3f>(y);
    const cv::Vec3f *ph = photo ? m.backdrop.ptr<cv::Vec3f>(y) : nullptr;
    const int sy0 = m.up_support_y[y][0], sy1 = m.up_support_y[y][1];
    const bool rows_in_box = !m.reference && sy0 >= sheet_box.y && sy1 < sheet_box.br().y;
    for (int x = 0; x < W2; ++x) {
      if (rows_in_box) {
        const int sx0 = m.up_support_x[x][0], sx1 = m.up_support_x[x][1];
        if (sx0 >= sheet_box.x && sx1 < sheet_box.br().x) {
          bool needed = false;
          for (int yy = sy0; yy <= sy1 && !needed; ++yy) {
            const uint8_t *on = m.on_target.ptr<uint8_t>(yy);
            for (int xx = sx0; xx <= sx1; ++xx) needed |= on[xx] == 0;
          }
          if (!needed) continue;
        }
      }
      const float dx = c0x * rx[x] + c1x * ry[x] + c2x;
      const float dy = c0y * rx[x] + c1y * ry[x] + c2y;
      const float dz = c0z * rx[x] + c1z * ry[x] + c2z;
      const float inv = 1.f / rl[x];
      const float up = -(flat ? dz : dy) * inv;  // ray's upward component
      float s = -1.f, X = 0, Y = 0;
      if (flat) {
        if (dz * Cz < 0) { s = -Cz / dz; X = Cx + s * dx; Y = Cy + s * dy; }
      } else if (dy > 0 && Cy < floor_y) {
        s = (floor_y - Cy) / dy; X = Cx + s * dx; Y = Cz + s * dz;
      }
      const float d = s > 0 ? s * rl[x] : 1e9f;
      // Veiling light: brighter looking up, darker looking down.
      const float vl = std::clamp(1.f + 0.45f * up, 0.5f, 1.5f);
      const float tl = Bt * cone[x];
      if (photo) {
        for (int c = 0; c < 3; ++c) {
          const float T = std::exp(-beta[c] * 2.f);
          o[x][c] = ph[x][c] * T + g * (B[c] + tl) * (1 - T);
        }
        continue;
      }
      if (d > 200.f) {
        for (int c = 0; c < 3; ++c) o[x][c] = g * (B[c] * vl + tl);
        continue;
      }
      const float cosi = std::max(0.08f, std::abs(flat ? dz : dy) * inv);
      float rho[3];
      m.floor_tex.sample(X, Y, d / (f2 * cosi), rho);
      const int k = wb.n++;
      wb.x[k] = x;
      wb.pre[k] = g;
      for (int c = 0; c < 3; ++c) wb.rho[c][k] = rho[c];
      wb.L[k] = caustics ? caustic(X, Y) : 1.f;
      wb.tor[k] = torch > 0 ? torch * cone[x] / std::max(d * d, 0.04f) : 0.f;
      wb.vl[k] = vl;
      wb.tl[k] = tl;
      wb.d[k] = d;
      if (wb.n == WaterBatch::kMax) flush(o);
    }
    flush(o);
  }
  });
  clock.mark(RenderStageTimes::Background);

  // 3. Water on the target: direct signal attenuated exp(-beta d) (twice for the torch's
  // light, which travels there and back), plus backscatter B (1 - exp(-beta d)); lens
  // vignetting. Off the target: the background, bilinearly upsampled as cv::resize does.
  m.radiance.create(H, W, CV_32FC3);
  for_stripes(H, [&](int, int ya, int yb) {
  thread_local WaterBatch wb;
  auto flush = [&](cv::Vec3f *o) { flush_water_batch(wb, o, E, B, beta, !m.reference); };
  thread_local HRowCache hrows;
  hrows.of[0] = hrows.of[1] = -1;
  const UpTap *ux = m.up_x.data();
  for (int y = ya; y < yb; ++y) {
    const uint8_t *on = m.on_target.ptr<uint8_t>(y), *J = m.refl.ptr<uint8_t>(y);
    const float *mx = m.map_x.ptr<float>(y), *my = m.map_y.ptr<float>(y), *dd = m.dist_m.ptr<float>(y);
    const float *lens = m.lens.ptr<float>(y), *cone = m.lens_cone.ptr<float>(y);
    const float *h0 = hrows.get(m.bg, m.up_y[y].i0, -2, ux, W), *h1 = hrows.get(m.bg, m.up_y[y].i1, m.up_y[y].i0, ux, W);
    const float wy0 = m.up_y[y].w0, wy1 = m.up_y[y].w1;
    cv::Vec3f *o = m.radiance.ptr<cv::Vec3f>(y);
    // Every pixel the background (then the target's pixels overwritten below).
    float *of = m.radiance.ptr<float>(y);
    int x = 0;
#if CV_SIMD128
    if (!m.reference) {
      const cv::v_float32x4 vw0 = cv::v_setall_f32(wy0), vw1 = cv::v_setall_f32(wy1);
      for (; x + 4 <= W; x += 4) {
        cv::v_float32x4 a0, a1, a2, b0, b1, b2;
        cv::v_load_deinterleave(h0 + 3 * x, a0, a1, a2);
        cv::v_load_deinterleave(h1 + 3 * x, b0, b1, b2);
        const cv::v_float32x4 l = cv::v_load(lens + x);
        cv::v_store_interleave(of + 3 * x, (a0 * vw0 + b0 * vw1) * l, (a1 * vw0 + b1 * vw1) * l,
                               (a2 * vw0 + b2 * vw1) * l);
      }
    }
#endif
    for (; x < W; ++x)
      for (int c = 0; c < 3; ++c) of[3 * x + c] = (h0[3 * x + c] * wy0 + h1[3 * x + c] * wy1) * lens[x];
    for (int x = 0; x < W; ++x) {
      if (!on[x]) continue;
      float rho, X, Y;
      if (on[x] == 255) {
        rho = (float) (kInkBlack + (kPaperWhite - kInkBlack) * J[x] * (1.0 / 255.0));
        X = (mx[x] + 0.5f) * (float) tx + ox;
        Y = (my[x] + 0.5f) * (float) tx + oy;
      } else {  // black neoprene glove, a little sheen across the knuckles
        X = mx[x];
        Y = my[x];
        rho = 0.035f + 0.03f * std::max(0.f, std::sin(90.f * X + 40.f * Y));
      }
      const int k = wb.n++;
      wb.x[k] = x;
      wb.pre[k] = lens[x] * g;
      for (int c = 0; c < 3; ++c) wb.rho[c][k] = rho;
      wb.L[k] = caustics ? caustic(X, Y) : 1.f;
      wb.tor[k] = torch > 0 ? torch * cone[x] / std::max(dd[x] * dd[x], 0.04f) : 0.f;
      wb.vl[k] = 1.f;  // B * 1 = B: the same floats as without the veil's slope
      wb.tl[k] = Bt * cone[x];
      wb.d[k] = dd[x];
      if (wb.n == WaterBatch::kMax) flush(o);
    }
    flush(o);
  }
  });
  clock.mark(RenderStageTimes::Water);

  // 4. Motion blur: the image moves by `motion` px during the exposure (the target centre's
  // motion between t -/+ half the exposure); the target's box is averaged along that line,
  // centred on the frame's time, so the truth (at t) stays on the blurred edges' middle.
  if (p.motion_blur > 0) {
    const double half = 0.5 * p.motion_blur / p.fps;
    cv::Vec3d ra, ta, rb, tb;
    pose_at(t - half, ra, ta);
    pose_at(t + half, rb, tb);
    std::vector<cv::Point3f> centre = {cv::Point3f(0, 0, 0)};
    std::vector<cv::Point2f> pa, pb;
    cv::projectPoints(centre, ra, ta, K_, m.dist, pa);
    cv::projectPoints(centre, rb, tb, K_, m.dist, pb);
    const cv::Point2f mv = pb[0] - pa[0];
    const double len = cv::norm(mv);
    if (len >= 1.0 && len < 200) {
      const int taps = std::min(9, (int) std::ceil(len) + 1);
      std::vector<cv::Point> shifts;
      int reach = 0;
      for (int k = 0; k < taps; ++k) {
        const float u = (float) k / (taps - 1) - 0.5f;
        shifts.emplace_back(cvRound(u * mv.x), cvRound(u * mv.y));
        reach = std::max({reach, std::abs(shifts.back().x), std::abs(shifts.back().y)});
      }
      // The target's box (it is the part with edges), within reach of the frame's border.
      std::vector<cv::Point2f> img;
      std::vector<cv::Point3f> sheet = {{(float) m.x0, (float) m.y0, 0}, {(float) -m.x0, (float) m.y0, 0},
                                        {(float) -m.x0, (float) -m.y0, 0}, {(float) m.x0, (float) -m.y0, 0}};
      bool front = true;
      for (const auto &q : sheet) front &= (Rcw * cv::Vec3d(q.x, q.y, q.z) + tvec)[2] > 0.05;
      if (front) {
        cv::projectPoints(sheet, rvec, tvec, K_, m.dist, img);
        cv::Rect box = cv::boundingRect(img);
        box.x -= 2 * reach; box.y -= 2 * reach; box.width += 4 * reach; box.height += 4 * reach;
        box &= cv::Rect(reach, reach, W - 2 * reach, H - 2 * reach);
        if (box.width > 0 && box.height > 0) {
          const cv::Rect src_box(box.x - reach, box.y - reach, box.width + 2 * reach, box.height + 2 * reach);
          m.radiance(src_box).copyTo(m.mb_src);
          const float wgt = 1.f / taps;
          for_stripes(box.height, [&](int, int ya, int yb) {
            for (int y = ya; y < yb; ++y) {
              cv::Vec3f *o = m.radiance.ptr<cv::Vec3f>(box.y + y) + box.x;
              for (int x = 0; x < box.width; ++x) o[x] = cv::Vec3f(0, 0, 0);
              for (const cv::Point &sft : shifts) {
                const cv::Vec3f *s = m.mb_src.ptr<cv::Vec3f>(y + reach + sft.y) + reach + sft.x;
                for (int x = 0; x < box.width; ++x) o[x] += s[x];
              }
              for (int x = 0; x < box.width; ++x) o[x] *= wgt;
            }
          });
        }
      }
    }
  }

  clock.mark(RenderStageTimes::MotionBlur);
  // 5. Forward scattering: part 1 - exp(-b d / 2) of the direct light arrives blurred
  // with a spread that grows with the distance travelled (small-angle scattering). The
  // blur is smooth: it is made at a quarter of the resolution. Its blend into the frame is
  // done below, stripe by stripe with the sprites and the sensor.
  bool scatter = false;
  float half_b = 0.f;
  if (m.bscat > 0) {
    double dist_sum = 0;
    int64_t on_count = 0;
    for (int i = 0; i < n_stripes; ++i) {
      dist_sum += m.stripe_dist_sum[i];
      on_count += m.stripe_on_count[i];
    }
    const double mean_d = on_count ? dist_sum / (double) on_count : 0.0;
    const double sigma = std::clamp(0.6 * m.bscat * mean_d * K_(0, 0) / 1000.0, 0.0, 6.0);
    if (sigma > 0.3) {
      scatter = true;
      half_b = (float) (0.5 * m.bscat);
      const cv::Size q(std::max(1, W / 4), std::max(1, H / 4));
      cv::resize(m.radiance, m.small, q, 0, 0, cv::INTER_AREA);
      const double s4 = std::sqrt(std::max(0.0, sigma * sigma / 16.0 - 0.25));
      if (s4 > 0.1) cv::GaussianBlur(m.small, m.small_blur, cv::Size(), s4);
      else m.small.copyTo(m.small_blur);
    }
  }
  clock.mark(RenderStageTimes::Scatter);

  // 6. Marine snow and fish: lit by the sun, attenuated by the water in front of them; they
  // hide the target where opaque and nearer than it. Placed once per frame here, drawn below
  // in row stripes (each stripe draws every sprite that reaches it, in the same order, so
  // every pixel gets the same operations as when drawn one sprite after another).
  const double fx = K_(0, 0);
  auto wrap = [](double v, double lo, double hi) {
    const double span = hi - lo;
    return lo + std::fmod(std::fmod(v - lo, span) + span, span);
  };
  std::vector<Impl::FlakeAt> &flakes_at = m.flakes_at;
  flakes_at.clear();
  for (const Impl::Flake &fl : m.flakes) {
    const double u = wrap(fl.u + fl.vu * t + 0.003 * std::sin(0.7 * t + fl.phase), -0.1, 1.1);
    const double v = wrap(fl.v + fl.vv * t, -0.1, 1.1);
    const double z = wrap(fl.z + fl.vz * t, 0.15, 6.15);
    const double px = u * W, py = v * H;
    // Out of focus near the lens: grows and fades.
    const double r = std::max(0.6, fl.size * fx / z) * (z < 0.4 ? 2.5 : 1.0);
    const int R = (int) std::ceil(2.5 * r);
    Impl::FlakeAt f;
    f.box = cv::Rect((int) px - R, (int) py - R, 2 * R + 1, 2 * R + 1) & cv::Rect(0, 0, W, H);
    if (f.box.empty()) continue;
    f.px = px;
    f.py = py;
    f.alpha0 = (z < 0.4 ? 0.35 : 0.9);
    for (int c = 0; c < 3; ++c) {
      const double Tz = std::exp(-m.beta[c] * z);
      f.L[c] = (float) (gain * (0.9 * m.light[c] * Tz + m.veil[c] * (1 - Tz)));
    }
    f.inv2s2 = (float) (1.0 / (2.0 * r * r * 0.36));
    f.z = (float) z;
    flakes_at.push_back(f);
  }
  std::vector<Impl::FishAt> &fish_at = m.fish_at;
  fish_at.clear();
  for (const Impl::Fish &fi : m.fish) {
    // Along its lane at constant speed; the lane wraps every 4 frame widths.
    const double lane_w = 4.0;
    const double half_w = fi.z * W / (2.0 * fx);  // metres of half frame width at z
    const double u = wrap(fi.u + fi.speed * t / (2 * half_w), -1.5, lane_w - 1.5);
    if (u < -0.3 || u > 1.3) continue;
    Impl::FishAt f;
    f.px = u * W;
    f.py = fi.v * H + 0.02 * H * std::sin(0.5 * t + fi.phase);
    f.len = fi.length * fx / fi.z;
    f.ht = 0.32 * f.len;
    f.dir = fi.speed > 0 ? 1.0 : -1.0;
    f.wag = 0.25 * std::sin(9.0 * t + fi.phase);
    const int R = (int) std::ceil(0.9 * f.len) + 2;
    f.box = cv::Rect((int) f.px - R, (int) f.py - R, 2 * R + 1, 2 * R + 1) & cv::Rect(0, 0, W, H);
    if (f.box.empty() || f.len < 2) continue;
    for (int c = 0; c < 3; ++c) {
      const double Tz = std::exp(-m.beta[c] * fi.z);
      f.L[c] = (float) (gain * (fi.shade * m.light[c] * Tz + m.veil[c] * (1 - Tz)));
    }
    f.z = (float) fi.z;
    fish_at.push_back(f);
  }
  m.occluded.create(H, W, CV_8U);
  clock.mark(RenderStageTimes::Particles);

  // 7. Sensor: shot noise (variance ~ signal x gain) and read noise (~ gain) from the noise
  // bank at a per-stripe offset, quantised.
  const bool noisy = p.noise > 0;
  out.create(H, W, CV_8UC3);
  const uint64_t frame_seed = mix64(p.seed * 0x100000001B3ull + index);
  const float *lut = noisy ? m.sigma_lut.data() : nullptr;
  const float *const radiance0 = m.radiance.ptr<float>(0);
  const size_t rad_step = m.radiance.step / sizeof(float);
  const int8_t *const bank0 = noisy ? m.noise_bank.ptr<int8_t>(0) : nullptr;
  const size_t bank_step = noisy ? m.noise_bank.step : 0;
  uint8_t *const out0 = out.ptr<uint8_t>(0);
  const size_t out_step = out.step;
  // 5-7 in one pass over row stripes: while a stripe's rows are in the cache, the scattering
  // blend, the sprites and the sensor (each pixel gets the operations of the three passes
  // in their order; no pass reads another row of the stripe). With stage timing on, each
  // step's thread CPU time is added to its stage (all of it on the calling thread when
  // OpenCV runs one thread); with wall-time stage timing the whole pass counts as the sensor.
  const bool split_times = stage_times_ && !stage_times_->wall;
  std::atomic<int64_t> step_ns[3] = {{0}, {0}, {0}};
  for_stripes(H, [&](int stripe, int ya, int yb) {
    int64_t t_prev = split_times ? thread_cpu_ns() : 0;
    auto lap = [&](int k) {
      if (!split_times) return;
      const int64_t t_now = thread_cpu_ns();
      step_ns[k] += t_now - t_prev;
      t_prev = t_now;
    };
    if (scatter) {
      thread_local HRowCache hrows;
      hrows.of[0] = hrows.of[1] = -1;
      thread_local std::vector<float> wrow;
      wrow.resize(W);
      const UpTap *ux = m.up4_x.data();
      for (int y = ya; y < yb; ++y) {
        const uint8_t *on = m.on_target.ptr<uint8_t>(y);
        const float *dd = m.dist_m.ptr<float>(y);
        const float *h0 = hrows.get(m.small_blur, m.up4_y[y].i0, -2, ux, W);
        const float *h1 = hrows.get(m.small_blur, m.up4_y[y].i1, m.up4_y[y].i0, ux, W);
        const float wy0 = m.up4_y[y].w0, wy1 = m.up4_y[y].w1;
        float *w = wrow.data();
        for (int x = 0; x < W; ++x) w[x] = on[x] ? 1.f - fast_exp_neg(-half_b * dd[x]) : 0.6f;
        float *o = m.radiance.ptr<float>(y);
        int x = 0;
#if CV_SIMD128
        if (!m.reference) {
          const cv::v_float32x4 vw0 = cv::v_setall_f32(wy0), vw1 = cv::v_setall_f32(wy1);
          for (; x + 4 <= W; x += 4) {
            cv::v_float32x4 a[3], b[3], r[3];
            cv::v_load_deinterleave(h0 + 3 * x, a[0], a[1], a[2]);
            cv::v_load_deinterleave(h1 + 3 * x, b[0], b[1], b[2]);
            cv::v_load_deinterleave(o + 3 * x, r[0], r[1], r[2]);
            const cv::v_float32x4 wv = cv::v_load(w + x);
            for (int c = 0; c < 3; ++c) r[c] = r[c] + wv * ((a[c] * vw0 + b[c] * vw1) - r[c]);
            cv::v_store_interleave(o + 3 * x, r[0], r[1], r[2]);
          }
        }
#endif
        for (; x < W; ++x)
          for (int c = 0; c < 3; ++c) {
            const float bl = h0[3 * x + c] * wy0 + h1[3 * x + c] * wy1;
            o[3 * x + c] = o[3 * x + c] + w[x] * (bl - o[3 * x + c]);
          }
      }
    }
    lap(0);
    for (int yy = ya; yy < yb; ++yy) std::memset(m.occluded.ptr<uint8_t>(yy), 0, W);
    // fn(y, radiance row, distance row, on-target row, occlusion row) for the rows of a
    // sprite's box within this stripe.
    auto sprite_rows = [&](const cv::Rect &box, const auto &fn) {
      for (int yy = std::max(ya, box.y), y1 = std::min(yb, box.y + box.height); yy < y1; ++yy)
        fn(yy, m.radiance.ptr<cv::Vec3f>(yy), m.dist_m.ptr<float>(yy), m.on_target.ptr<uint8_t>(yy),
           m.occluded.ptr<uint8_t>(yy));
    };
    for (const Impl::FlakeAt &f : flakes_at) {
      sprite_rows(f.box, [&](int yy, cv::Vec3f *o, const float *dd, const uint8_t *on, uint8_t *occ) {
        const float ddy = (float) (yy - f.py);
        for (int xx = f.box.x; xx < f.box.x + f.box.width; ++xx) {
          const float ddx = (float) (xx - f.px);
          const float e = (ddx * ddx + ddy * ddy) * f.inv2s2;
          if (e > 4.6f) continue;  // alpha < 0.01
          const float a = (float) f.alpha0 * std::exp(-e);
          const bool in_front = !on[xx] || f.z < dd[xx];
          if (!in_front) continue;
          for (int c = 0; c < 3; ++c) o[xx][c] += a * (f.L[c] - o[xx][c]);
          if (a > 0.5f && on[xx]) occ[xx] = 255;
        }
      });
    }
    for (const Impl::FishAt &f : fish_at) {
      sprite_rows(f.box, [&](int yy, cv::Vec3f *o, const float *dd, const uint8_t *on, uint8_t *occ) {
        for (int xx = f.box.x; xx < f.box.x + f.box.width; ++xx) {
          // Body: an ellipse of half-axes len/2 x ht/2; tail: a wagging triangle behind it.
          const double ax = f.dir * (xx - f.px) / (0.5 * f.len), ay = (yy - f.py) / (0.5 * f.ht);
          double inside = 1.0 - (ax * ax + ay * ay);  // > 0 inside the body
          const double tx_ = -ax - 1.0;              // behind the body, 0..0.6
          if (tx_ > -0.05 && tx_ < 0.6) {
            const double ty = ay - f.wag * tx_ * 4;
            inside = std::max(inside, std::min(0.6 - tx_, (0.2 + 1.3 * tx_) - std::abs(ty)) * 0.8);
          }
          const float a = (float) std::clamp(inside * 0.5 * f.len / 1.0 + 0.5, 0.0, 1.0);  // ~1 px edge
          if (a <= 0.f) continue;
          if (on[xx] && f.z >= dd[xx]) continue;
          const float belly = ay > 0 ? 1.25f : 0.85f;  // lighter underside
          for (int c = 0; c < 3; ++c) o[xx][c] += a * (f.L[c] * belly - o[xx][c]);
          if (a > 0.5f && on[xx]) occ[xx] = 255;
        }
      });
    }
    lap(1);
    const uint64_t r = mix64(frame_seed + (uint64_t) stripe);  // one offset per stripe
    const int offx = (int) (r & 63), offy = (int) ((r >> 8) & 31) + 32 * (int) ((r >> 16) & 1);
    for (int y = ya; y < yb; ++y) {
      const int8_t *nrow = noisy ? bank0 + (y + offy) * bank_step + 3 * offx : nullptr;
      sensor_row(radiance0 + y * rad_step, nrow, lut, m.camera_gain, out0 + y * out_step, W, rgb, !m.reference);
    }
    lap(2);
  });
  clock.mark(RenderStageTimes::Sensor);
  if (split_times) {
    // The pass was counted as the sensor's: its steps go to their own stages.
    const double ms[3] = {step_ns[0] * 1e-6, step_ns[1] * 1e-6, step_ns[2] * 1e-6};
    stage_times_->ms[RenderStageTimes::Sensor] -= ms[0] + ms[1];
    stage_times_->ms[RenderStageTimes::Scatter] += ms[0];
    stage_times_->ms[RenderStageTimes::Particles] += ms[1];
  }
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
    // Not under the glove: the share of the marker's area it covers (24 x 24 samples on
    // the target plane, where the hand is).
    bool occluded = false;
    if (frac > 0 && p.hand) {
      int covered = 0;
      const cv::Point3f &a = obj_corners_[i][0], &c = obj_corners_[i][2];
      for (int v = 0; v < 24; ++v)
        for (int u = 0; u < 24; ++u)
          covered += m.in_hand(a.x + (u + 0.5f) / 24 * (c.x - a.x), a.y + (v + 0.5f) / 24 * (c.y - a.y), tip);
      if (covered) {
        occluded = true;
        frac *= 1.0 - covered / 576.0;
      }
    }
    // Not hidden by particles or fish: share of the quad's in-frame pixels left uncovered.
    if (frac > 0 && (!m.flakes.empty() || !m.fish.empty())) {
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
          const int hidden = cv::countNonZero(m.hidden);
          occluded |= hidden > 0;
          frac *= 1.0 - (double) hidden / total;
        }
      }
    }
    tm.visible_fraction = (float) frac;
    tm.occluded = occluded;
    truth.markers.push_back(tm);
  }
  clock.mark(RenderStageTimes::Truth);
}

}  // namespace scene
}  // namespace uwar
