// uwscenesrc and its renderer (lib/core/uwar/scene): truth corners against the pixels and
// against OpenCV's detector, the water model's trends, reproducibility, the element's
// formats, meta and truth file, and its errors on bad input.
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sys/stat.h>
#include <unistd.h>

#include <gst/app/gstappsink.h>
#include <gst/video/video.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/error.hpp"
#include "uwar/scene/scene.hpp"
#include "uwar/uwarmeta.h"

using uwar::scene::FrameTruth;
using uwar::scene::SceneParams;
using uwar::scene::SceneRenderer;

namespace {

// Clear water, no noise, no snow: the geometry alone.
SceneParams clear_params(const std::string &target = "sheet") {
  SceneParams p;
  p.target = target;
  uwar::scene::apply_target_preset(p);
  p.width = 1280;
  p.height = 720;
  p.hfov_deg = 70;
  p.turbidity = 0;
  p.noise = 0;
  p.particles = 0;
  p.caustics = 0;
  p.depth = 2;
  p.water_type = "I";
  return p;
}

// Writes a temporary file and returns its path.
std::string temp_file(const std::string &name, const std::string &text) {
  std::string path = std::string(g_get_tmp_dir()) + "/uwscene-" + std::to_string(getpid()) + "-" + name;
  std::ofstream(path) << text;
  return path;
}

double mean_in_poly(const cv::Mat &gray, const std::vector<cv::Point2f> &poly) {
  cv::Mat mask(gray.size(), CV_8U, cv::Scalar(0));
  std::vector<cv::Point> ip;
  for (auto &p : poly) ip.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::fillConvexPoly(mask, ip, cv::Scalar(255));
  return cv::mean(gray, mask)[0];
}

// Michelson contrast of a marker: its white cells against its black border, measured on
// the rendered grey image from the truth quad (inner 60 % vs the outer border ring).
double marker_contrast(const cv::Mat &bgr, const uwar::scene::TruthMarker &m) {
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  // Points of the marker at (u, v) in 0..1 of its side, bilinear in the quad (fine for small views).
  auto at = [&m](double u, double v) {
    cv::Point2f a = m.corners[0] + (m.corners[1] - m.corners[0]) * (float) u;
    cv::Point2f b = m.corners[3] + (m.corners[2] - m.corners[3]) * (float) u;
    return a + (b - a) * (float) v;
  };
  // Black border: cell 0 of 8 (6x6 markers): sample the band 0.02 .. 0.10 of the side.
  const double lo = 0.03, hi = 0.09;
  double black = mean_in_poly(gray, {at(lo, lo), at(1 - lo, lo), at(1 - lo, hi), at(lo, hi)});
  // The quiet zone just outside the marker: white paper.
  double white = mean_in_poly(gray, {at(0.1, -0.12), at(0.9, -0.12), at(0.9, -0.04), at(0.1, -0.04)});
  return (white - black) / (white + black + 1e-9);
}

}  // namespace

// The truth corners are where the rendered marker's edges are: a frontal single marker,
// each edge found on the pixels at its 50 % crossing between the black border and the
// white quiet zone, sub-pixel, must pass through the truth corners.
TEST(SceneGeometry, TruthCornersAreOnTheRenderedEdges) {
  SceneParams p = clear_params("single");
  p.path = uwar::scene::Path::File;
  int n_checked = 0;
  // Frontal, at three distances and two lateral offsets (corners land anywhere in a pixel).
  const double poses[][3] = {{0, 0, -0.5}, {0.013, -0.007, -0.8}, {-0.021, 0.017, -1.3}};
  for (const auto &pose : poses) {
    char csv[256];
    std::snprintf(csv, sizeof csv, "0, %f, %f, %f, 0, 0, 0\n10, %f, %f, %f, 0, 0, 0\n", pose[0],
                  pose[1], pose[2], pose[0], pose[1], pose[2]);
    p.trajectory_location = temp_file("frontal.csv", csv);
    SceneRenderer r(p);
    cv::Mat img, gray;
    FrameTruth truth;
    r.render(0, img, truth);
    cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
    ASSERT_EQ(truth.markers.size(), 1u);
    const auto &c = truth.markers[0].corners;
    const float x_left = c[0].x, x_right = c[1].x, y_top = c[0].y;
    ASSERT_NEAR(c[0].y, c[1].y, 1e-3);  // frontal: axis aligned
    ASSERT_NEAR(c[0].x, c[3].x, 1e-3);
    const double side = x_right - x_left;
    // Each edge by the area method: across a step from paper to ink the normalised
    // grey levels sum to the distance from the window start to the edge, whatever the
    // (symmetric) blur or resampling; pixel x covers [x - 0.5, x + 0.5].
    double worst = 0;
    const double paper = gray.at<uint8_t>((int) std::lround(y_top - 0.1 * side), (int) std::lround(x_left + 0.5 * side));
    const double ink = gray.at<uint8_t>((int) std::lround(y_top + 0.06 * side), (int) std::lround(x_left + 0.5 * side));
    ASSERT_GT(paper - ink, 150);
    auto level = [&](int y, int x) { return (gray.at<uint8_t>(y, x) - ink) / (paper - ink); };
    const int reach = std::max(4, (int) std::lround(0.05 * side));
    for (double f : {0.3, 0.5, 0.7}) {
      const int y = (int) std::lround(y_top + f * side), x = (int) std::lround(x_left + f * side);
      double left = 0, right = 0, top = 0;
      const int l0 = (int) std::lround(x_left) - reach, r0 = (int) std::lround(x_right) - reach,
                t0 = (int) std::lround(y_top) - reach;
      for (int k = 0; k <= 2 * reach; ++k) {
        left += level(y, l0 + k);        // paper then ink: sum = edge - (l0 - 0.5)
        right += 1 - level(y, r0 + k);   // ink then paper
        top += level(t0 + k, x);
      }
      worst = std::max({worst, std::abs(l0 - 0.5 + left - x_left), std::abs(r0 - 0.5 + right - x_right),
                        std::abs(t0 - 0.5 + top - y_top)});
    }
    EXPECT_LT(worst, 0.1) << "edge off the truth by " << worst << " px at distance " << pose[2];
    ++n_checked;
    std::remove(p.trajectory_location.c_str());
  }
  EXPECT_EQ(n_checked, 3);
}

// OpenCV's ArUco detector (uwar::ArucoDetector) finds every fully visible marker larger
// than 30 px over many poses of every path. With default parameters OpenCV 4.6 returns the
// integer pixel corners of the threshold contour (no refinement): they lie up to a pixel
// inside the true outline, so the 0.5 px check uses CORNER_REFINE_SUBPIX.
struct ArucoStats {
  int expected = 0, found = 0, n = 0;
  double worst = 0, sum = 0;
};

static void run_aruco_over_paths(const cv::aruco::DetectorParameters &params,
                                 const std::vector<std::string> &targets, double min_side,
                                 ArucoStats &st, int &poses) {
  poses = 0;
  for (auto path : {uwar::scene::Path::Approach, uwar::scene::Path::Orbit, uwar::scene::Path::Handheld}) {
    for (const std::string &target_name : targets) {
      const char *target = target_name.c_str();
      SceneParams p = clear_params(target);
      p.path = path;
      p.path_seconds = 10;
      // From markers of ~30 px to ~200 px.
      p.far_distance = p.marker_size * 900 / 30;
      p.near_distance = p.marker_size * 900 / 200;
      if (path == uwar::scene::Path::Orbit) p.k1 = -0.1, p.k2 = 0.01;  // with lens distortion
      SceneRenderer r(p);
      uwar::detect::ArucoDetector det(uwar::detect::aruco_dictionary(p.dictionary), params);
      cv::Mat img, gray;
      FrameTruth truth;
      uwar::Markers ms;
      for (int i = 0; i < 300; i += 60) {
        r.render(i, img, truth);
        cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
        det.detect(gray, ms);
        ++poses;
        for (const auto &tm : truth.markers) {
          const double side = cv::norm(tm.corners[1] - tm.corners[0]);
          if (tm.visible_fraction < 1.f || side < min_side) continue;
          // Fully inside with a 5 px border (OpenCV's minDistanceToBorder is 3).
          bool inside = true;
          for (auto &c : tm.corners) inside &= c.x > 5 && c.y > 5 && c.x < p.width - 6 && c.y < p.height - 6;
          if (!inside) continue;
          ++st.expected;
          const uwar::Marker *hit = nullptr;
          for (const auto &m : ms)
            if (m.id == tm.id) hit = &m;
          if (!hit) {
            ADD_FAILURE() << uwar::scene::path_name(path) << " " << target << " frame " << i
                          << ": marker " << tm.id << " (" << side << " px) not found";
            continue;
          }
          ++st.found;
          for (int k = 0; k < 4; ++k) {
            const double e = std::max(std::abs(hit->corners[k].x - tm.corners[k].x),
                                      std::abs(hit->corners[k].y - tm.corners[k].y));
            st.worst = std::max(st.worst, e);
            if (e > 0.5 && getenv("UW_DEBUG"))
              std::printf("%s %s frame %d id %d side %.0f corner %d: det (%.2f,%.2f) truth (%.2f,%.2f)\n",
                          uwar::scene::path_name(path), target, i, tm.id, side, k, hit->corners[k].x,
                          hit->corners[k].y, tm.corners[k].x, tm.corners[k].y);
            st.sum += cv::norm(hit->corners[k] - tm.corners[k]);
            ++st.n;
          }
        }
      }
    }
  }
}

TEST(SceneGeometry, ArucoDefaultFindsEveryVisibleMarker) {
  ArucoStats st;
  int poses = 0;
  run_aruco_over_paths(cv::aruco::DetectorParameters(), {"sheet", "baiae", "single"}, 30, st, poses);
  std::printf("aruco defaults on clear renders: %d poses, %d/%d markers found, corner error mean "
              "%.3f px, worst coordinate %.3f px\n", poses, st.found, st.expected,
              st.sum / std::max(st.n, 1), st.worst);
  EXPECT_GE(poses, 10);
  EXPECT_GE(st.expected, 100);
  EXPECT_EQ(st.found, st.expected);
  // Integer contour corners: half a pixel of rounding plus up to a pixel inwards.
  EXPECT_LE(st.worst, 1.6);
  EXPECT_LE(st.sum / std::max(st.n, 1), 0.8);
}

TEST(SceneGeometry, ArucoSubpixelCornersMatchTheTruth) {
  cv::aruco::DetectorParameters params;
  params.cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  ArucoStats st;
  int poses = 0;
  // Not the A4 sheet: its 1 cm gaps are a few pixels wide, and cornerSubPix settles on the
  // saddle between two neighbouring markers (2 px off) instead of either corner.
  // Nor markers under 60 px: there the 7x7 refinement window reaches the data cells.
  run_aruco_over_paths(params, {"baiae", "single"}, 60, st, poses);
  EXPECT_GE(poses, 10);
  EXPECT_GE(st.expected, 40);
  std::printf("aruco sub-pixel on clear renders: %d poses, %d/%d markers found, corner error mean "
              "%.3f px, worst coordinate %.3f px\n", poses, st.found, st.expected,
              st.sum / std::max(st.n, 1), st.worst);
  EXPECT_EQ(st.found, st.expected);
  EXPECT_LE(st.worst, 0.5);
}

// AprilTags are rendered as libapriltag's reference bitmaps (../shared/data/markers/tagimgs,
// one pixel per cell with a one-cell white ring): a frontal render, sampled at every cell
// centre inside the truth quad, must give the bitmap's cells; libapriltag must find the tag
// with its id and corners within 0.5 px of the truth.
TEST(SceneGeometry, AprilTagsAreTheReferenceBitmaps) {
  UW_REQUIRE_DATA();
  int checked = 0;
  for (auto fam : {std::pair<const char *, const char *>{"tag16_05", "tag16h5"}, {"tag25_09", "tag25h9"},
                   {"tag36_11", "tag36h11"}}) {
    for (int id : {0, 1, 7, 9}) {  // the data has ids 0..9
      char file[64];
      std::snprintf(file, sizeof file, "markers/tagimgs/%s_%05d.png", fam.first, id);
      cv::Mat bmp = cv::imread(uwtest::data_path(file), cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(bmp.empty()) << file;
      SceneParams p = clear_params("single");
      p.dictionary = fam.second;
      p.first_id = id;
      p.path = uwar::scene::Path::File;
      p.trajectory_location = temp_file("tagfrontal.csv", "0, 0.004, -0.003, -0.6, 0, 0, 0\n");
      SceneRenderer r(p);
      cv::Mat img, gray;
      FrameTruth truth;
      r.render(0, img, truth);
      std::remove(p.trajectory_location.c_str());
      cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
      ASSERT_EQ(truth.markers.size(), 1u);
      const auto &tm = truth.markers[0];
      EXPECT_EQ(tm.id, id);
      EXPECT_EQ(tm.family, fam.second);
      // The truth quad is the black border's outside: bmp.cols - 2 cells across.
      const int cells = bmp.cols - 2;
      const cv::Point2f o = tm.corners[0], ux = (tm.corners[1] - o) / cells, uy = (tm.corners[3] - o) / cells;
      ASSERT_GT(cv::norm(ux), 8.0);  // cells of 8+ px: the centre sample is clear of the edges
      int wrong = 0;
      for (int cy = 0; cy < cells; ++cy)
        for (int cx = 0; cx < cells; ++cx) {
          const cv::Point2f c = o + ux * (cx + 0.5f) + uy * (cy + 0.5f);
          const bool white = gray.at<uint8_t>((int) std::lround(c.y), (int) std::lround(c.x)) > 128;
          wrong += white != (bmp.at<uint8_t>(cy + 1, cx + 1) > 128);
        }
      EXPECT_EQ(wrong, 0) << file << ": " << wrong << " of " << cells * cells << " cells differ";
      uwar::detect::AprilTagParams ap;
      ap.quad_decimate = 1;
      uwar::detect::AprilTagDetector det(uwar::detect::AprilTagFamily::native(fam.second), ap);
      uwar::Markers ms;
      det.detect(gray, ms);
      ASSERT_EQ(ms.size(), 1u) << file;
      EXPECT_EQ(ms[0].id, id) << file;
      for (int k = 0; k < 4; ++k)
        EXPECT_LE(cv::norm(ms[0].corners[k] - tm.corners[k]), 0.5) << file << " corner " << k;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 12);
}

// Contrast of a marker falls with turbidity (same pose) and with distance (same water).
TEST(SceneWater, ContrastFallsWithTurbidityAndDistance) {
  SceneParams p = clear_params("single");
  p.water_type = "3C";
  p.depth = 6;
  p.path = uwar::scene::Path::File;
  cv::Mat img;
  FrameTruth truth;
  auto contrast_at = [&](double turbidity, double distance) {
    p.turbidity = turbidity;
    char csv[128];
    std::snprintf(csv, sizeof csv, "0, 0, 0, %f, 0, 0, 0\n", -distance);
    p.trajectory_location = temp_file("dist.csv", csv);
    SceneRenderer r(p);
    r.render(0, img, truth);
    std::remove(p.trajectory_location.c_str());
    EXPECT_EQ(truth.markers.size(), 1u);
    return marker_contrast(img, truth.markers.at(0));
  };
  double prev = 2;
  for (double tb : {0.0, 0.5, 1.0, 2.0, 4.0}) {
    double c = contrast_at(tb, 1.5);
    std::printf("turbidity %.1f at 1.5 m: contrast %.3f\n", tb, c);
    EXPECT_LT(c, prev) << "turbidity " << tb;
    prev = c;
  }
  prev = 2;
  for (double d : {0.5, 1.0, 2.0, 3.0, 4.5}) {
    double c = contrast_at(1.0, d);
    std::printf("distance %.1f m in 3C: contrast %.3f\n", d, c);
    EXPECT_LT(c, prev) << "distance " << d;
    prev = c;
  }
  EXPECT_GT(contrast_at(0.0, 1.5), 0.8);  // clear water: ink on paper
}

// Sunlight loses red first: the paper turns blue-green with depth.
TEST(SceneWater, ColourShiftsTowardsBlueGreenWithDepth) {
  SceneParams p = clear_params("single");
  p.water_type = "1C";
  p.turbidity = 1;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("depth.csv", "0, 0, 0, -0.6, 0, 0, 0\n");
  double prev = 1e9;
  for (double depth : {0.0, 3.0, 8.0, 15.0, 25.0}) {
    p.depth = depth;
    SceneRenderer r(p);
    cv::Mat img;
    FrameTruth truth;
    r.render(0, img, truth);
    // The paper around the marker.
    const auto &c = truth.markers.at(0).corners;
    cv::Rect paper((int) c[0].x - 40, (int) c[0].y - 30, 30, 20);
    cv::Scalar mean = cv::mean(img(paper));  // B, G, R
    const double red_share = mean[2] / (mean[0] + mean[1] + 1e-9);
    std::printf("depth %4.1f m: paper B %.0f G %.0f R %.0f, R/(B+G) %.3f\n", depth, mean[0], mean[1],
                mean[2], red_share);
    EXPECT_LT(red_share, prev) << "depth " << depth;
    prev = red_share;
  }
  EXPECT_LT(prev, 0.3);
  std::remove(p.trajectory_location.c_str());
}

// The camera's white balance works on its linear signal before the 8-bit video: the red
// channel, which the water leaves a few grey levels on the board, gets about its gain times as
// many levels (not the same levels spread apart, as a white balance of the 8-bit video would
// give), green (gain 1) stays the same bytes, and white-balance 0 is the sensor's raw cast.
TEST(SceneCamera, WhiteBalanceBeforeTheEightBitVideoGivesTheWeakChannelsMoreLevels) {
  SceneParams p;
  uwar::scene::apply_environment("env2", p);
  p.width = 640;
  p.height = 360;
  p.particles = 0;
  p.fish = 0;
  p.noise = 0;
  const std::array<double, 3> none = uwar::scene::camera_white_balance_gains(p);
  EXPECT_EQ(none, (std::array<double, 3>{1, 1, 1}));
  SceneParams q = p;
  q.white_balance = 1;
  const std::array<double, 3> k = uwar::scene::camera_white_balance_gains(q);
  // 5C water at 5.5 m: the veiling light is green; blue and red are raised (gains <= 4).
  EXPECT_DOUBLE_EQ(k[1], 1.0);
  EXPECT_GT(k[0], 2.0);
  EXPECT_GT(k[2], 3.0);
  EXPECT_LE(k[2], uwar::scene::kMaxCameraWbGain);
  q.white_balance = 0.5;
  const std::array<double, 3> half = uwar::scene::camera_white_balance_gains(q);
  EXPECT_NEAR(half[2], std::sqrt(k[2]), 1e-12);
  q.white_balance = 1;
  SceneRenderer raw(p), balanced(q);
  const uint64_t frame = (uint64_t) (0.9 * p.path_seconds * p.fps);  // the board near, in view
  cv::Mat a, b;
  FrameTruth ta, tb;
  raw.render(frame, a, ta);
  balanced.render(frame, b, tb);
  ASSERT_FALSE(ta.markers.empty());
  std::vector<cv::Point> board;
  for (const auto &m : ta.markers)
    for (const auto &c : m.corners) board.emplace_back(cv::Point(cvRound(c.x), cvRound(c.y)));
  const cv::Rect box = cv::boundingRect(board) & cv::Rect(0, 0, a.cols, a.rows);
  ASSERT_GT(box.area(), 1000);
  auto levels = [&box](const cv::Mat &img, int c) {
    std::vector<cv::Mat> ch;
    cv::split(img(box), ch);
    bool seen[256] = {};
    int n = 0;
    for (int y = 0; y < ch[c].rows; ++y)
      for (int x = 0; x < ch[c].cols; ++x)
        if (!seen[ch[c].at<uint8_t>(y, x)]) { seen[ch[c].at<uint8_t>(y, x)] = true; ++n; }
    return n;
  };
  std::vector<cv::Mat> ca, cb;
  cv::split(a, ca);
  cv::split(b, cb);
  EXPECT_EQ(cv::norm(ca[1], cb[1], cv::NORM_INF), 0.0) << "green has gain 1";
  const double red_ratio = cv::mean(b(box))[2] / cv::mean(a(box))[2];
  EXPECT_NEAR(red_ratio, k[2], 0.05 * k[2]);
  std::printf("board's red levels %d -> %d, blue %d -> %d (gains R %.2f, B %.2f)\n", levels(a, 2), levels(b, 2),
              levels(a, 0), levels(b, 0), k[2], k[0]);
  EXPECT_GE(levels(b, 2), 0.8 * k[2] * levels(a, 2));
  EXPECT_GE(levels(b, 0), 0.8 * k[0] * levels(a, 0));
  // The truth does not depend on the colours.
  ASSERT_EQ(ta.markers.size(), tb.markers.size());
  for (size_t i = 0; i < ta.markers.size(); ++i) EXPECT_EQ(ta.markers[i].corners, tb.markers[i].corners);
}

// Same seed: identical frames; another seed: different noise and particles.
TEST(SceneNoise, SeedMakesFramesReproducible) {
  SceneParams p;
  uwar::scene::apply_environment("env1", p);
  p.width = 640;
  p.height = 360;
  p.seed = 7;
  SceneRenderer a(p), b(p);
  cv::Mat fa, fb, fc;
  FrameTruth ta, tb, tc;
  a.render(5, fa, ta);
  b.render(5, fb, tb);
  EXPECT_EQ(cv::norm(fa, fb, cv::NORM_INF), 0.0);
  // Out of order and repeated: still the same frame.
  a.render(9, fc, tc);
  a.render(5, fc, tc);
  EXPECT_EQ(cv::norm(fa, fc, cv::NORM_INF), 0.0);
  // Rendered in parallel stripes: the same frame on one thread as on several.
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  a.render(5, fc, tc);
  cv::setNumThreads(threads);
  EXPECT_EQ(cv::norm(fa, fc, cv::NORM_INF), 0.0);
  p.seed = 8;
  SceneRenderer c(p);
  c.render(5, fc, tc);
  cv::Mat diff;
  cv::absdiff(fa, fc, diff);
  const double changed = (double) cv::countNonZero(diff.reshape(1)) / diff.total() / 3;
  EXPECT_GT(changed, 0.3) << "another seed must change the noise nearly everywhere";
  // Particles differ too: with the noise off, the only difference is the snow.
  p.noise = 0;
  p.seed = 7;
  SceneRenderer d(p);
  p.seed = 8;
  SceneRenderer e(p);
  d.render(5, fa, ta);
  e.render(5, fb, tb);
  cv::absdiff(fa, fb, diff);
  cv::Mat gray_diff;
  cv::cvtColor(diff, gray_diff, cv::COLOR_BGR2GRAY);
  EXPECT_GT(cv::countNonZero(gray_diff > 20), 50) << "particles must move with the seed";
  // Geometry does not depend on the noise seed for approach paths' truth layout.
  ASSERT_EQ(ta.markers.size(), tb.markers.size());
}

// The noise setting scales the sensor noise: against the same frame without noise, the
// difference's spread halves at noise=0.5 (the environments' value, the cameras' processed
// video), and noise=0 gives the noiseless frame.
TEST(SceneNoise, NoiseSettingScalesTheNoiseInTheFrame) {
  SceneParams p;
  uwar::scene::apply_environment("env2", p);
  p.width = 640;
  p.height = 360;
  p.particles = 0;
  p.fish = 0;
  p.grain = 0;
  auto spread = [&p](double noise) {
    SceneParams q = p;
    SceneParams z = p;
    q.noise = noise;
    z.noise = 0;
    SceneRenderer a(q), b(z);
    cv::Mat fa, fb, d;
    FrameTruth t;
    a.render(40, fa, t);
    b.render(40, fb, t);
    fa.convertTo(fa, CV_32F);
    fb.convertTo(fb, CV_32F);
    cv::Scalar mean, sd;
    cv::subtract(fa, fb, d);
    cv::meanStdDev(d.reshape(1), mean, sd);
    return sd[0];
  };
  EXPECT_DOUBLE_EQ(p.noise, 0.5) << "env2's camera";
  const double full = spread(1.0), half = spread(0.5), none = spread(0.0);
  EXPECT_EQ(none, 0.0);
  EXPECT_GT(full, 1.0) << "noise=1 must show in 8 bits";
  EXPECT_NEAR(half / full, 0.5, 0.08) << "noise=1 " << full << " DN, noise=0.5 " << half << " DN";
}

// The sites' settings from the calibration (docs/uwscenesrc.md): the cameras' noise, env3's
// sheet of six markers, where each path starts and ends (marker widths in pixels), env1's
// and env2's turbidity; custom keeps the plain defaults.
TEST(SceneSites, EnvironmentsSetTheCalibratedCameraTargetAndDistances) {
  auto site = [](const char *env) {
    SceneParams p;
    uwar::scene::apply_environment(env, p);
    return p;
  };
  auto width_px = [](const SceneParams &p, double d) {
    const double f = p.width / (2.0 * std::tan(p.hfov_deg * CV_PI / 360.0));
    return p.marker_size * f / d;
  };
  for (const char *env : {"env1", "env2", "env3", "env4"}) EXPECT_DOUBLE_EQ(site(env).noise, 0.5) << env;
  EXPECT_DOUBLE_EQ(site("custom").noise, 1.0);
  const SceneParams e1 = site("env1"), e2 = site("env2"), e3 = site("env3"), e4 = site("env4");
  EXPECT_NEAR(width_px(e1, e1.far_distance), 40, 1e-6);   // the approach starts where thresholds fail
  EXPECT_NEAR(width_px(e2, e2.far_distance), 60, 1e-6);   // the board from ~6 m
  EXPECT_NEAR(width_px(e2, e2.near_distance), 0.2 * e2.height, 1e-6);
  EXPECT_EQ(e3.target, "sheet");
  EXPECT_EQ(e3.columns * e3.rows, 6);
  // env4's hand holds the sheet at twice the near distance: markers ~54 px wide.
  EXPECT_NEAR(width_px(e4, 2 * e4.near_distance), 0.05 * e4.height, 1e-6);
  EXPECT_DOUBLE_EQ(e1.turbidity, 1.4);
  EXPECT_DOUBLE_EQ(e2.turbidity, 0.62);
  // A changed site changes the frames: env1's turbidity lowers the far markers' contrast.
  auto far_contrast = [](double turbidity) {
    SceneParams p;
    uwar::scene::apply_environment("env1", p);
    p.width = 960;
    p.height = 540;
    p.noise = 0;
    p.particles = 0;
    p.fish = 0;
    p.hand = false;
    p.k1 = p.k2 = 0;
    p.turbidity = turbidity;
    SceneRenderer r(p);
    cv::Mat img;
    FrameTruth t;
    r.render(0, img, t);
    double c = 0;
    for (const auto &m : t.markers) c += marker_contrast(img, m) / t.markers.size();
    return c;
  };
  EXPECT_LT(far_contrast(1.4), 0.85 * far_contrast(1.0));
}

// Marine snow in front of a marker lowers its visible fraction.
TEST(SceneNoise, ParticlesReduceVisibleFraction) {
  SceneParams p = clear_params("baiae");
  p.particles = 15;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("snow.csv", "0, 0, 0, -2.5, 0, 0, 0\n");
  SceneRenderer r(p);
  cv::Mat img;
  FrameTruth truth;
  int reduced = 0;
  for (int i = 0; i < 5; ++i) {
    r.render(i * 10, img, truth);
    ASSERT_EQ(truth.markers.size(), 9u);
    for (const auto &m : truth.markers) {
      EXPECT_GT(m.visible_fraction, 0.5f);
      if (m.visible_fraction < 0.999f) ++reduced;
    }
  }
  EXPECT_GT(reduced, 3);
  std::remove(p.trajectory_location.c_str());
}

TEST(SceneErrors, BadInputNamesTheProblem) {
  SceneParams p = clear_params();
  auto message = [](const SceneParams &q) -> std::string {
    try {
      SceneRenderer r(q);
    } catch (const uwar::Error &e) {
      return e.what();
    }
    return "";
  };
  SceneParams q = p;
  q.backdrop_location = "/nonexistent/floor.jpg";
  EXPECT_NE(message(q).find("/nonexistent/floor.jpg"), std::string::npos) << message(q);
  q = p;
  q.dictionary = "DICT_9X9_1";
  EXPECT_NE(message(q).find("DICT_9X9_1"), std::string::npos);
  q = p;
  q.first_id = 48;
  EXPECT_NE(message(q).find("first-id"), std::string::npos);
  q = p;
  q.path = uwar::scene::Path::File;
  q.trajectory_location = temp_file("bad.csv", "# t x y z rx ry rz\n0, 0, 0, -1, 0, 0, 0\n1, 0, 0, -1, 0, zero, 0\n");
  EXPECT_NE(message(q).find("line 3"), std::string::npos) << message(q);
  EXPECT_NE(message(q).find(q.trajectory_location), std::string::npos);
  std::remove(q.trajectory_location.c_str());
  q.target = "boat";
  EXPECT_THROW(uwar::scene::apply_target_preset(q), uwar::Error);
  EXPECT_THROW(uwar::scene::apply_environment("env9", q), uwar::Error);
}

// The element: every output format negotiates, each buffer has the truth meta with camera,
// timestamps follow the rate; bad input fails before PLAYING with a clear message.
TEST(SceneSrc, FormatsTimestampsAndTruthMeta) {
  for (const char *fmt : {"RGB", "BGRx", "I420", "NV12"}) {
    uwtest::RunResult r = uwtest::run_launch(
        std::string("uwscenesrc environment=env4 num-buffers=3 ! video/x-raw,format=") + fmt +
        ",width=640,height=360,framerate=25/1 ! appsink name=sink");
    ASSERT_EQ(r.error, "") << fmt;
    ASSERT_EQ(r.buffers.size(), 3u) << fmt;
    for (size_t i = 0; i < r.buffers.size(); ++i) {
      GstBuffer *b = r.buffers[i];
      EXPECT_EQ(GST_BUFFER_PTS(b), i * GST_SECOND / 25);
      EXPECT_EQ(GST_BUFFER_DURATION(b), GST_SECOND / 25);
      UwMarkerMeta *m = uw_buffer_get_truth_meta(b);
      ASSERT_NE(m, nullptr);
      EXPECT_STREQ(uw_marker_meta_detector(m), "uwscenesrc");
      EXPECT_TRUE(m->has_camera);
      EXPECT_EQ(m->frame, i);
      EXPECT_EQ(uw_marker_meta_n_markers(m), 6u);  // env4: the A4 sheet, in view
    }
  }
}

// Live: frames are stamped on the pipeline's running time, one frame apart (or whole
// frames apart when some were lost), the source answers the latency query with one
// frame, and stopping it while it waits for the clock does not hang.
TEST(SceneSrc, LiveFramesFollowTheClock) {
  GError *err = nullptr;
  GstElement *p = gst_parse_launch("uwscenesrc name=src environment=env4 is-live=true num-buffers=8 ! "
                                   "video/x-raw,width=320,height=180,framerate=30/1 ! appsink name=sink sync=false",
                                   &err);
  ASSERT_EQ(err, nullptr);
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  ASSERT_NE(gst_element_set_state(p, GST_STATE_PLAYING), GST_STATE_CHANGE_FAILURE);
  const GstClockTime d = GST_SECOND / 30;
  GstClockTime last = GST_CLOCK_TIME_NONE;
  int frames = 0;
  for (GstSample *s; (s = gst_app_sink_try_pull_sample(GST_APP_SINK(sink), 10 * GST_SECOND)); ++frames) {
    GstBuffer *b = gst_sample_get_buffer(s);
    if (GST_CLOCK_TIME_IS_VALID(last)) {
      const GstClockTime step = GST_BUFFER_PTS(b) - last;
      EXPECT_GE(step, d - 1);
      EXPECT_LE(std::abs((double) step / d - std::round((double) step / d)), 1e-6) << "step " << step;
    }
    last = GST_BUFFER_PTS(b);
    gst_sample_unref(s);
    if (frames == 2) {  // while it runs
      GstQuery *q = gst_query_new_latency();
      GstElement *src = gst_bin_get_by_name(GST_BIN(p), "src");
      ASSERT_TRUE(gst_element_query(src, q));
      gst_object_unref(src);
      gboolean live = FALSE;
      GstClockTime lo = 0, hi = 0;
      gst_query_parse_latency(q, &live, &lo, &hi);
      EXPECT_TRUE(live);
      EXPECT_GE(lo, d - 1);
      gst_query_unref(q);
    }
  }
  EXPECT_EQ(frames, 8);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(sink);
  gst_object_unref(p);
  // Stopped while waiting for a frame's exposure to end (1 fps): returns at once.
  p = gst_parse_launch("uwscenesrc environment=env4 is-live=true ! video/x-raw,width=160,height=90,framerate=1/1 ! "
                       "fakesink sync=false", nullptr);
  gst_element_set_state(p, GST_STATE_PLAYING);
  g_usleep(300 * 1000);
  const gint64 t0 = g_get_monotonic_time();
  gst_element_set_state(p, GST_STATE_NULL);
  EXPECT_LT(g_get_monotonic_time() - t0, 500 * 1000) << "stopping waited for the clock";
  gst_object_unref(p);
}

// Live, each frame and its truth are the ones the source renders when not live, in every
// format (a camera stand-in shows what the files show); a frame lost behind the clock is
// skipped, never delivered in place of another.
TEST(SceneSrc, LiveFramesAreTheFramesAndTruthRenderedWhenNotLive) {
  for (const char *fmt : {"RGB", "BGR", "BGRx", "I420", "NV12"}) {
    const std::string caps = std::string(" ! video/x-raw,format=") + fmt + ",width=320,height=180,framerate=30/1";
    uwtest::RunResult still = uwtest::run_launch("uwscenesrc environment=env1 num-buffers=40" + caps +
                                                 " ! appsink name=sink sync=false");
    uwtest::RunResult live = uwtest::run_launch("uwscenesrc environment=env1 is-live=true num-buffers=12" + caps +
                                                " ! identity sleep-time=5000 ! appsink name=sink sync=false");
    ASSERT_EQ(still.error, "") << fmt;
    ASSERT_EQ(live.error, "") << fmt;
    ASSERT_EQ(still.buffers.size(), 40u) << fmt;
    ASSERT_EQ(live.buffers.size(), 12u) << fmt;
    guint64 last = 0;
    for (size_t i = 0; i < live.buffers.size(); ++i) {
      GstBuffer *b = live.buffers[i];
      const guint64 k = GST_BUFFER_OFFSET(b);
      if (i > 0) {
        EXPECT_GT(k, last) << fmt;
      }
      last = k;
      ASSERT_LT(k, still.buffers.size()) << fmt << ": frame " << k << " behind the clock by too much";
      GstBuffer *ref = still.buffers[k];
      GstMapInfo a, r;
      ASSERT_TRUE(gst_buffer_map(b, &a, GST_MAP_READ));
      ASSERT_TRUE(gst_buffer_map(ref, &r, GST_MAP_READ));
      ASSERT_EQ(a.size, r.size) << fmt;
      EXPECT_EQ(memcmp(a.data, r.data, a.size), 0) << fmt << ": live frame " << k << " differs";
      gst_buffer_unmap(b, &a);
      gst_buffer_unmap(ref, &r);
      UwMarkerMeta *mt = uw_buffer_get_truth_meta(b), *mr = uw_buffer_get_truth_meta(ref);
      ASSERT_NE(mt, nullptr);
      ASSERT_NE(mr, nullptr);
      EXPECT_EQ(mt->frame, k) << fmt;
      ASSERT_EQ(uw_marker_meta_n_markers(mt), uw_marker_meta_n_markers(mr)) << fmt;
      for (guint j = 0; j < uw_marker_meta_n_markers(mt); ++j) {
        const UwMarker *x = uw_marker_meta_get_marker(mt, j), *y = uw_marker_meta_get_marker(mr, j);
        EXPECT_EQ(x->id, y->id);
        for (int c = 0; c < 8; ++c) EXPECT_EQ(x->corners[c], y->corners[c]) << fmt << " frame " << k;
      }
    }
  }
}

TEST(SceneSrc, BadInputFailsBeforePlaying) {
  auto err = [](const std::string &props) {
    uwtest::RunResult r = uwtest::run_launch("uwscenesrc num-buffers=2 " + props + " ! appsink name=sink");
    EXPECT_TRUE(r.buffers.empty()) << props;
    return r.error;
  };
  EXPECT_NE(err("backdrop-location=/nonexistent/sea.jpg").find("/nonexistent/sea.jpg"), std::string::npos);
  EXPECT_NE(err("environment=env7").find("env7"), std::string::npos);
  EXPECT_NE(err("target=boat").find("boat"), std::string::npos);
  const std::string bad = temp_file("bad-traj.csv", "0, 0, 0, -1, 0, 0, 0\n1, 0, 0\n");
  const std::string e = err("path=file trajectory-location=" + bad);
  EXPECT_NE(e.find(bad), std::string::npos) << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
  std::remove(bad.c_str());
}

// ---------------------------------------------------------------- bounds and files

TEST(SceneTexture, AHugeSheetAtASmallFrameStaysWithinItsTextureBound) {
  // Before: gap=5 columns=20 rows=2 at 160x90 (inside the documented ranges) built an 8.7 GB
  // texture for 93 s before the first frame.
  SceneParams p = clear_params();
  p.columns = 20;
  p.rows = 2;
  p.gap = 5;
  p.width = 160;
  p.height = 90;
  SceneRenderer r(p);
  EXPECT_LE(r.texture_bytes(), (size_t) (uwar::scene::kMaxTextureTexels * 4 / 3 + 1));
  EXPECT_GE(r.texels_per_cell(), 1);
  cv::Mat out;
  FrameTruth t;
  r.render(0, out, t);
  EXPECT_EQ(out.size(), cv::Size(160, 90));
  // Through the element: two frames, no error.
  uwtest::RunResult e = uwtest::run_launch(
      "uwscenesrc num-buffers=2 gap=5 columns=20 rows=2 ! video/x-raw,width=160,height=90 ! appsink name=sink");
  EXPECT_EQ(e.error, "");
  EXPECT_EQ(e.buffers.size(), 2u);
}

TEST(SceneTexture, TexelsPerCellFollowWhatTheFrameShowsUpToThirtyTwo) {
  // Close up at 1280x720 a cell spans many pixels: the full 32 texels per cell. The same
  // scene at 64x36 shows cells 20 times smaller: fewer texels, same pictures (render()
  // never samples the finer levels there; docs/uwscenesrc.md).
  SceneParams p = clear_params();
  SceneRenderer big(p);
  EXPECT_EQ(big.texels_per_cell(), 32);
  p.width = 64;
  p.height = 36;
  SceneRenderer small(p);
  EXPECT_LT(small.texels_per_cell(), 32);
  EXPECT_LT(small.texture_bytes(), big.texture_bytes());
}

TEST(SceneSrc, TruthOnAFullDiskIsAnErrorNotLost) {
  // Before: truth-location=/dev/full exited 0 with no truth written.
  uwtest::RunResult r = uwtest::run_launch("uwscenesrc num-buffers=2 truth-location=/dev/full ! "
                                           "video/x-raw,width=64,height=36 ! appsink name=sink");
  EXPECT_NE(r.error.find("No space left on device"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("truth-location '/dev/full'"), std::string::npos) << r.error;
}

TEST(SceneSrc, TruthThroughASymlinkWritesItsTarget) {
  const std::string target = temp_file("truth-target.jsonl", "");
  const std::string link = target + ".link";
  ASSERT_EQ(symlink(target.c_str(), link.c_str()), 0);
  uwtest::RunResult r = uwtest::run_launch("uwscenesrc num-buffers=3 truth-location=" + link +
                                           " ! video/x-raw,width=64,height=36 ! appsink name=sink");
  EXPECT_EQ(r.error, "");
  struct stat st;
  ASSERT_EQ(lstat(link.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode));
  std::ifstream in(target);
  int lines = 0;
  for (std::string l; std::getline(in, l);) ++lines;
  EXPECT_EQ(lines, 3);
  std::remove(link.c_str());
  std::remove(target.c_str());
}

TEST(SceneSrc, SettingsFilesOnDevicesAndFifosFailAtStart) {
  const std::string fifo = std::string(g_get_tmp_dir()) + "/uwscene-" + std::to_string(getpid()) + ".fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string &p : {std::string("/dev/zero"), fifo}) {
    for (const char *prop : {"path=file trajectory-location=", "backdrop-location="}) {
      uwtest::RunResult r = uwtest::run_launch("uwscenesrc num-buffers=1 " + std::string(prop) + p + " ! appsink name=sink");
      EXPECT_NE(r.error.find("not a regular file"), std::string::npos) << prop << p << ": " << r.error;
    }
  }
  std::remove(fifo.c_str());
}

namespace {

// A frontal view of the target from (x, y, z), holding still (or moving to x1 in 1 s).
std::string frontal_csv(double x, double y, double z, double x1) {
  char csv[256];
  std::snprintf(csv, sizeof csv, "0, %f, %f, %f, 0, 0, 0\n1, %f, %f, %f, 0, 0, 0\n", x, y, z, x1, y, z);
  return csv;
}

double grey_mean(const cv::Mat &bgr, const cv::Rect &r) {
  cv::Mat gray;
  cv::cvtColor(bgr(r), gray, cv::COLOR_BGR2GRAY);
  return cv::mean(gray)[0];
}

}  // namespace

// The diver's glove: at t = 3.6 s its thumb lies over the first marker's left edge, and the
// truth says that marker is occluded and partly visible; at t = 4 s the thumb is back on the
// quiet zone and every marker is whole. The others are never touched.
TEST(SceneContent, GloveCoversTheFirstMarkerNowAndThenAndTheTruthSaysSo) {
  SceneParams p = clear_params("sheet");
  p.hand = true;
  p.fps = 30;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("glove.csv", frontal_csv(0, 0, -0.45, 0));
  SceneRenderer r(p);
  cv::Mat img;
  FrameTruth truth;
  r.render(108, img, truth);  // thumb out
  ASSERT_EQ(truth.markers.size(), 6u);
  const auto &m0 = truth.markers[0];
  EXPECT_TRUE(m0.occluded);
  EXPECT_LT(m0.visible_fraction, 0.95f);
  EXPECT_GT(m0.visible_fraction, 0.5f);
  for (size_t i = 1; i < 6; ++i) {
    EXPECT_FALSE(truth.markers[i].occluded) << i;
    EXPECT_FLOAT_EQ(truth.markers[i].visible_fraction, 1.f) << i;
  }
  // The glove is dark where it covers the marker's white quiet zone, left of its middle.
  const cv::Point2f l = 0.5f * (m0.corners[0] + m0.corners[3]);
  const double side = cv::norm(m0.corners[1] - m0.corners[0]);
  const cv::Rect quiet((int) (l.x - 0.06 * side), (int) (l.y - 0.03 * side), (int) (0.04 * side), (int) (0.06 * side));
  const double covered = grey_mean(img, quiet);
  r.render(30, img, truth);  // thumb back
  EXPECT_FALSE(truth.markers[0].occluded);
  EXPECT_FLOAT_EQ(truth.markers[0].visible_fraction, 1.f);
  const double open = grey_mean(img, quiet);
  EXPECT_LT(covered, 0.3 * open) << "glove " << covered << ", paper " << open;
  std::remove(p.trajectory_location.c_str());
}

// Motion blur smears the image along its motion, centred on the frame's time: the truth
// corners stay on the blurred edges' middle (area method, as in TruthCornersAreOnTheRenderedEdges).
TEST(SceneContent, TruthCornersStayOnTheEdgesUnderMotionBlur) {
  SceneParams p = clear_params("single");
  p.fps = 30;
  p.motion_blur = 0.5;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("blur.csv", frontal_csv(-0.15, 0.004, -0.5, 0.15));  // 0.3 m/s
  SceneRenderer r(p);
  SceneParams still = p;
  still.motion_blur = 0;
  SceneRenderer rs(still);
  cv::Mat img, sharp, gray;
  FrameTruth truth, ts;
  r.render(15, img, truth);
  rs.render(15, sharp, ts);
  ASSERT_EQ(truth.markers.size(), 1u);
  const auto &c = truth.markers[0].corners;
  for (int k = 0; k < 4; ++k) EXPECT_EQ(c[k], ts.markers[0].corners[k]);
  cv::cvtColor(img, gray, cv::COLOR_BGR2GRAY);
  const double side = c[1].x - c[0].x;
  const int y = (int) std::lround(c[0].y + 0.5 * side);
  const double paper = gray.at<uint8_t>((int) std::lround(c[0].y - 0.1 * side), (int) std::lround(c[0].x + 0.5 * side));
  const double ink = gray.at<uint8_t>((int) std::lround(c[0].y + 0.06 * side), (int) std::lround(c[0].x + 0.5 * side));
  ASSERT_GT(paper - ink, 150);
  auto level = [&](int x) { return (gray.at<uint8_t>(y, x) - ink) / (paper - ink); };
  const int reach = 16;  // the blur is ~9 px long
  double left = 0, right = 0;
  const int l0 = (int) std::lround(c[0].x) - reach, r0 = (int) std::lround(c[1].x) - reach;
  for (int k = 0; k <= 2 * reach; ++k) {
    left += level(l0 + k);
    right += 1 - level(r0 + k);
  }
  EXPECT_LT(std::abs(l0 - 0.5 + left - c[0].x), 0.1);
  EXPECT_LT(std::abs(r0 - 0.5 + right - c[1].x), 0.1);
  // And it is blurred: the edge's 10..90 % rise is several pixels wide, not one.
  int ramp = 0;
  for (int k = 0; k <= 2 * reach; ++k) ramp += level(l0 + k) > 0.1 && level(l0 + k) < 0.9;
  EXPECT_GE(ramp, 5);
  std::remove(p.trajectory_location.c_str());
}

// The Baiae board lies on a black-and-white mosaic floor; a sheet's floor is sand and rock.
TEST(SceneContent, BaiaeBoardLiesOnTheMosaicFloor) {
  auto floor_spread = [](const std::string &target) {
    SceneParams p = clear_params(target);
    p.path = uwar::scene::Path::File;
    p.floor_depth = 0.3;
    p.trajectory_location = temp_file("floor.csv", "0, 0, 0.1, -1.6, 0, 0, 0\n");
    SceneRenderer r(p);
    cv::Mat img, gray;
    FrameTruth truth;
    r.render(0, img, truth);
    std::remove(p.trajectory_location.c_str());
    cv::cvtColor(img(cv::Rect(0, p.height * 3 / 4, p.width / 6, p.height / 4)), gray, cv::COLOR_BGR2GRAY);
    cv::Scalar mean, sd;
    cv::meanStdDev(gray, mean, sd);
    return sd[0];
  };
  const double mosaic = floor_spread("baiae"), sand = floor_spread("sheet");
  EXPECT_GT(mosaic, 20) << "black and white tesserae";
  EXPECT_LT(sand, 0.5 * mosaic) << "sand " << sand << ", mosaic " << mosaic;
}

// At 21 m the torch lights the centre of the view and vignetting darkens the corners.
TEST(SceneContent, TorchLightsTheCentreAndVignettingDarkensTheCorners) {
  SceneParams p = clear_params("single");
  p.water_type = "1C";
  p.turbidity = 1;
  p.depth = 21;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("torch.csv", "0, 0, 0, -0.8, 0, 0, 0\n");
  auto render = [&](double torch, double vignetting) {
    SceneParams q = p;
    q.torch = torch;
    q.vignetting = vignetting;
    SceneRenderer r(q);
    cv::Mat img;
    FrameTruth truth;
    r.render(0, img, truth);
    return img;
  };
  const cv::Rect centre(p.width / 2 - 20, p.height / 2 - 150, 40, 20);  // paper above the marker
  const cv::Rect corner(0, 0, 60, 60);
  const cv::Mat plain = render(0, 0), torch = render(1, 0), vign = render(0, 1);
  // The exposure follows the light on the target, so the torch shows as contrast between
  // the lit centre and the unlit water in the corner.
  const double lit = grey_mean(torch, centre) / std::max(1.0, grey_mean(torch, corner));
  const double sun = grey_mean(plain, centre) / std::max(1.0, grey_mean(plain, corner));
  EXPECT_GT(lit, 1.1 * sun) << "torch " << lit << ", sun only " << sun;
  EXPECT_LT(grey_mean(vign, corner), 0.75 * grey_mean(plain, corner));
  EXPECT_GT(grey_mean(vign, centre), 0.9 * grey_mean(plain, centre));
  std::remove(p.trajectory_location.c_str());
}

// frame-step N: frame k is frame k*N of the full-rate video (the same time, pose, snow, fish,
// glove and motion blur over one frame period); only the sensor noise, seeded by k, differs.
TEST(SceneSites, AFrameStepOfNRendersEveryNthFrameOfTheFullRateVideo) {
  SceneParams p;
  uwar::scene::apply_environment("env1", p);
  p.width = 480;
  p.height = 270;
  p.path_seconds = 12;
  p.noise = 0;
  SceneParams q = p;
  q.frame_step = 6;
  SceneRenderer every(p), sixth(q);
  for (uint64_t k : {0, 5, 11, 40}) {
    cv::Mat a, b;
    FrameTruth ta, tb;
    every.render(6 * k, a, ta);
    sixth.render(k, b, tb);
    EXPECT_DOUBLE_EQ(tb.time, ta.time) << k;
    EXPECT_EQ(tb.frame, k);
    ASSERT_EQ(ta.markers.size(), tb.markers.size()) << k;
    for (size_t i = 0; i < ta.markers.size(); ++i) {
      for (int c = 0; c < 4; ++c) EXPECT_EQ(ta.markers[i].corners[c], tb.markers[i].corners[c]) << k;
      EXPECT_EQ(ta.markers[i].visible_fraction, tb.markers[i].visible_fraction) << k;
    }
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << "frame " << k << " of frame-step 6 is frame " << 6 * k;
  }
  // With noise the frames differ only by it.
  p.noise = q.noise = 0.5;
  SceneRenderer every_n(p), sixth_n(q);
  cv::Mat a, b;
  FrameTruth ta, tb;
  every_n.render(30, a, ta);
  sixth_n.render(5, b, tb);
  EXPECT_GT(cv::norm(a, b, cv::NORM_INF), 0);
  EXPECT_LT(cv::norm(a, b, cv::NORM_L1) / a.total() / 3, 3.0) << "mean difference in DN";
}

// torch-angle widens the cone: at 50 degrees the frame's upper corners (unlit at 23) are lit;
// 23 (the default) is the cone the sites were rendered with.
TEST(SceneContent, AWiderTorchAngleLightsMoreOfTheFrame) {
  SceneParams p = clear_params("single");
  p.water_type = "1C";
  p.turbidity = 1;
  p.depth = 21;
  p.torch = 1;
  p.path = uwar::scene::Path::File;
  p.trajectory_location = temp_file("torch_angle.csv", "0, 0, 0, -0.8, 0, 0, 0\n");
  auto render = [&](double angle) {
    SceneParams q = p;
    q.torch_angle = angle;
    SceneRenderer r(q);
    cv::Mat img;
    FrameTruth truth;
    r.render(0, img, truth);
    return img;
  };
  const cv::Mat narrow = render(23), wide = render(50);
  const cv::Rect off_axis(p.width / 8, p.height / 8, 40, 40);  // water 30+ degrees off the axis
  // The exposure follows the light on the target (the same at both angles), so the off-axis
  // water is brighter only by the wider cone's light and backscatter.
  EXPECT_GT(grey_mean(wide, off_axis), 1.08 * grey_mean(narrow, off_axis))
      << "wide " << grey_mean(wide, off_axis) << ", narrow " << grey_mean(narrow, off_axis);
  std::remove(p.trajectory_location.c_str());
}

// The content settings as documented (type, range, the environment's default), and each
// one changes the frames.
constexpr double kEnv1WhiteBalance = 0.0;
TEST(SceneSrc, ContentPropertiesAreDocumentedAndChangeTheFrames) {
  GstElement *src = gst_element_factory_make("uwscenesrc", nullptr);
  ASSERT_NE(src, nullptr);
  struct Row { const char *name; double lo, hi, env1; };
  for (const Row &r : {Row{"floor-depth", 0, 100, 1.5}, Row{"fish", 0, 20, 1}, Row{"torch", 0, 10, 0},
                       Row{"torch-angle", 5, 80, 23}, Row{"vignetting", 0, 1, 0.35}, Row{"motion-blur", 0, 1, 0.5}, Row{"grain", 0, 1, 0.6},
                       Row{"white-balance", 0, 1, kEnv1WhiteBalance}}) {
    GParamSpec *ps = g_object_class_find_property(G_OBJECT_GET_CLASS(src), r.name);
    ASSERT_NE(ps, nullptr) << r.name;
    ASSERT_EQ(G_PARAM_SPEC_VALUE_TYPE(ps), G_TYPE_DOUBLE) << r.name;
    EXPECT_EQ(G_PARAM_SPEC_DOUBLE(ps)->minimum, r.lo) << r.name;
    EXPECT_EQ(G_PARAM_SPEC_DOUBLE(ps)->maximum, r.hi) << r.name;
    double v = -1;
    g_object_get(src, r.name, &v, nullptr);
    EXPECT_DOUBLE_EQ(v, r.env1) << r.name;
  }
  GParamSpec *hp = g_object_class_find_property(G_OBJECT_GET_CLASS(src), "hand");
  ASSERT_NE(hp, nullptr);
  EXPECT_EQ(G_PARAM_SPEC_VALUE_TYPE(hp), G_TYPE_BOOLEAN);
  gboolean hand = FALSE;
  g_object_get(src, "hand", &hand, nullptr);
  EXPECT_TRUE(hand);  // env1: a diver holds the sheet
  gst_util_set_object_arg(G_OBJECT(src), "environment", "env2");
  g_object_get(src, "hand", &hand, nullptr);
  EXPECT_FALSE(hand);  // the Baiae board lies on the floor
  gst_util_set_object_arg(G_OBJECT(src), "environment", "env3");
  double torch = 0;
  g_object_get(src, "torch", &torch, nullptr);
  EXPECT_GT(torch, 0);
  gst_object_unref(src);

  auto frame = [](const std::string &props) {
    uwtest::RunResult r = uwtest::run_launch("uwscenesrc environment=env4 num-buffers=1 seed=3 " + props +
                                             " ! video/x-raw,format=BGR,width=320,height=180 ! appsink name=sink");
    EXPECT_EQ(r.error, "") << props;
    std::vector<uint8_t> bytes;
    if (r.buffers.empty()) return bytes;
    GstMapInfo mi;
    gst_buffer_map(r.buffers[0], &mi, GST_MAP_READ);
    bytes.assign(mi.data, mi.data + mi.size);
    gst_buffer_unmap(r.buffers[0], &mi);
    return bytes;
  };
  const auto base = frame("");
  ASSERT_FALSE(base.empty());
  EXPECT_EQ(frame(""), base) << "same settings, same frame";
  for (const char *change : {"floor-depth=0.4", "hand=false", "fish=20", "torch=2", "vignetting=1",
                             "grain=0", "white-balance=1"})
    EXPECT_NE(frame(change), base) << change;
}

// ---------------------------------------------------------------- presets and explicit settings
// environment and target are presets: what they stand for is what get_property reads until
// the property is set; a property set explicitly wins over them in whatever order the two
// are set, and the frames follow the resolved settings.

namespace {

struct Props {
  GstElement *e;
  explicit Props(const std::vector<std::pair<const char *, const char *>> &sets = {})
      : e(gst_element_factory_make("uwscenesrc", nullptr)) {
    for (const auto &kv : sets) set(kv.first, kv.second);
  }
  ~Props() { gst_object_unref(e); }
  Props(const Props &) = delete;
  Props &operator=(const Props &) = delete;
  void set(const char *name, const char *text) const { gst_util_set_object_arg(G_OBJECT(e), name, text); }
  int integer(const char *name) const {
    int v = -1;
    g_object_get(e, name, &v, nullptr);
    return v;
  }
  double real(const char *name) const {
    double v = -1;
    g_object_get(e, name, &v, nullptr);
    return v;
  }
  bool boolean(const char *name) const {
    gboolean v = FALSE;
    g_object_get(e, name, &v, nullptr);
    return v;
  }
  std::string text(const char *name) const {  // strings, and enums by their nick
    GParamSpec *ps = g_object_class_find_property(G_OBJECT_GET_CLASS(e), name);
    EXPECT_NE(ps, nullptr) << name;
    if (!ps) return "";
    GValue v = G_VALUE_INIT;
    g_value_init(&v, G_PARAM_SPEC_VALUE_TYPE(ps));
    g_object_get_property(G_OBJECT(e), name, &v);
    std::string s;
    if (G_VALUE_HOLDS_ENUM(&v)) {
      GEnumClass *k = G_ENUM_CLASS(g_type_class_ref(G_VALUE_TYPE(&v)));
      GEnumValue *ev = g_enum_get_value(k, g_value_get_enum(&v));
      s = ev ? ev->value_nick : "?";
      g_type_class_unref(k);
    } else {
      const gchar *c = g_value_get_string(&v);
      s = c ? c : "(null)";
    }
    g_value_unset(&v);
    return s;
  }
};

// The explicit values below differ from env2's and env3's presets and from the defaults.
void expect_the_explicit_values(const Props &p, const std::string &when) {
  EXPECT_EQ(p.integer("columns"), 5) << when;                   // int
  EXPECT_DOUBLE_EQ(p.real("marker-size"), 0.11) << when;        // double
  EXPECT_DOUBLE_EQ(p.real("turbidity"), 2.5) << when;           // double
  EXPECT_EQ(p.text("water-type"), "9C") << when;                // enum kept by name
  EXPECT_EQ(p.text("path"), "handheld") << when;                // enum over the library's enum
  EXPECT_FALSE(p.boolean("hand")) << when;                      // boolean (env3's preset: true)
  EXPECT_EQ(p.text("dictionary"), "DICT_4X4_50") << when;       // string (baiae's preset: 6X6)
}

const std::vector<std::pair<const char *, const char *>> kExplicit = {
    {"columns", "5"}, {"marker-size", "0.11"}, {"turbidity", "2.5"}, {"water-type", "9C"},
    {"path", "handheld"}, {"hand", "false"}, {"dictionary", "DICT_4X4_50"}};

// The first frame (BGR, 320x180) and its truth line of a launch with @props.
std::pair<std::vector<uint8_t>, std::string> first_frame(const std::string &props) {
  const std::string truth = temp_file("preset-truth.jsonl", "");
  uwtest::RunResult r = uwtest::run_launch("uwscenesrc num-buffers=1 seed=5 truth-location=" + truth + " " + props +
                                           " ! video/x-raw,format=BGR,width=320,height=180 ! appsink name=sink");
  EXPECT_EQ(r.error, "") << props;
  std::vector<uint8_t> bytes;
  if (!r.buffers.empty()) {
    GstMapInfo mi;
    gst_buffer_map(r.buffers[0], &mi, GST_MAP_READ);
    bytes.assign(mi.data, mi.data + mi.size);
    gst_buffer_unmap(r.buffers[0], &mi);
  }
  std::ifstream in(truth);
  std::string line;
  std::getline(in, line);
  std::remove(truth.c_str());
  return {bytes, line};
}

}  // namespace

TEST(SceneSrcPresets, AnExplicitlySetPropertyWinsOverAnEnvironmentSetAfterIt) {
  Props p(kExplicit);
  expect_the_explicit_values(p, "before any environment");
  p.set("environment", "env2");
  expect_the_explicit_values(p, "after environment=env2");
  p.set("environment", "env3");
  expect_the_explicit_values(p, "after environment=env3");
  p.set("target", "baiae");
  expect_the_explicit_values(p, "after target=baiae");
  EXPECT_EQ(p.integer("rows"), 3) << "what was not set follows the presets";
}

TEST(SceneSrcPresets, AnExplicitlySetPropertyWinsOverAnEnvironmentSetBeforeIt) {
  Props p({{"environment", "env3"}, {"target", "baiae"}});
  for (const auto &kv : kExplicit) p.set(kv.first, kv.second);
  expect_the_explicit_values(p, "set after environment=env3 target=baiae");
}

TEST(SceneSrcPresets, GetPropertyReturnsTheEnvironmentsValueUntilThePropertyIsSet) {
  Props p;  // env1, the default environment
  EXPECT_EQ(p.text("environment"), "env1");
  EXPECT_DOUBLE_EQ(p.real("turbidity"), 1.4);  // env1's, not the property's default 1.0
  EXPECT_EQ(p.text("water-type"), "3C");
  EXPECT_TRUE(p.boolean("hand"));
  EXPECT_EQ(p.text("path"), "approach");
  EXPECT_DOUBLE_EQ(p.real("path-duration"), 31.0);
  p.set("environment", "env2");
  EXPECT_DOUBLE_EQ(p.real("turbidity"), 0.62);
  EXPECT_EQ(p.text("water-type"), "5C");
  EXPECT_FALSE(p.boolean("hand"));
  EXPECT_EQ(p.text("target"), "baiae");
  EXPECT_EQ(p.integer("rows"), 3);  // the target preset of the environment's target
  EXPECT_DOUBLE_EQ(p.real("marker-size"), 0.19);
  p.set("environment", "env3");
  EXPECT_EQ(p.text("water-type"), "1C");
  EXPECT_EQ(p.text("path"), "orbit");
  EXPECT_TRUE(p.boolean("hand"));
  EXPECT_EQ(p.integer("rows"), 2);
  // One property set: it stops following, the others go on following.
  p.set("water-type", "IB");
  p.set("environment", "env4");
  EXPECT_EQ(p.text("water-type"), "IB");
  EXPECT_DOUBLE_EQ(p.real("turbidity"), 0.7);
  EXPECT_EQ(p.text("path"), "handheld");
  p.set("environment", "custom");  // no preset: the properties' defaults, the sheet target
  EXPECT_DOUBLE_EQ(p.real("turbidity"), 1.0);
  EXPECT_EQ(p.text("path"), "approach");
  EXPECT_FALSE(p.boolean("hand"));
  EXPECT_EQ(p.text("water-type"), "IB");
}

TEST(SceneSrcPresets, SettingAPropertyToThePresetsOwnValueStillMakesItExplicit) {
  Props p({{"environment", "env2"}, {"water-type", "5C"}, {"hand", "false"}, {"columns", "3"}});
  p.set("environment", "env3");  // env3: 1C, a hand, the 3x2 sheet
  EXPECT_EQ(p.text("water-type"), "5C");
  EXPECT_FALSE(p.boolean("hand"));
  EXPECT_EQ(p.integer("columns"), 3);
  EXPECT_EQ(p.integer("rows"), 2) << "not set: the sheet's";
}

TEST(SceneSrcPresets, AnExplicitTargetWinsOverTheEnvironmentAndExplicitNumbersOverTheTarget) {
  for (bool numbers_first : {true, false}) {
    Props p;
    if (numbers_first) p.set("marker-size", "0.1");
    p.set("target", "baiae");
    if (!numbers_first) p.set("marker-size", "0.1");
    p.set("environment", "env4");  // env4's target is the sheet
    const std::string when = numbers_first ? "marker-size before target" : "marker-size after target";
    EXPECT_EQ(p.text("target"), "baiae") << when;
    EXPECT_DOUBLE_EQ(p.real("marker-size"), 0.1) << when;
    EXPECT_EQ(p.integer("rows"), 3) << when;       // baiae's, not the sheet's 2
    EXPECT_DOUBLE_EQ(p.real("gap"), 0.05) << when;  // baiae's
    EXPECT_EQ(p.text("path"), "handheld") << when;  // env4's
  }
  Props single({{"environment", "env2"}, {"target", "single"}});
  EXPECT_EQ(single.integer("columns"), 1);
  EXPECT_EQ(single.integer("rows"), 1);
  EXPECT_DOUBLE_EQ(single.real("turbidity"), 0.62);
}

TEST(SceneSrcPresets, ThePropertiesInEitherOrderRenderTheSameFrameAndTruth) {
  const std::string props = "columns=2 marker-size=0.12 water-type=1C hand=true dictionary=DICT_5X5_50";
  const auto before = first_frame(props + " environment=env2");
  const auto after = first_frame("environment=env2 " + props);
  ASSERT_FALSE(before.first.empty());
  ASSERT_FALSE(before.second.empty());
  EXPECT_TRUE(before.first == after.first) << "the frames differ with the order of the properties";
  EXPECT_EQ(before.second, after.second);
  const auto env2 = first_frame("environment=env2");
  EXPECT_FALSE(env2.first == before.first) << "the explicit properties changed nothing";
  EXPECT_NE(env2.second, before.second);
  EXPECT_NE(before.second.find("DICT_5X5_50"), std::string::npos) << before.second;
}

// The fast passes (the target ray-cast only within the sheet's and glove's image boxes, the
// background only where an off-target pixel reads it, SIMD arithmetic) render what the plain
// per-pixel passes render: every site, far to near, BGR and RGB, and a lens whose distortion
// folds back (the boxes then fall back to the whole frame). Tolerance (docs/performance.md):
// PSNR >= 45 dB and at most 0.01 % of the samples more than 8 levels off; the truth the same.
TEST(SceneSpeed, FastPassesRenderTheSameFramesAsThePlainPasses) {
  struct Case { std::string env; double k1, k2; bool rgb; double white_balance = -1; };
  const std::vector<Case> cases = {{"env1", 0, 0, false}, {"env2", 0, 0, true}, {"env3", 0, 0, false},
                                   {"env4", 0, 0, false}, {"env1", -0.5, 0.0, false},
                                   {"env4", 0, 0, true, 1.0}};
  for (const Case &c : cases) {
    SceneParams p;
    uwar::scene::apply_environment(c.env, p);
    const int h = (int) std::lround(640.0 * p.height / p.width);
    p.width = 640;
    p.height = h;
    uwar::scene::apply_environment(c.env, p);
    p.width = 640;
    p.height = h;
    if (c.k1 != 0) { p.k1 = c.k1; p.k2 = c.k2; }
    if (c.white_balance >= 0) p.white_balance = c.white_balance;
    SceneRenderer fast(p), plain(p);
    plain.set_reference_passes(true);
    const uint64_t n = (uint64_t) (p.path_seconds * p.fps);
    for (uint64_t i : {uint64_t(0), n / 4, n / 2, 3 * n / 4, n - 1}) {
      cv::Mat a, b, diff;
      FrameTruth ta, tb;
      fast.render(i, a, ta, c.rgb);
      plain.render(i, b, tb, c.rgb);
      const std::string what = c.env + " k1 " + std::to_string(c.k1) + " white-balance " +
                               std::to_string(c.white_balance) + " frame " + std::to_string(i);
      EXPECT_GE(cv::PSNR(a, b), 45.0) << what;
      cv::absdiff(a, b, diff);
      EXPECT_LE(cv::countNonZero(diff.reshape(1) > 8), (int) (a.total() * 3 / 10000)) << what;
      ASSERT_EQ(ta.markers.size(), tb.markers.size()) << what;
      for (size_t k = 0; k < ta.markers.size(); ++k) {
        EXPECT_EQ(ta.markers[k].corners, tb.markers[k].corners) << what;
        EXPECT_EQ(ta.markers[k].visible_fraction, tb.markers[k].visible_fraction) << what;
      }
    }
  }
}
