// uwpose and uwoverlay on frames rendered at known poses (OpenCV drawMarker warped by the
// exact homography), through real pipelines with arucodetect: pose accuracy, boards with
// hidden markers, the planar ambiguity over time, calibration files, the overlay's
// drawing, formats, bit-exact passthrough, and an MP4 written and decoded back.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <set>

#include <gst/video/video.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sys/stat.h>
#include <unistd.h>

#include "testutil.h"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/error.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/render/canvas.hpp"
#include "uwar/render/model.hpp"
#include "uwar/pose/pose_estimator.hpp"
#include "uwar/pose/pose_filter.hpp"
#include "uwar/uwarmeta.h"

namespace {

constexpr int kW = 640, kH = 480;
const cv::Matx33d kK(800, 0, 319.5, 0, 800, 239.5, 0, 0, 1);
const std::string kCamProps = "fx=800 fy=800 cx=319.5 cy=239.5";

struct Placed {
  int id;
  std::array<cv::Point3f, 4> corners;  // target frame, metres
};

std::vector<Placed> single_marker(int id, double length) {
  const float h = (float) length / 2;
  return {{id, {cv::Point3f(-h, h, 0), cv::Point3f(h, h, 0), cv::Point3f(h, -h, 0), cv::Point3f(-h, -h, 0)}}};
}

std::vector<Placed> board_markers(const uwar::pose::Board &b, const std::set<int> &hidden = {}) {
  std::vector<Placed> out;
  for (const auto &m : b.markers)
    if (!hidden.count(m.first)) out.push_back({m.first, m.second});
  return out;
}

std::vector<cv::Point2f> project(const std::vector<cv::Point3f> &pts, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
                                 const cv::Matx33d &k) {
  std::vector<cv::Point2f> px;
  cv::projectPoints(pts, rvec, tvec, k, cv::noArray(), px);
  return px;
}

// The markers (DICT_6X6_50) on a white target region `white` (target frame), rendered at 2x
// and reduced, so edges are anti-aliased like a camera's.
cv::Mat render(const std::vector<Placed> &markers, const cv::Vec3d &rvec, const cv::Vec3d &tvec,
               const std::vector<cv::Point3f> &white, double noise_sigma = 0, int seed = 0) {
  const int ss = 2;
  cv::Matx33d k2 = kK;
  k2(0, 0) *= ss; k2(1, 1) *= ss;
  k2(0, 2) = (kK(0, 2) + 0.5) * ss - 0.5;
  k2(1, 2) = (kK(1, 2) + 0.5) * ss - 0.5;
  cv::Mat big(kH * ss, kW * ss, CV_8UC3, cv::Scalar(90, 110, 60));  // greenish "water"
  std::vector<cv::Point> poly;
  for (const auto &p : project(white, rvec, tvec, k2)) poly.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::fillConvexPoly(big, poly, cv::Scalar(235, 235, 235), cv::LINE_AA);
  const auto dict = uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50);
  const int side = 8 * 40;
  cv::Mat bits, bits_bgr, warped, mask(side, side, CV_8U, cv::Scalar(255)), wmask;
  for (const Placed &m : markers) {
    uwar::detect::cvaruco::draw_marker(*dict, m.id, side, bits, 1);
    cv::cvtColor(bits, bits_bgr, cv::COLOR_GRAY2BGR);
    const std::vector<cv::Point3f> c3(m.corners.begin(), m.corners.end());
    const auto dst = project(c3, rvec, tvec, k2);
    const std::vector<cv::Point2f> src = {{-0.5f, -0.5f}, {side - 0.5f, -0.5f}, {side - 0.5f, side - 0.5f}, {-0.5f, side - 0.5f}};
    const cv::Mat h = cv::getPerspectiveTransform(src, dst);
    cv::warpPerspective(bits_bgr, warped, h, big.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    cv::warpPerspective(mask, wmask, h, big.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT);
    for (int y = 0; y < big.rows; ++y)
      for (int x = 0; x < big.cols; ++x) {
        const int a = wmask.at<uchar>(y, x);
        if (!a) continue;
        cv::Vec3b &o = big.at<cv::Vec3b>(y, x);
        const cv::Vec3b w = warped.at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c) o[c] = (uchar) ((w[c] * a + o[c] * (255 - a)) / 255);
      }
  }
  cv::Mat out;
  cv::resize(big, out, cv::Size(kW, kH), 0, 0, cv::INTER_AREA);
  if (noise_sigma > 0) {
    cv::Mat n(out.size(), CV_16SC3);
    cv::RNG rng(seed);
    rng.fill(n, cv::RNG::NORMAL, 0, noise_sigma);
    cv::Mat o16;
    out.convertTo(o16, CV_16SC3);
    o16 += n;
    o16.convertTo(out, CV_8UC3);
  }
  return out;
}

std::vector<cv::Point3f> margin_quad(double half_w, double half_h) {
  return {cv::Point3f((float) -half_w, (float) half_h, 0), cv::Point3f((float) half_w, (float) half_h, 0),
          cv::Point3f((float) half_w, (float) -half_h, 0), cv::Point3f((float) -half_w, (float) -half_h, 0)};
}

double rotation_error_deg(const cv::Vec3d &a, const cv::Vec3d &b) {
  return uwar::pose::rotation_angle_between(a, b) * 180 / CV_PI;
}

// Smallest side in pixels of a marker's projection.
double min_side_px(const Placed &m, const cv::Vec3d &rvec, const cv::Vec3d &tvec) {
  const auto px = project(std::vector<cv::Point3f>(m.corners.begin(), m.corners.end()), rvec, tvec, kK);
  double s = 1e9;
  for (int k = 0; k < 4; ++k) s = std::min(s, (double) cv::norm(px[k] - px[(k + 1) % 4]));
  return s;
}

cv::Vec3d rvec_of(double rx_deg, double ry_deg, double rz_deg) {
  // Target facing the camera (Z towards it: rotate 180 deg about X) then tilted.
  const double d = CV_PI / 180;
  cv::Matx33d flip, rx, ry, rz;
  cv::Rodrigues(cv::Vec3d(CV_PI, 0, 0), flip);
  cv::Rodrigues(cv::Vec3d(rx_deg * d, 0, 0), rx);
  cv::Rodrigues(cv::Vec3d(0, ry_deg * d, 0), ry);
  cv::Rodrigues(cv::Vec3d(0, 0, rz_deg * d), rz);
  cv::Vec3d r;
  cv::Rodrigues(rz * ry * rx * flip, r);
  return r;
}

std::string bgr_caps(int w = kW, int h = kH) {
  return "video/x-raw,format=BGR,width=" + std::to_string(w) + ",height=" + std::to_string(h) + ",framerate=30/1";
}

std::string tmp_path(const std::string &name) {
  return "/tmp/uwar_test_pose_" + std::to_string(getpid()) + "_" + name;
}

void write_file(const std::string &path, const std::string &text) {
  std::ofstream(path) << text;
}

const UwMarker *find_marker(UwMarkerMeta *meta, int id) {
  for (guint i = 0; i < uw_marker_meta_n_markers(meta); ++i)
    if (uw_marker_meta_get_marker(meta, i)->id == id) return uw_marker_meta_get_marker(meta, i);
  return nullptr;
}

cv::Mat buffer_to_bgr(GstBuffer *buf, int w = kW, int h = kH) {
  GstMapInfo map;
  gst_buffer_map(buf, &map, GST_MAP_READ);
  const size_t stride = GST_ROUND_UP_4(w * 3);
  cv::Mat out = cv::Mat(h, w, CV_8UC3, map.data, stride).clone();
  gst_buffer_unmap(buf, &map);
  return out;
}

const std::string kDetect = "arucodetect dictionary=DICT_6X6_50 corner-refinement=subpix";

}  // namespace

// ---------------------------------------------------------------- exact poses

TEST(PoseExact, SingleMarkersAtKnownPoses) {
  struct Case { double rx, ry, rz, x, y, z; };
  const Case cases[] = {{25, 0, 0, 0, 0, 1.2}, {0, -35, 10, 0.1, -0.05, 1.5}, {30, 30, -20, -0.15, 0.1, 2.0},
                        {-40, 15, 45, 0.05, 0.05, 0.9}, {10, 45, 0, 0, 0, 1.6}};
  const auto marker = single_marker(7, 0.19);
  std::vector<cv::Mat> frames;
  for (const Case &c : cases) {
    const cv::Vec3d r = rvec_of(c.rx, c.ry, c.rz), t(c.x, c.y, c.z);
    ASSERT_GE(min_side_px(marker[0], r, t), 60) << "test setup: marker smaller than 60 px";
    frames.push_back(render(marker, r, t, margin_quad(0.14, 0.14)));
  }
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + kCamProps +
                                " marker-length=0.19 ! appsink name=sink", frames, bgr_caps());
  ASSERT_EQ(res.error, "");
  ASSERT_EQ(res.buffers.size(), frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const Case &c = cases[i];
    UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[i], NULL);
    ASSERT_NE(meta, nullptr);
    const UwMarker *m = find_marker(meta, 7);
    ASSERT_NE(m, nullptr) << "case " << i << ": marker not detected";
    ASSERT_TRUE(m->has_pose) << "case " << i;
    const cv::Vec3d r = rvec_of(c.rx, c.ry, c.rz), t(c.x, c.y, c.z);
    const double rot = rotation_error_deg(cv::Vec3d(m->rvec), r);
    const double trans = cv::norm(cv::Vec3d(m->tvec) - t) / cv::norm(t);
    EXPECT_LE(rot, 1.0) << "case " << i << " rotation error (deg)";
    EXPECT_LE(trans, 0.01) << "case " << i << " translation error (fraction of distance)";
    EXPECT_LT(m->reprojection_error, 1.0) << "case " << i;
    EXPECT_EQ(m->board_id, -1);
    EXPECT_TRUE(meta->has_camera);
    EXPECT_DOUBLE_EQ(meta->camera_matrix[0], 800);
    RecordProperty("case" + std::to_string(i), "rot " + std::to_string(rot) + " deg, trans " + std::to_string(100 * trans) + " %");
  }
}

TEST(PoseExact, PerIdMarkerLengths) {
  // id 3 is 0.10 m: with marker-lengths the distance is right, with the default it is not.
  const auto marker = single_marker(3, 0.10);
  const cv::Vec3d r = rvec_of(20, -20, 0), t(0, 0, 0.8);
  std::vector<cv::Mat> frames = {render(marker, r, t, margin_quad(0.08, 0.08))};
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + kCamProps +
                                " marker-length=0.19 marker-lengths=\"0:0.19, 3:0.10\" ! appsink name=sink", frames, bgr_caps());
  ASSERT_EQ(res.error, "");
  const UwMarker *m = find_marker(uw_buffer_get_marker_meta(res.buffers[0], NULL), 3);
  ASSERT_TRUE(m && m->has_pose);
  EXPECT_LE(cv::norm(cv::Vec3d(m->tvec) - t) / cv::norm(t), 0.01);

  auto bad = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + kCamProps +
                                " marker-lengths=\"0:0.19,7:x\" ! appsink name=sink", frames, bgr_caps());
  EXPECT_NE(bad.error.find("7:x"), std::string::npos) << bad.error;
}

namespace {
struct BoardRun {
  double rot = 1e9, trans = 1e9;
  int n_markers = 0;
  double rms = 0;
};

std::vector<BoardRun> run_board(const std::string &preset, const std::vector<std::pair<cv::Vec3d, cv::Vec3d>> &poses,
                                const std::set<int> &hidden, double min_px) {
  const uwar::pose::Board board = uwar::pose::preset_board(preset);
  std::vector<cv::Mat> frames;
  const auto &c0 = board.markers.begin()->second;
  const double half = std::abs(c0[0].x) + 0.04;
  for (const auto &p : poses) {
    for (const auto &m : board_markers(board)) {
      EXPECT_GE(min_side_px(m, p.first, p.second), min_px) << "test setup: marker " << m.id << " too small";
    }
    frames.push_back(render(board_markers(board, hidden), p.first, p.second, margin_quad(half, half)));
  }
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + kCamProps +
                                " board=" + preset + " ! appsink name=sink", frames, bgr_caps());
  EXPECT_EQ(res.error, "");
  std::vector<BoardRun> out;
  for (size_t i = 0; i < res.buffers.size(); ++i) {
    BoardRun br;
    UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[i], NULL);
    if (meta && meta->boards->len == 1) {
      const UwBoardPose &b = g_array_index(meta->boards, UwBoardPose, 0);
      br.rot = rotation_error_deg(cv::Vec3d(b.rvec), poses[i].first);
      br.trans = cv::norm(cv::Vec3d(b.tvec) - poses[i].second) / cv::norm(poses[i].second);
      br.n_markers = b.n_markers;
      br.rms = b.reprojection_error;
      for (guint k = 0; k < uw_marker_meta_n_markers(meta); ++k)
        EXPECT_EQ(uw_marker_meta_get_marker(meta, k)->board_id, 0);
    }
    out.push_back(br);
  }
  return out;
}
}  // namespace

TEST(PoseExact, BaiaeBoardAtKnownPoses) {
  const std::vector<std::pair<cv::Vec3d, cv::Vec3d>> poses = {
      {rvec_of(30, 0, 0), {0, 0, 1.7}}, {rvec_of(-20, 35, 15), {0.1, 0.05, 1.7}}, {rvec_of(40, -20, -30), {-0.05, 0, 1.6}}};
  const auto runs = run_board("baiae", poses, {}, 60);
  ASSERT_EQ(runs.size(), poses.size());
  for (size_t i = 0; i < runs.size(); ++i) {
    EXPECT_EQ(runs[i].n_markers, 9) << "pose " << i;
    EXPECT_LE(runs[i].rot, 1.0) << "pose " << i;
    EXPECT_LE(runs[i].trans, 0.01) << "pose " << i;
    EXPECT_LT(runs[i].rms, 1.0) << "pose " << i;
  }
}

TEST(PoseExact, BoardWithHalfItsMarkersHidden) {
  const std::vector<std::pair<cv::Vec3d, cv::Vec3d>> poses = {
      {rvec_of(30, 0, 0), {0, 0, 1.7}}, {rvec_of(-20, 35, 15), {0.1, 0.05, 1.7}}};
  const auto runs = run_board("baiae", poses, {0, 2, 4, 6, 8}, 60);  // 5 of 9 painted over
  ASSERT_EQ(runs.size(), poses.size());
  for (size_t i = 0; i < runs.size(); ++i) {
    EXPECT_EQ(runs[i].n_markers, 4) << "pose " << i;
    EXPECT_LE(runs[i].rot, 1.0) << "pose " << i;
    EXPECT_LE(runs[i].trans, 0.01) << "pose " << i;
  }
}

TEST(PoseExact, SheetBoard) {
  const std::vector<std::pair<cv::Vec3d, cv::Vec3d>> poses = {{rvec_of(25, -15, 5), {0.0, 0.0, 0.7}}};
  const auto runs = run_board("sheet", poses, {}, 60);
  ASSERT_EQ(runs.size(), 1u);
  EXPECT_EQ(runs[0].n_markers, 6);
  EXPECT_LE(runs[0].rot, 1.0);
  EXPECT_LE(runs[0].trans, 0.01);
}

TEST(PoseBoards, OutlierMarkerIsRejected) {
  // Core estimator: a board's marker with corners off by 15 px is dropped, the pose stays right.
  const uwar::pose::Board board = uwar::pose::preset_board("baiae");
  uwar::pose::PoseSettings ps;
  ps.boards = {board};
  uwar::pose::PoseEstimator est(ps);
  uwar::pose::Calibration cam;
  cam.camera_matrix = kK;
  const cv::Vec3d r = rvec_of(30, 10, 0), t(0, 0, 2.2);
  std::vector<uwar::pose::PoseInput> in;
  for (const auto &m : board.markers) {
    uwar::pose::PoseInput p;
    p.id = m.first;
    p.family = "DICT_6X6_50";
    const auto px = project(std::vector<cv::Point3f>(m.second.begin(), m.second.end()), r, t, kK);
    for (int k = 0; k < 4; ++k) p.corners[k] = px[k] + (m.first == 4 ? cv::Point2f(15, -10) : cv::Point2f(0, 0));
    in.push_back(p);
  }
  std::vector<uwar::pose::MarkerPose> out;
  std::vector<uwar::pose::BoardPose> boards;
  est.estimate(in, cam, out, boards);
  ASSERT_EQ(boards.size(), 1u);
  EXPECT_EQ(boards[0].n_markers, 8);
  EXPECT_LT(rotation_error_deg(boards[0].rvec, r), 0.05);
  EXPECT_LT(cv::norm(boards[0].tvec - t) / cv::norm(t), 0.001);
  EXPECT_LT(boards[0].rms, 0.01);
  EXPECT_EQ(out[4].board, -1);
  EXPECT_EQ(out[0].board, 0);
}

TEST(PoseBoards, BoardFileWithTwoBoards) {
  const std::string path = tmp_path("boards.yml");
  write_file(path,
             "%YAML:1.0\n"
             "boards:\n"
             "  - name: left\n"
             "    dictionary: DICT_6X6_50\n"
             "    markers:\n"
             "      - { id: 10, corners: [[-0.1, 0.05, 0], [0.0, 0.05, 0], [0.0, -0.05, 0], [-0.1, -0.05, 0]] }\n"
             "      - { id: 11, corners: [[0.02, 0.05, 0], [0.12, 0.05, 0], [0.12, -0.05, 0], [0.02, -0.05, 0]] }\n"
             "  - name: right\n"
             "    markers:\n"
             "      - { id: 20, corners: [[-0.05, 0.05, 0], [0.05, 0.05, 0], [0.05, -0.05, 0], [-0.05, -0.05, 0]] }\n");
  const auto boards = uwar::pose::load_board_file(path);
  ASSERT_EQ(boards.size(), 2u);
  EXPECT_EQ(boards[0].name, "left");
  EXPECT_EQ(boards[0].family, "DICT_6X6_50");
  EXPECT_EQ(boards[0].markers.size(), 2u);
  EXPECT_FLOAT_EQ(boards[0].markers.at(11)[1].x, 0.12f);
  EXPECT_EQ(boards[1].markers.size(), 1u);

  write_file(path, "%YAML:1.0\nmarkers:\n  - { id: 1, corners: [[0, 0, 0], [1, 0, 0]] }\n");
  try {
    uwar::pose::load_board_file(path);
    FAIL() << "a marker with 2 corners was accepted";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("id 1"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
}

// A board naming a built-in dictionary or AprilTag family with ids beyond it is refused
// where it is given (a grid's first id, a board file's entry): those markers can never be
// detected, and the pose would be solved from the rest without a word (accepted before).
TEST(PoseBoards, IdsBeyondTheBoardsDictionaryAreRefusedNamingTheIdsAndTheDictionary) {
  EXPECT_EQ(uwar::pose::family_size("DICT_6X6_50"), 50);
  EXPECT_EQ(uwar::pose::family_size("tag36h11"), 587);
  EXPECT_EQ(uwar::pose::family_size("my_own_dictionary"), -1);
  EXPECT_NO_THROW(uwar::pose::grid_board("grid", 3, 3, 0.1, 0.02, 41, "DICT_6X6_50"));  // ids 41-49
  EXPECT_NO_THROW(uwar::pose::grid_board("grid", 3, 3, 0.1, 0.02, 600, ""));             // any family
  EXPECT_NO_THROW(uwar::pose::grid_board("grid", 3, 3, 0.1, 0.02, 600, "my_own_dictionary"));
  try {
    uwar::pose::grid_board("grid", 3, 3, 0.1, 0.02, 45, "DICT_6X6_50");  // ids 45-53
    FAIL() << "ids 50-53 of DICT_6X6_50 were accepted";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find("ids 50, 51, 52, 53 beyond DICT_6X6_50, whose ids are 0-49"),
              std::string::npos) << e.what();
  }
  EXPECT_THROW(uwar::pose::grid_board("grid", 2, 1, 0.1, 0.02, 29, "tag16h5"), uwar::Error);  // 30 codes
  const std::string path = tmp_path("beyond.yml");
  write_file(path,
             "%YAML:1.0\n"
             "boards:\n"
             "  - name: left\n"
             "    dictionary: DICT_4X4_50\n"
             "    markers:\n"
             "      - { id: 49, corners: [[-0.1, 0.05, 0], [0.0, 0.05, 0], [0.0, -0.05, 0], [-0.1, -0.05, 0]] }\n"
             "      - { id: 70, corners: [[0.02, 0.05, 0], [0.12, 0.05, 0], [0.12, -0.05, 0], [0.02, -0.05, 0]] }\n");
  try {
    uwar::pose::load_board_file(path);
    FAIL() << "id 70 of DICT_4X4_50 was accepted";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("id 70 beyond DICT_4X4_50"), std::string::npos) << e.what();
  }
  std::remove(path.c_str());
  // The element: an error at start, naming the ids.
  const cv::Mat frame(kH, kW, CV_8UC3, cv::Scalar(128, 128, 128));
  auto r = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose fx=500 fy=500 board=grid board-columns=3 "
                                "board-rows=3 board-first-id=45 board-dictionary=DICT_6X6_50");
  EXPECT_NE(r.error.find("beyond DICT_6X6_50"), std::string::npos) << r.error;
  EXPECT_TRUE(r.buffers.empty());
}

// Session 6 probe: a marker whose corners are on a line, crossed (a bowtie) or concave was
// accepted and used for recovery and pose; a negative id was reported as "missing".
TEST(PoseBoards, BoardFileMarkersThatAreNotConvexQuadrilateralsAreRefusedWithTheirLine) {
  const std::string path = tmp_path("shapes.yml");
  auto board = [&](const std::string &corners, const std::string &id = "1") {
    write_file(path, "%YAML:1.0\nmarkers:\n  - { id: 3, corners: [[2, 0, 0], [3, 0, 0], [3, -1, 0], [2, -1, 0]] }\n"
                     "  - { id: " + id + ", corners: [" + corners + "] }\n");
  };
  auto refused = [&](const std::string &what, const std::string &needle) {
    try {
      uwar::pose::load_board_file(path);
      ADD_FAILURE() << what << " was accepted";
    } catch (const uwar::Error &e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("line 4"), std::string::npos) << what << ": " << m;
      EXPECT_NE(m.find(needle), std::string::npos) << what << ": " << m;
    }
  };
  for (const auto &bad : std::vector<std::pair<std::string, std::string>>{
           {"three corners on a line", "[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, -1, 0]"},
           {"four corners on a line", "[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]"},
           {"a bowtie (crossed edges)", "[0, 0, 0], [1, -1, 0], [1, 0, 0], [0, -1, 0]"},
           {"a concave (dart) quad", "[0, 0, 0], [1, 0, 0], [0.2, -0.2, 0], [0, -1, 0]"}}) {
    board(bad.second);
    refused(bad.first, "not a convex quadrilateral");
  }
  board("[0, 0, 0], [1, 0, 0], [1, -1, 0], [0, -1, 0]", "-4");
  refused("id -4", "'id' must be an integer 0..2147483647, not '-4'");
  // Both windings of a square, and a board in 2-D corners, still load.
  for (const char *ok : {"[0, 0, 0], [1, 0, 0], [1, -1, 0], [0, -1, 0]", "[0, 0], [0, -1], [1, -1], [1, 0]",
                         "[0, 0, 0], [0.5, 0.01, 0], [0.49, -0.5, 0], [-0.01, -0.49, 0]"}) {
    board(ok);
    EXPECT_NO_THROW(uwar::pose::load_board_file(path)) << ok;
  }
  std::remove(path.c_str());
}

// ---------------------------------------------------------------- ambiguity

namespace {
// Flips: consecutive frames whose rotations differ by more than 10 degrees (the true motion
// is a fraction of a degree per frame; the mirrored IPPE solution is tens of degrees away).
int count_flips(bool temporal, int *frames_with_pose, double *max_true_error_deg, int *ambiguous_frames) {
  // A 4 cm marker (~45 px) 0.7 m away, nearly facing the camera, wobbling slowly; pixel noise.
  const auto marker = single_marker(5, 0.04);
  std::vector<cv::Mat> frames;
  std::vector<cv::Vec3d> truth;
  for (int i = 0; i < 40; ++i) {
    const cv::Vec3d r = rvec_of(4 * std::sin(i * 0.3), 4 * std::cos(i * 0.23), 2);
    truth.push_back(r);
    frames.push_back(render(marker, r, {0.02, -0.01, 0.7}, margin_quad(0.03, 0.03), 6.0, i));
  }
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + kCamProps +
                                " marker-length=0.04 temporal-consistency=" + (temporal ? "true" : "false") +
                                " ! appsink name=sink", frames, bgr_caps());
  EXPECT_EQ(res.error, "");
  int flips = 0;
  *frames_with_pose = 0;
  *max_true_error_deg = 0;
  (void) ambiguous_frames;
  bool have_prev = false;
  cv::Vec3d prev;
  for (size_t i = 0; i < res.buffers.size(); ++i) {
    UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[i], NULL);
    const UwMarker *m = meta ? find_marker(meta, 5) : nullptr;
    if (!m || !m->has_pose) continue;
    ++*frames_with_pose;
    const cv::Vec3d r(m->rvec);
    *max_true_error_deg = std::max(*max_true_error_deg, rotation_error_deg(r, truth[i]));
    if (have_prev && rotation_error_deg(r, prev) > 10) ++flips;
    prev = r;
    have_prev = true;
  }
  return flips;
}
}  // namespace

TEST(PoseAmbiguity, NoFlipsWithTemporalConsistency) {
  int with_pose_on = 0, with_pose_off = 0, amb = 0;
  double err_on = 0, err_off = 0;
  const int flips_on = count_flips(true, &with_pose_on, &err_on, &amb);
  const int flips_off = count_flips(false, &with_pose_off, &err_off, &amb);
  RecordProperty("flips_on", flips_on);
  RecordProperty("flips_off", flips_off);
  std::printf("ambiguity: %d flips with temporal consistency (max error %.1f deg), %d without (max error %.1f deg), "
              "%d/%d frames with a pose\n", flips_on, err_on, flips_off, err_off, with_pose_on, with_pose_off);
  EXPECT_GE(with_pose_on, 36) << "the small marker should be found in nearly every frame";
  EXPECT_EQ(flips_on, 0);
  EXPECT_GE(flips_off, flips_on);
}

// ---------------------------------------------------------------- calibration

namespace {
const char *kRosYaml =
    "image_width: 640\n"
    "image_height: 480\n"
    "camera_name: tutorial\n"
    "camera_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [628.158, 0.0, 324.099,\n"
    "         0.0, 628.156, 260.908, 0.0, 0.0, 1.0]\n"
    "distortion_model: plumb_bob\n"
    "distortion_coefficients:\n"
    "  rows: 1\n"
    "  cols: 5\n"
    "  data: [0.0995485, -0.206384, 0.00754589, 0.00336531, 0]\n"
    "rectification_matrix:\n"
    "  rows: 3\n"
    "  cols: 3\n"
    "  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n";

void expect_error_names(const std::string &path, const std::string &key) {
  try {
    uwar::pose::load_calibration(path);
    ADD_FAILURE() << path << ": no error (expected one about '" << key << "')";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(PoseCalibration, OpenCvAndRosFilesGiveTheSameCamera) {
  UW_REQUIRE_DATA();
  const uwar::pose::Calibration cv_cal = uwar::pose::load_calibration(uwtest::data_path("markers/opencv/tutorial_camera_params.yml"));
  const std::string ros = tmp_path("ros.yaml");
  write_file(ros, kRosYaml);
  const uwar::pose::Calibration ros_cal = uwar::pose::load_calibration(ros);
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(cv_cal.camera_matrix.val[i], ros_cal.camera_matrix.val[i]) << i;
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(cv_cal.distortion[i], ros_cal.distortion[i]) << i;
  EXPECT_DOUBLE_EQ(cv_cal.fx(), 628.158);
  EXPECT_DOUBLE_EQ(ros_cal.cy(), 260.908);
  EXPECT_EQ(ros_cal.width, 640);
  EXPECT_EQ(ros_cal.height, 480);
  // Flow style of the same file.
  write_file(ros, "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [628.158, 0.0, 324.099, "
                  "0.0, 628.156, 260.908, 0.0, 0.0, 1.0]}\ndistortion_coefficients: {rows: 1, cols: 5, data: "
                  "[0.0995485, -0.206384, 0.00754589, 0.00336531, 0]}\n");
  const uwar::pose::Calibration flow = uwar::pose::load_calibration(ros);
  for (int i = 0; i < 9; ++i) EXPECT_DOUBLE_EQ(cv_cal.camera_matrix.val[i], flow.camera_matrix.val[i]) << i;
  std::remove(ros.c_str());
}

TEST(PoseCalibration, XmlAndScaledToTheStream) {
  const std::string xml = tmp_path("cam.xml");
  {
    cv::FileStorage fs(xml, cv::FileStorage::WRITE);
    fs << "image_width" << 1280 << "image_height" << 960;
    fs << "camera_matrix" << cv::Mat(cv::Matx33d(1600, 0, 639.5, 0, 1600, 479.5, 0, 0, 1));
    fs << "distortion_coefficients" << cv::Mat(cv::Matx<double, 1, 5>(0.1, -0.2, 0, 0, 0.05));
  }
  const uwar::pose::Calibration c = uwar::pose::load_calibration(xml);
  EXPECT_EQ(c.width, 1280);
  const uwar::pose::Calibration s = c.scaled_to(640, 480);
  EXPECT_DOUBLE_EQ(s.fx(), 800);
  EXPECT_DOUBLE_EQ(s.fy(), 800);
  EXPECT_DOUBLE_EQ(s.cx(), 319.5);
  EXPECT_DOUBLE_EQ(s.cy(), 239.5);
  EXPECT_DOUBLE_EQ(s.distortion[4], 0.05);  // distortion is resolution-independent

  // The element scales it: a 640x480 stream with this 1280x960 file gives the exact poses.
  const auto marker = single_marker(7, 0.19);
  const cv::Vec3d r = rvec_of(25, -10, 0), t(0.05, 0, 1.4);
  std::vector<cv::Mat> frames = {render(marker, r, t, margin_quad(0.14, 0.14))};
  // The rendered frames have no distortion: write the same file without it.
  {
    cv::FileStorage fs(xml, cv::FileStorage::WRITE);
    fs << "image_width" << 1280 << "image_height" << 960;
    fs << "camera_matrix" << cv::Mat(cv::Matx33d(1600, 0, 639.5, 0, 1600, 479.5, 0, 0, 1));
    fs << "distortion_coefficients" << cv::Mat(cv::Matx<double, 1, 5>(0, 0, 0, 0, 0));
  }
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose calibration=" + xml +
                                " ! appsink name=sink", frames, bgr_caps());
  ASSERT_EQ(res.error, "");
  UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[0], NULL);
  const UwMarker *m = find_marker(meta, 7);
  ASSERT_TRUE(m && m->has_pose);
  EXPECT_DOUBLE_EQ(meta->camera_matrix[0], 800);
  EXPECT_LE(rotation_error_deg(cv::Vec3d(m->rvec), r), 1.0);
  EXPECT_LE(cv::norm(cv::Vec3d(m->tvec) - t) / cv::norm(t), 0.01);
  std::remove(xml.c_str());
}

TEST(PoseCalibration, BadFilesNameTheFileAndKey) {
  expect_error_names("/nonexistent/camera.yml", "cannot be opened");
  const std::string p = tmp_path("bad.yml");
  write_file(p, "%YAML:1.0\ncamera_matrix: [1, 2\n");
  expect_error_names(p, "line 2: the '[' opened on line 2 is not closed");
  write_file(p, "%YAML:1.0\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [0, 0, 0, 0, 0]\n");
  expect_error_names(p, "camera_matrix");
  write_file(p, "%YAML:1.0\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [0, 0, 320, 0, 500, 240, 0, 0, 1]\n"
                "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [0, 0, 0, 0, 0]\n");
  expect_error_names(p, "fx must be positive");
  // ROS dialect: missing key, malformed number, unclosed list, negative focal length.
  write_file(p, "image_width: 640\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [500, 0, 320, 0, 500, 240, 0, 0, 1]\n");
  expect_error_names(p, "distortion_coefficients");
  write_file(p, "camera_matrix:\n  data: [500, 0, 320, 0, abc, 240, 0, 0, 1]\ndistortion_coefficients:\n  data: [0,0,0,0,0]\n");
  expect_error_names(p, "line 2: camera_matrix: every entry must be a finite number ('abc' is not)");
  write_file(p, "camera_matrix:\n  data: [500, 0, 320,\ndistortion_coefficients:\n");
  expect_error_names(p, "line 3: expected ',' or ']' in the '[' opened on line 2");
  write_file(p, "camera_matrix:\n  data: [500, 0, 320,\n");
  expect_error_names(p, "the '[' opened on line 2 is not closed");
  write_file(p, "camera_matrix:\n  data: [500, 0, 320, 0, -5, 240, 0, 0, 1]\ndistortion_coefficients:\n  data: [0,0,0,0,0]\n");
  expect_error_names(p, "fy must be positive");
  std::remove(p.c_str());
}

TEST(PoseCalibration, ElementRefusesToStartWithoutCalibration) {
  const cv::Mat frame(kH, kW, CV_8UC3, cv::Scalar(128, 128, 128));
  auto none = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose");
  EXPECT_NE(none.error.find("no camera calibration"), std::string::npos) << none.error;
  EXPECT_TRUE(none.buffers.empty());
  auto missing = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose calibration=/nonexistent/cam.yml");
  EXPECT_NE(missing.error.find("/nonexistent/cam.yml"), std::string::npos) << missing.error;
  auto bad_board = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose approximate-fov=60 board=baiea");
  EXPECT_NE(bad_board.error.find("baiea"), std::string::npos) << bad_board.error;
  auto bad_dist = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose fx=500 fy=500 distortion=\"<0.1,zz>\"");
  EXPECT_NE(bad_dist.error.find("zz"), std::string::npos) << bad_dist.error;
  auto long_dist = uwtest::run_on_image(frame, "BGR", kDetect +
      " ! uwpose fx=500 fy=500 distortion=\"<0.1, 0.0, 0.0, 0.0, 0.0, 0.2>\"");
  EXPECT_NE(long_dist.error.find("at most 5"), std::string::npos) << long_dist.error;
  auto no_board_file = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose fx=500 fy=500 board=file");
  EXPECT_NE(no_board_file.error.find("board-file"), std::string::npos) << no_board_file.error;
  // approximate-fov alone starts (with a warning) and gives poses.
  auto fov = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose approximate-fov=60");
  EXPECT_EQ(fov.error, "");
  EXPECT_EQ(fov.buffers.size(), 1u);
}

TEST(PoseMessages, MessageCarriesPosesAndBoards) {
  const uwar::pose::Board board = uwar::pose::preset_board("baiae");
  const cv::Vec3d r = rvec_of(30, 0, 0), t(0, 0, 2.2);
  std::vector<cv::Mat> frames = {render(board_markers(board), r, t, margin_quad(0.38, 0.38)),
                                 cv::Mat(kH, kW, CV_8UC3, cv::Scalar(90, 110, 60))};
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose name=pose post-messages=true "
                                + kCamProps + " board=baiae ! appsink name=sink", frames, bgr_caps());
  ASSERT_EQ(res.error, "");
  std::vector<const GstStructure *> msgs;
  for (const GstStructure *s : res.messages)
    if (gst_structure_has_name(s, "uw-markers") && gst_structure_has_field(s, "boards")) msgs.push_back(s);
  ASSERT_EQ(msgs.size(), 2u) << "one uwpose message per frame, each with a boards list";
  const GValue *boards = gst_structure_get_value(msgs[0], "boards");
  ASSERT_EQ(gst_value_list_get_size(boards), 1u);
  const GstStructure *b = gst_value_get_structure(gst_value_list_get_value(boards, 0));
  int n = 0;
  gst_structure_get_int(b, "markers", &n);
  EXPECT_EQ(n, 9);
  const GValue *tv = gst_structure_get_value(b, "tvec");
  EXPECT_NEAR(g_value_get_double(gst_value_array_get_value(tv, 2)), 2.2, 0.022);
  const GValue *markers = gst_structure_get_value(msgs[0], "markers");
  const GstStructure *m0 = gst_value_get_structure(gst_value_list_get_value(markers, 0));
  EXPECT_TRUE(gst_structure_has_field(m0, "rvec"));
  EXPECT_TRUE(gst_structure_has_field(m0, "reprojection-error"));
  EXPECT_EQ(gst_value_list_get_size(gst_structure_get_value(msgs[1], "boards")), 0u);
}

// ---------------------------------------------------------------- overlay

namespace {
const std::vector<std::pair<cv::Vec3d, cv::Vec3d>> kOverlayPose = {{rvec_of(-45, 0, 10), {0.0, 0.1, 2.0}}};

cv::Mat board_frame() {
  const uwar::pose::Board board = uwar::pose::preset_board("baiae");
  return render(board_markers(board), kOverlayPose[0].first, kOverlayPose[0].second, margin_quad(0.38, 0.38));
}

std::string overlay_chain(const std::string &overlay_props = "") {
  return kDetect + " ! uwpose " + kCamProps + " board=baiae ! uwoverlay " + overlay_props;
}
}  // namespace

TEST(Overlay, ModelIsDrawnWhereTheProjectionSays) {
  const cv::Mat in = board_frame();
  auto res = uwtest::run_on_image(in, "BGR", overlay_chain());
  ASSERT_EQ(res.error, "");
  ASSERT_EQ(res.buffers.size(), 1u);
  const cv::Mat out = buffer_to_bgr(res.buffers[0]);
  UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[0], NULL);
  ASSERT_EQ(meta->boards->len, 1u);
  const UwBoardPose &b = g_array_index(meta->boards, UwBoardPose, 0);
  uwar::pose::Calibration cam;
  cam.camera_matrix = kK;
  uwar::render::SceneDrawer drawer;
  uwar::render::Model villa = uwar::render::default_villa();
  drawer.set_model(villa, 1.0, {0, 0, 0}, {0, 0, 0});
  // Face centroids: whichever face ends up in front there, the model covers that pixel.
  std::vector<cv::Point2f> vpx;
  drawer.project_model(cam, cv::Vec3d(b.rvec), cv::Vec3d(b.tvec), vpx);
  int checked = 0, changed = 0;
  cv::Mat model_mask(out.size(), CV_8U, cv::Scalar(0));
  for (const auto &f : villa.faces) {
    cv::Point2f c(0, 0);
    std::vector<cv::Point> poly;
    for (int v : f.vertices) {
      c += vpx[v];
      poly.emplace_back(cvRound(vpx[v].x), cvRound(vpx[v].y));
    }
    cv::fillConvexPoly(model_mask, poly, cv::Scalar(255));
    c /= (float) f.vertices.size();
    if (c.x < 2 || c.y < 2 || c.x > kW - 3 || c.y > kH - 3) continue;
    ++checked;
    const cv::Vec3b a = in.at<cv::Vec3b>(cvRound(c.y), cvRound(c.x)), o = out.at<cv::Vec3b>(cvRound(c.y), cvRound(c.x));
    if (cv::norm(cv::Vec3d(a[0], a[1], a[2]) - cv::Vec3d(o[0], o[1], o[2])) > 20) ++changed;
  }
  ASSERT_GT(checked, 50);
  EXPECT_GE(changed, checked * 95 / 100) << changed << " of " << checked << " face centroids changed colour";
  // The pose used is the true one, so the model sits where the true projection puts it.
  EXPECT_LT(rotation_error_deg(cv::Vec3d(b.rvec), kOverlayPose[0].first), 1.0);
  // Far from the model, the markers, their axes and labels, nothing changed.
  cv::dilate(model_mask, model_mask, cv::Mat(), cv::Point(-1, -1), 3);
  const cv::Rect corner(0, kH - 60, 120, 60);  // bottom-left, off the board at this pose
  ASSERT_EQ(cv::countNonZero(model_mask(corner)), 0);
  cv::Mat diff;
  cv::absdiff(in(corner), out(corner), diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);

  if (const char *dir = std::getenv("UWAR_DOC_IMAGES")) {  // docs/img/overlay.png
    cv::imwrite(std::string(dir) + "/overlay.png", out, {cv::IMWRITE_PNG_COMPRESSION, 9});
  }
}

TEST(Overlay, EveryFormatDrawsTheSamePicture) {
  const cv::Mat in = board_frame();
  auto run = [&](const std::string &fmt) {
    auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! video/x-raw,format=" + fmt + " ! " + overlay_chain() +
                                  " ! videoconvert ! video/x-raw,format=BGR ! appsink name=sink", {in}, bgr_caps());
    EXPECT_EQ(res.error, "") << fmt;
    return res.buffers.empty() ? cv::Mat() : buffer_to_bgr(res.buffers[0]);
  };
  const cv::Mat ref = run("BGR");
  ASSERT_FALSE(ref.empty());
  if (std::getenv("UWAR_DEBUG_DIR")) cv::imwrite(std::string(std::getenv("UWAR_DEBUG_DIR")) + "/fmt_ref.png", ref);
  cv::Mat drawn;
  cv::absdiff(ref, in, drawn);
  ASSERT_GT(cv::countNonZero(drawn.reshape(1) > 40), 5000) << "the reference draws nothing";
  // The BGR picture as a 4:2:0 stream can carry it: what the YUV formats are compared with.
  auto subsampled = [&](const std::string &fmt) {
    auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! video/x-raw,format=" + fmt +
                                  " ! videoconvert ! video/x-raw,format=BGR ! appsink name=sink", {ref}, bgr_caps());
    return buffer_to_bgr(res.buffers.at(0));
  };
  for (const std::string fmt : {"RGB", "BGRx", "RGBA", "xBGR", "I420", "YV12", "NV12", "NV21"}) {
    const cv::Mat out = run(fmt);
    ASSERT_FALSE(out.empty()) << fmt;
    if (std::getenv("UWAR_DEBUG_DIR")) cv::imwrite(std::string(std::getenv("UWAR_DEBUG_DIR")) + "/fmt_" + fmt + ".png", out);
    const bool packed = fmt != "I420" && fmt != "YV12" && fmt != "NV12" && fmt != "NV21";
    if (packed) {
      cv::Mat d;
      cv::absdiff(out, ref, d);
      EXPECT_EQ(cv::countNonZero(d.reshape(1)), 0) << fmt << ": packed formats draw bit-identically";
      continue;
    }
    const cv::Mat expected = subsampled(fmt);
    cv::Mat d, gray_out, gray_exp, dg;
    cv::absdiff(out, expected, d);
    cv::cvtColor(out, gray_out, cv::COLOR_BGR2GRAY);
    cv::cvtColor(expected, gray_exp, cv::COLOR_BGR2GRAY);
    cv::absdiff(gray_out, gray_exp, dg);
    const double mean = cv::mean(d.reshape(1))[0], luma_mean = cv::mean(dg)[0];
    const double big = (double) cv::countNonZero(d.reshape(1) > 64) / (double) (d.total() * 3);
    std::printf("overlay %s vs BGR through %s: mean abs diff %.2f (luma %.2f), %.3f %% of samples off by > 64\n",
                fmt.c_str(), fmt.c_str(), mean, luma_mean, 100 * big);
    EXPECT_LT(mean, 2.0) << fmt;
    EXPECT_LT(luma_mean, 1.5) << fmt;
    EXPECT_LT(big, 0.005) << fmt;
  }
}

TEST(Overlay, NoMarkersPassesThroughBitExact) {
  cv::Mat frame(kH, kW, CV_8UC3);
  cv::RNG(3).fill(frame, cv::RNG::UNIFORM, 0, 256);
  for (const std::string fmt : {"BGR", "RGBx", "I420", "NV12"}) {
    auto plain = uwtest::run_on_image(frame, fmt, "");
    auto drawn = uwtest::run_on_image(frame, fmt, kDetect + " ! uwpose " + kCamProps + " ! uwoverlay show-truth=true");
    ASSERT_EQ(drawn.error, "") << fmt;
    ASSERT_EQ(plain.buffers.size(), 1u);
    ASSERT_EQ(drawn.buffers.size(), 1u);
    ASSERT_TRUE(uwtest::markers_of(drawn.buffers[0]).empty());
    GstMapInfo a, b;
    gst_buffer_map(plain.buffers[0], &a, GST_MAP_READ);
    gst_buffer_map(drawn.buffers[0], &b, GST_MAP_READ);
    ASSERT_EQ(a.size, b.size);
    EXPECT_EQ(memcmp(a.data, b.data, a.size), 0) << fmt << ": a frame without markers was changed";
    gst_buffer_unmap(plain.buffers[0], &a);
    gst_buffer_unmap(drawn.buffers[0], &b);
  }
}

TEST(Overlay, ObjModelAndItsErrors) {
  // A 0.2 m cube from a file, lifted 0.1 m: drawn over the board's centre.
  const std::string obj = tmp_path("cube.obj");
  write_file(obj, "# cube\nv -0.1 -0.1 0\nv 0.1 -0.1 0\nv 0.1 0.1 0\nv -0.1 0.1 0\n"
                  "v -0.1 -0.1 0.2\nv 0.1 -0.1 0.2\nv 0.1 0.1 0.2\nv -0.1 0.1 0.2\n"
                  "vn 0 0 1\ns off\nf 1 4 3 2\nf 5//1 6//1 7//1 8//1\nf 1/1 2/1 6/1 5/1\nf 2 3 7 6\nf 3 4 8 7\nf -4 -8 -5 -1\n");
  const cv::Mat in = board_frame();
  auto res = uwtest::run_on_image(in, "BGR", overlay_chain("model-location=" + obj + " show-axes=false show-outlines=false"));
  ASSERT_EQ(res.error, "");
  const cv::Mat out = buffer_to_bgr(res.buffers[0]);
  const auto centre = project({cv::Point3f(0, 0, 0.2f)}, kOverlayPose[0].first, kOverlayPose[0].second, kK)[0];
  const cv::Vec3b a = in.at<cv::Vec3b>(cvRound(centre.y), cvRound(centre.x)), o = out.at<cv::Vec3b>(cvRound(centre.y), cvRound(centre.x));
  EXPECT_GT(cv::norm(cv::Vec3d(a[0], a[1], a[2]) - cv::Vec3d(o[0], o[1], o[2])), 20);

  auto missing = uwtest::run_on_image(in, "BGR", overlay_chain("model-location=/nonexistent/villa.obj"));
  EXPECT_NE(missing.error.find("/nonexistent/villa.obj"), std::string::npos) << missing.error;
  write_file(obj, "v 0 0 0\nv 1 0 0\nv 1 1 oops\nf 1 2 3\n");
  auto bad = uwtest::run_on_image(in, "BGR", overlay_chain("model-location=" + obj));
  EXPECT_NE(bad.error.find(obj), std::string::npos) << bad.error;
  EXPECT_NE(bad.error.find("line 3"), std::string::npos) << bad.error;
  write_file(obj, "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
  auto range = uwtest::run_on_image(in, "BGR", overlay_chain("model-location=" + obj));
  EXPECT_NE(range.error.find("line 3"), std::string::npos) << range.error;
  auto bad_offset = uwtest::run_on_image(in, "BGR", overlay_chain("model-offset=\"<1.0, 2.0>\""));
  EXPECT_NE(bad_offset.error.find("model-offset must be three finite numbers"), std::string::npos) << bad_offset.error;
  std::remove(obj.c_str());
}

TEST(Overlay, WritesAPlayableMp4) {
  const uwar::pose::Board board = uwar::pose::preset_board("baiae");
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 12; ++i)
    frames.push_back(render(board_markers(board), rvec_of(35, 2.0 * i - 10, 5), {0.02 * i - 0.1, 0.05, 2.1},
                            margin_quad(0.38, 0.38)));
  const std::string mp4 = tmp_path("overlay.mp4");
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + overlay_chain("show-status=true") +
                                " ! videoconvert ! avenc_mpeg4 bitrate=2000000 ! mp4mux ! filesink location=" + mp4,
                                frames, bgr_caps());
  ASSERT_EQ(res.error, "");
  // qtdemux ! avdec_mpeg4 rather than decodebin: mpeg4videoparse (which decodebin plugs)
  // drops one frame of such a short stream, also for videotestsrc.
  auto back = uwtest::run_launch("filesrc location=" + mp4 + " ! qtdemux ! avdec_mpeg4 ! videoconvert ! "
                                 "video/x-raw,format=BGR ! appsink name=sink");
  ASSERT_EQ(back.error, "");
  EXPECT_EQ(back.buffers.size(), frames.size());
  std::remove(mp4.c_str());
}

// ---------------------------------------------------------------- calibrations that make no sense

namespace {

bool finite_pose(const UwMarker *m) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(m->rvec[k]) || !std::isfinite(m->tvec[k])) return false;
  return std::isfinite(m->reprojection_error);
}

std::string calibration_yaml(double f, double cx, double cy, int w, int h) {
  std::ostringstream o;
  o.precision(17);
  o << "image_width: " << w << "\nimage_height: " << h << "\ncamera_matrix: {rows: 3, cols: 3, data: [" << f
    << ", 0, " << cx << ", 0, " << f << ", " << cy << ", 0, 0, 1]}\ndistortion_coefficients: [0, 0, 0, 0, 0]\n";
  return o.str();
}

}  // namespace

TEST(PoseCalibration, ATinyFocalLengthGivesNoPoseNeverANaNPose) {
  // Before: fx = 1e-300 gave has_pose true with NaN rvec/tvec (NaN passes "z <= 0: behind").
  const auto marker = single_marker(7, 0.19);
  const cv::Vec3d r = rvec_of(20, 10, 0), t(0.02, -0.01, 1.2);
  const std::vector<cv::Mat> frames = {render(marker, r, t, margin_quad(0.14, 0.14))};
  const std::string file = tmp_path("tiny-f.yml");
  write_file(file, calibration_yaml(1e-300, 319.5, 239.5, kW, kH));
  for (const std::string &cam : {std::string("fx=1e-300 fy=1e-300 cx=319.5 cy=239.5"), "calibration=" + file}) {
    auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose " + cam +
                                  " marker-length=0.19 board=baiae ! appsink name=sink", frames, bgr_caps());
    ASSERT_EQ(res.error, "") << cam;
    ASSERT_EQ(res.buffers.size(), 1u);
    UwMarkerMeta *meta = uw_buffer_get_marker_meta(res.buffers[0], NULL);
    const UwMarker *m = find_marker(meta, 7);
    ASSERT_NE(m, nullptr) << "test setup: marker not detected";
    EXPECT_TRUE(!m->has_pose || finite_pose(m)) << cam << ": a pose with non-finite values was reported";
    for (guint i = 0; meta->boards && i < meta->boards->len; ++i) {
      const UwBoardPose &b = g_array_index(meta->boards, UwBoardPose, i);
      for (int k = 0; k < 3; ++k) EXPECT_TRUE(std::isfinite(b.rvec[k]) && std::isfinite(b.tvec[k])) << cam;
    }
  }
  // The same in uwar-core: every pose the estimator reports ok is finite.
  uwar::pose::PoseSettings ps;
  ps.marker_length = 0.19;
  uwar::pose::PoseEstimator est(ps);
  uwar::pose::Calibration cal;
  cal.camera_matrix = cv::Matx33d(1e-300, 0, 319.5, 0, 1e-300, 239.5, 0, 0, 1);
  const auto px = project(std::vector<cv::Point3f>(marker[0].corners.begin(), marker[0].corners.end()), r, t, kK);
  uwar::pose::PoseInput in;
  in.id = 7;
  in.family = "DICT_6X6_50";
  for (int k = 0; k < 4; ++k) in.corners[k] = px[k];
  std::vector<uwar::pose::MarkerPose> poses;
  std::vector<uwar::pose::BoardPose> boards;
  est.estimate({in}, cal, poses, boards);
  ASSERT_EQ(poses.size(), 1u);
  if (poses[0].ok) {
    for (int k = 0; k < 3; ++k) EXPECT_TRUE(std::isfinite(poses[0].rvec[k]) && std::isfinite(poses[0].tvec[k]));
  }
  std::remove(file.c_str());
}

TEST(PoseCalibration, ACalibrationForAFarOtherImageSizeIsAWarning) {
  // Before: a calibration for 1x1 was scaled x640 without a word.
  const auto marker = single_marker(7, 0.19);
  const std::vector<cv::Mat> frames = {render(marker, rvec_of(20, 10, 0), cv::Vec3d(0, 0, 1.2), margin_quad(0.14, 0.14))};
  const std::string file = tmp_path("size.yml");
  auto warnings_for = [&](const std::string &yaml) {
    write_file(file, yaml);
    auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! " + kDetect + " ! uwpose calibration=" + file +
                                  " marker-length=0.19 ! appsink name=sink", frames, bgr_caps());
    EXPECT_EQ(res.error, "");
    std::string all;
    for (const auto &w : res.warnings) all += w + "\n";
    return all;
  };
  std::string w = warnings_for(calibration_yaml(1.25, 0, 0, 1, 1));
  EXPECT_NE(w.find("the calibration is for 1x1 images but the frames are 640x480"), std::string::npos) << w;
  w = warnings_for(calibration_yaml(800, 319.5, 239.5, 640, 240));  // another aspect ratio
  EXPECT_NE(w.find("is for 640x240 images"), std::string::npos) << w;
  // Scaled by 2, same aspect: a usual case, no warning. The frame's own size: none.
  EXPECT_EQ(warnings_for(calibration_yaml(1600, 639.5, 479.5, 1280, 960)), "");
  EXPECT_EQ(warnings_for(calibration_yaml(800, 319.5, 239.5, 640, 480)), "");
  std::remove(file.c_str());
}

TEST(PoseCalibration, DevicesAndFifosAreRefusedAtStartNotReadForever) {
  // Before: calibration=/dev/zero grew to 2 GB and aborted on std::bad_alloc; a FIFO blocked.
  const cv::Mat frame(kH, kW, CV_8UC3, cv::Scalar(128, 128, 128));
  const std::string fifo = tmp_path("cam.fifo");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  for (const std::string &p : {std::string("/dev/zero"), std::string("/dev/urandom"), fifo}) {
    auto res = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose calibration=" + p);
    EXPECT_NE(res.error.find("not a regular file"), std::string::npos) << p << ": " << res.error;
    EXPECT_NE(res.error.find(p), std::string::npos) << res.error;
    auto board = uwtest::run_on_image(frame, "BGR", kDetect + " ! uwpose fx=500 fy=500 board=file board-file=" + p);
    EXPECT_NE(board.error.find("not a regular file"), std::string::npos) << p << ": " << board.error;
    auto model = uwtest::run_on_image(frame, "BGR", "uwoverlay model-location=" + p);
    EXPECT_NE(model.error.find("not a regular file"), std::string::npos) << p << ": " << model.error;
  }
  std::remove(fifo.c_str());
}

// ---------------------------------------------------------------- temporal filter

namespace {

double angle_between(const cv::Vec3d &a, const cv::Vec3d &b) {
  cv::Matx33d ra, rb;
  cv::Rodrigues(a, ra);
  cv::Rodrigues(b, rb);
  return std::acos(std::clamp((cv::trace(ra.t() * rb) - 1) / 2, -1.0, 1.0));
}

cv::Vec3d compose(const cv::Vec3d &a, const cv::Vec3d &b) {
  cv::Matx33d ra, rb;
  cv::Rodrigues(a, ra);
  cv::Rodrigues(b, rb);
  cv::Vec3d r;
  cv::Rodrigues(ra * rb, r);
  return r;
}

// A trajectory of camera poses of a board (rvec, tvec per frame at 30 fps) measured with
// noise (rotation sigma_deg per axis, translation sigma_rel of the distance), run through
// the filter (or not). Returns the outputs.
struct Traj {
  std::vector<cv::Vec3d> r, t;
};

Traj run_filter(const Traj &truth, double sigma_deg, double sigma_rel, bool filtered, unsigned seed,
                const uwar::pose::PoseFilterParams &p = {}) {
  cv::RNG rng(seed);
  uwar::pose::PoseFilter f(p);
  Traj out;
  for (size_t i = 0; i < truth.r.size(); ++i) {
    const double s = sigma_deg * CV_PI / 180;
    cv::Vec3d r = compose(truth.r[i], cv::Vec3d(rng.gaussian(s), rng.gaussian(s), rng.gaussian(s)));
    const double d = cv::norm(truth.t[i]) * sigma_rel;
    cv::Vec3d t = truth.t[i] + cv::Vec3d(rng.gaussian(d), rng.gaussian(d), rng.gaussian(d));
    if (filtered) f.filter(i / 30.0, r, t);
    out.r.push_back(r);
    out.t.push_back(t);
  }
  return out;
}

// The jitter as uwcountsink measures it: RMS of the frame-to-frame rotation of the estimate
// against the truth's (degrees); and the same of the translation relative to the distance.
void jitter(const Traj &est, const Traj &truth, double *rot_deg, double *trans_rel) {
  double sr = 0, st = 0;
  for (size_t i = 1; i < est.r.size(); ++i) {
    cv::Matx33d e0, e1, t0, t1;
    cv::Rodrigues(est.r[i - 1], e0);
    cv::Rodrigues(est.r[i], e1);
    cv::Rodrigues(truth.r[i - 1], t0);
    cv::Rodrigues(truth.r[i], t1);
    const cv::Matx33d d = (e1 * e0.t()).t() * (t1 * t0.t());
    const double a = std::acos(std::clamp((cv::trace(d) - 1) / 2, -1.0, 1.0)) * 180 / CV_PI;
    sr += a * a;
    const double dt = cv::norm((est.t[i] - est.t[i - 1]) - (truth.t[i] - truth.t[i - 1])) / cv::norm(truth.t[i]);
    st += dt * dt;
  }
  *rot_deg = std::sqrt(sr / (est.r.size() - 1));
  *trans_rel = std::sqrt(st / (est.r.size() - 1));
}

// The delay (frames, in steps of 0.05) that best aligns the estimate with the truth from
// frame `from` on: the truth interpolated at frame i - lag. Rotation and translation apart.
void lag_frames(const Traj &est, const Traj &truth, size_t from, double *rot_lag, double *trans_lag) {
  double best_r = 1e300, best_t = 1e300;
  for (double lag = 0; lag <= 4.0001; lag += 0.05) {
    double er = 0, et = 0;
    for (size_t i = from; i < est.r.size(); ++i) {
      const double x = i - lag;
      const size_t i0 = (size_t) std::floor(x);
      const double w = x - i0;
      // (A constant-rate motion: interpolating rvec and tvec linearly is exact enough.)
      const cv::Vec3d r = truth.r[i0] * (1 - w) + truth.r[i0 + 1] * w;
      const cv::Vec3d t = truth.t[i0] * (1 - w) + truth.t[i0 + 1] * w;
      const double a = angle_between(est.r[i], r);
      er += a * a;
      et += cv::norm(est.t[i] - t) * cv::norm(est.t[i] - t);
    }
    if (er < best_r) best_r = er, *rot_lag = lag;
    if (et < best_t) best_t = et, *trans_lag = lag;
  }
}

// The board 2 m ahead, facing the camera at an angle.
const cv::Vec3d kR0(2.6, 0.2, -0.3), kT0(0.1, -0.05, 2.0);

// The approach both filters must follow: 60 frames at 1 m/s from 3 m to 1 m, no rotation.
Traj fast_approach() {
  Traj approach;
  for (int i = 0; i < 60; ++i) {
    approach.r.push_back(kR0);
    approach.t.push_back(cv::Vec3d(0.1, -0.05, 3.0 - 1.0 * i / 30.0));
  }
  return approach;
}

// The largest distance error of est against truth from frame `from` on, relative to the distance.
double worst_distance_error(const Traj &est, const Traj &truth, size_t from) {
  double worst = 0;
  for (size_t i = from; i < est.t.size(); ++i)
    worst = std::max(worst, std::abs(cv::norm(est.t[i]) - cv::norm(truth.t[i])) / cv::norm(truth.t[i]));
  return worst;
}

// A real motion of 10 degrees and 5 cm at frame 30 of 60 (below the jump thresholds, which
// restart the filters).
Traj small_step() {
  Traj step;
  for (int i = 0; i < 60; ++i) {
    const bool after = i >= 30;
    step.r.push_back(compose(cv::Vec3d(0, after ? 10 * CV_PI / 180 : 0, 0), kR0));
    step.t.push_back(kT0 + cv::Vec3d(after ? 0.05 : 0, 0, 0));
  }
  return step;
}

// The delay of the response to small_step(): over the frames after it, the sum of the share of
// the step not yet made, in rotation and in translation (frames).
void step_delay(const Traj &est, const Traj &step, double *rot_frames, double *trans_frames) {
  *rot_frames = *trans_frames = 0;
  for (int i = 30; i < 60; ++i) {
    *rot_frames += angle_between(est.r[i], step.r[i]) / (10 * CV_PI / 180);
    *trans_frames += cv::norm(est.t[i] - step.t[i]) / 0.05;
  }
}

}  // namespace

TEST(PoseFilter, AtLeastHalvesTheJitterOfAStillView) {
  Traj still;
  for (int i = 0; i < 300; ++i) still.r.push_back(kR0), still.t.push_back(kT0);
  double raw_r, raw_t, f_r, f_t;
  jitter(run_filter(still, 0.5, 0.003, false, 7), still, &raw_r, &raw_t);
  jitter(run_filter(still, 0.5, 0.003, true, 7), still, &f_r, &f_t);
  std::printf("still view: rotation jitter %.3f -> %.3f deg, translation jitter %.5f -> %.5f of the distance\n",
              raw_r, f_r, raw_t, f_t);
  RecordProperty("jitter_raw_deg", std::to_string(raw_r));
  RecordProperty("jitter_filtered_deg", std::to_string(f_r));
  EXPECT_LE(f_r, 0.5 * raw_r);
  EXPECT_LE(f_t, 0.5 * raw_t);
}

TEST(PoseFilter, FollowsARotationAndAnApproachWithAtMostOneFrameOfLag) {
  // 30 deg/s about the vertical while approaching at 0.5 m/s from 3 m (a diver's speed).
  Traj ramp;
  for (int i = 0; i < 120; ++i) {
    ramp.r.push_back(compose(cv::Vec3d(0, CV_PI / 6 * i / 30.0, 0), kR0));
    ramp.t.push_back(cv::Vec3d(0.1, -0.05, 3.0 - 0.5 * i / 30.0));
  }
  for (double sigma : {0.0, 0.5}) {
    double lag_r = 9, lag_t = 9, lag_rr = 9, lag_rt = 9;
    lag_frames(run_filter(ramp, sigma, sigma * 0.006, true, 3), ramp, 15, &lag_r, &lag_t);
    lag_frames(run_filter(ramp, sigma, sigma * 0.006, false, 3), ramp, 15, &lag_rr, &lag_rt);
    std::printf("ramp, noise %.1f deg: lag %.2f frames (rotation), %.2f (translation); unfiltered %.2f, %.2f\n",
                sigma, lag_r, lag_t, lag_rr, lag_rt);
    EXPECT_LE(lag_r, 1.0) << "noise " << sigma;
    EXPECT_LE(lag_t, 1.0) << "noise " << sigma;
  }
}

// env1's approach (10 s of its path): with the filter on, AR availability fell from 1.000 to
// 0.937, the filtered distance lagging beyond 2 % of the truth's (here 0.52-0.66 % behind
// at 1 m/s). The translation is now blended from where its filtered speed carries it.
TEST(PoseFilter, FollowsAFastApproachWithinHalfAPercentOfTheDistance) {
  const Traj approach = fast_approach();
  for (double sigma : {0.0, 0.5}) {
    const Traj out = run_filter(approach, sigma, sigma * 0.003, true, 5);
    const double worst = worst_distance_error(out, approach, 15);
    std::printf("approach at 1 m/s, noise %.1f: worst distance error %.4f of the distance\n", sigma, worst);
    EXPECT_LT(worst, 0.005) << "noise " << sigma;
  }
}

TEST(PoseFilter, FollowsAStepWithinOneFrame) {
  // small_step(): the delay of the response is at most one frame.
  const Traj step = small_step();
  const Traj out = run_filter(step, 0, 0, true, 1);
  double delay_r, delay_t;
  step_delay(out, step, &delay_r, &delay_t);
  std::printf("step: delay %.2f frames (rotation), %.2f (translation)\n", delay_r, delay_t);
  EXPECT_LE(delay_r, 1.0);
  EXPECT_LE(delay_t, 1.0);
  // Still after the step: nothing left over.
  EXPECT_LT(angle_between(out.r[59], step.r[59]), 1e-3);
}

// ---------------------------------------------------------------- Kalman filter (covariance-weighted)

namespace {

// The same trajectories through uwar::pose::PoseKalman, each measurement given the
// information of its noise (isotropic here: sigma_deg per rotation axis, sigma_rel of the
// distance per translation axis; a floor stands for a noiseless measurement).
Traj run_kalman(const Traj &truth, double sigma_deg, double sigma_rel, unsigned seed,
                const uwar::pose::PoseKalmanParams &p = {}) {
  cv::RNG rng(seed);
  uwar::pose::PoseKalman f(p);
  const double sr = std::max(sigma_deg, 0.05) * CV_PI / 180, st = std::max(sigma_rel, 0.0005);
  cv::Matx66d info = cv::Matx66d::zeros();
  for (int k = 0; k < 3; ++k) info(k, k) = 1 / (sr * sr), info(k + 3, k + 3) = 1 / (st * st);
  Traj out;
  for (size_t i = 0; i < truth.r.size(); ++i) {
    const double s = sigma_deg * CV_PI / 180;
    cv::Vec3d r = compose(truth.r[i], cv::Vec3d(rng.gaussian(s), rng.gaussian(s), rng.gaussian(s)));
    const double d = cv::norm(truth.t[i]) * sigma_rel;
    cv::Vec3d t = truth.t[i] + cv::Vec3d(rng.gaussian(d), rng.gaussian(d), rng.gaussian(d));
    f.filter(i / 30.0, r, t, info);
    out.r.push_back(r);
    out.t.push_back(t);
  }
  return out;
}

}  // namespace

// At its defaults the rotation's process noise adapts (PoseKalmanParams::rotation_noise_min):
// a still view lowers it to a still camera's and the jitter is at least halved. (The fixed
// noise of 1 rad^2/s^3 before, which followed env4's shaking hand, smoothed it to 0.60x.)
TEST(PoseKalman, AtItsDefaultsAtLeastHalvesTheJitterOfAStillView) {
  Traj still;
  for (int i = 0; i < 300; ++i) still.r.push_back(kR0), still.t.push_back(kT0);
  double raw_r, raw_t, f_r, f_t;
  jitter(run_filter(still, 0.5, 0.003, false, 7), still, &raw_r, &raw_t);
  jitter(run_kalman(still, 0.5, 0.003, 7), still, &f_r, &f_t);
  std::printf("kalman, still view: rotation jitter %.3f -> %.3f deg, translation %.5f -> %.5f of the distance\n",
              raw_r, f_r, raw_t, f_t);
  EXPECT_LE(f_r, 0.5 * raw_r);
  EXPECT_LE(f_t, 0.5 * raw_t);
}

// A hand's shake (env4: ~15 deg/s): two sines about the in-plane axes, 2 and 1.3 Hz, 1.2 and
// 1.5 deg, noise 0.5 deg. The adaptive noise rises with the innovations: the filter follows
// within a frame and the error is no larger than unfiltered.
TEST(PoseKalman, AtItsDefaultsFollowsAShakingHandWithinOneFrame) {
  Traj shake;
  const double d = CV_PI / 180;
  for (int i = 0; i < 150; ++i) {
    const double t = i / 30.0;
    shake.r.push_back(compose(cv::Vec3d(1.2 * d * std::sin(2 * CV_PI * 2 * t), 1.5 * d * std::sin(2 * CV_PI * 1.3 * t + 1), 0), kR0));
    shake.t.push_back(kT0);
  }
  double lag_r = 9, lag_t = 9, raw_r, raw_t, f_r, f_t;
  const Traj out = run_kalman(shake, 0.5, 0.003, 11);
  lag_frames(out, shake, 15, &lag_r, &lag_t);
  jitter(run_filter(shake, 0.5, 0.003, false, 11), shake, &raw_r, &raw_t);
  jitter(out, shake, &f_r, &f_t);
  std::printf("kalman, shaking hand: lag %.2f frames; frame-to-frame rotation error %.3f -> %.3f deg\n", lag_r, raw_r,
              f_r);
  EXPECT_LE(lag_r, 1.0);
  EXPECT_LE(f_r, raw_r);
}

TEST(PoseKalman, FollowsARotationAndAnApproachWithAtMostOneFrameOfLag) {
  Traj ramp;
  for (int i = 0; i < 120; ++i) {
    ramp.r.push_back(compose(cv::Vec3d(0, CV_PI / 6 * i / 30.0, 0), kR0));
    ramp.t.push_back(cv::Vec3d(0.1, -0.05, 3.0 - 0.5 * i / 30.0));
  }
  for (double sigma : {0.0, 0.5}) {
    double lag_r = 9, lag_t = 9;
    lag_frames(run_kalman(ramp, sigma, sigma * 0.006, 3), ramp, 15, &lag_r, &lag_t);
    std::printf("kalman, ramp, noise %.1f deg: lag %.2f frames (rotation), %.2f (translation)\n", sigma, lag_r, lag_t);
    EXPECT_LE(lag_r, 1.0) << "noise " << sigma;
    EXPECT_LE(lag_t, 1.0) << "noise " << sigma;
  }
}

TEST(PoseKalman, FollowsAFastApproachWithinHalfAPercentOfTheDistance) {
  const Traj approach = fast_approach();
  for (double sigma : {0.0, 0.5}) {
    const Traj out = run_kalman(approach, sigma, sigma * 0.003, 5);
    const double worst = worst_distance_error(out, approach, 15);
    std::printf("kalman, approach at 1 m/s, noise %.1f: worst distance error %.4f of the distance\n", sigma, worst);
    EXPECT_LT(worst, 0.005) << "noise " << sigma;
  }
}

TEST(PoseKalman, FollowsAStepWithinOneFrame) {
  const Traj step = small_step();
  const Traj out = run_kalman(step, 0, 0, 1);
  double delay_r, delay_t;
  step_delay(out, step, &delay_r, &delay_t);
  std::printf("kalman, step: delay %.2f frames (rotation), %.2f (translation)\n", delay_r, delay_t);
  EXPECT_LE(delay_r, 1.0);
  EXPECT_LE(delay_t, 1.0);
  EXPECT_LT(angle_between(out.r[59], step.r[59]), 1e-3);
}

namespace {

// env4's still view in numbers: the sheet (3x2 markers of 7 cm) 2.2 m ahead, ~50 px markers
// on a 1920x1080 camera, its corners measured with noise sigma_px; the board pose through
// PoseEstimator with the given filter. Returns the board's poses, one per frame (the step:
// from frame 40 on the board is 3 cm further right and turned 4 degrees about the line of
// sight, the directions the corners pin).
Traj far_board_poses(uwar::pose::PoseFilterKind filter, double sigma_px, bool step, unsigned seed, Traj *truth) {
  uwar::pose::PoseSettings s;
  s.boards.push_back(uwar::pose::preset_board("sheet"));
  s.filter = filter;
  uwar::pose::PoseEstimator est(s);
  uwar::pose::Calibration cam;
  cam.camera_matrix = cv::Matx33d(1500, 0, 959.5, 0, 1500, 539.5, 0, 0, 1);
  cv::RNG rng(seed);
  Traj out;
  for (int i = 0; i < 120; ++i) {
    const bool after = step && i >= 40;
    const cv::Vec3d r = compose(cv::Vec3d(0, 0, after ? 4 * CV_PI / 180 : 0), cv::Vec3d(CV_PI * 0.93, 0.15, 0.05));
    const cv::Vec3d t(after ? 0.13 : 0.10, -0.05, 2.2);
    std::vector<uwar::pose::PoseInput> in;
    for (const auto &m : s.boards[0].markers) {
      uwar::pose::PoseInput p;
      p.id = m.first;
      const std::vector<cv::Point3f> c3(m.second.begin(), m.second.end());
      const auto px = project(c3, r, t, cam.camera_matrix);
      for (int k = 0; k < 4; ++k)
        p.corners[k] = px[k] + cv::Point2f((float) rng.gaussian(sigma_px), (float) rng.gaussian(sigma_px));
      in.push_back(p);
    }
    std::vector<uwar::pose::MarkerPose> poses;
    std::vector<uwar::pose::BoardPose> boards;
    est.estimate(in, cam, poses, boards, i / 30.0);
    EXPECT_EQ(boards.size(), 1u);
    if (boards.empty()) continue;
    out.r.push_back(boards[0].rvec);
    out.t.push_back(boards[0].tvec);
    truth->r.push_back(r);
    truth->t.push_back(t);
  }
  return out;
}

}  // namespace

// env4 (the sheet held still at ~2.2 m): the board's rotation swings by degrees from frame to
// frame about its in-plane axes, which its ~50 px corners hardly pin; the One-Euro filter,
// smoothing every direction alike, took 4.78 -> 4.02 degrees there. The Kalman filter weighs
// each direction by the pose's covariance from its corners.
TEST(PoseKalman, TheFilterHalvesAFarBoardsStillViewJitterAndFollowsAStepWithinOneFrame) {
  using uwar::pose::PoseFilterKind;
  Traj truth_raw, truth_k, truth_e;
  double raw_r, raw_t, k_r, k_t, e_r, e_t;
  jitter(far_board_poses(PoseFilterKind::none, 0.7, false, 11, &truth_raw), truth_raw, &raw_r, &raw_t);
  jitter(far_board_poses(PoseFilterKind::kalman, 0.7, false, 11, &truth_k), truth_k, &k_r, &k_t);
  jitter(far_board_poses(PoseFilterKind::one_euro, 0.7, false, 11, &truth_e), truth_e, &e_r, &e_t);
  std::printf("far board, still, 0.7 px corner noise: rotation jitter %.3f deg unfiltered, %.3f one-euro, %.3f "
              "kalman; translation %.5f, %.5f, %.5f\n", raw_r, e_r, k_r, raw_t, e_t, k_t);
  EXPECT_LE(k_r, 0.5 * raw_r);
  EXPECT_LE(k_t, 0.5 * raw_t);
  // A step in the directions the corners pin, noiseless corners: followed within a frame.
  Traj truth_s;
  const Traj out = far_board_poses(PoseFilterKind::kalman, 0.0, true, 1, &truth_s);
  double delay_r = 0, delay_t = 0;
  for (int i = 40; i < 120; ++i) {
    delay_r += angle_between(out.r[i], truth_s.r[i]) / (4 * CV_PI / 180);
    delay_t += cv::norm(out.t[i] - truth_s.t[i]) / 0.03;
  }
  std::printf("far board, step of 4 deg and 3 cm: delay %.2f frames (rotation), %.2f (translation)\n", delay_r,
              delay_t);
  EXPECT_LE(delay_r, 1.0);
  EXPECT_LE(delay_t, 1.0);
}

namespace {

// The Baiae board 5.7 m ahead (~60 px markers on a 1920x1080 camera, env2's first frames),
// of which only `visible` markers are measured, with corner noise sigma_px: is its pose
// reported, and how far off is it (degrees)?
bool far_board_reported(double max_sigma_deg, int visible, double sigma_px, unsigned seed, double *rot_err_deg,
                        double *sigma_deg) {
  uwar::pose::PoseSettings s;
  s.boards.push_back(uwar::pose::preset_board("baiae"));
  s.board_max_rotation_sigma = max_sigma_deg * CV_PI / 180;
  uwar::pose::PoseEstimator est(s);
  uwar::pose::Calibration cam;
  cam.camera_matrix = cv::Matx33d(1500, 0, 959.5, 0, 1500, 539.5, 0, 0, 1);
  const cv::Vec3d r(CV_PI * 0.95, 0.1, 0.05), t(0.2, -0.1, 5.7);
  cv::RNG rng(seed);
  std::vector<uwar::pose::PoseInput> in;
  for (const auto &m : s.boards[0].markers) {
    if ((int) in.size() == visible) break;
    uwar::pose::PoseInput p;
    p.id = m.first;
    const auto px = project(std::vector<cv::Point3f>(m.second.begin(), m.second.end()), r, t, cam.camera_matrix);
    for (int k = 0; k < 4; ++k)
      p.corners[k] = px[k] + cv::Point2f((float) rng.gaussian(sigma_px), (float) rng.gaussian(sigma_px));
    in.push_back(p);
  }
  std::vector<uwar::pose::MarkerPose> poses;
  std::vector<uwar::pose::BoardPose> boards;
  est.estimate(in, cam, poses, boards, 0);
  if (boards.empty()) return false;
  *rot_err_deg = angle_between(boards[0].rvec, r) * 180 / CV_PI;
  *sigma_deg = boards[0].rotation_sigma * 180 / CV_PI;
  return true;
}

}  // namespace

// env2 with uwaruco threshold-constant=2: the far board posed from one or two ~60 px markers
// was 6-35 degrees off in 11-18 frames (false-pose frames). Such a pose's own covariance
// mostly says its rotation is not pinned, and for one or two markers the distance between
// the two solutions of an ambiguity nothing resolves counts too: it is not reported; the
// whole board at that distance is.
TEST(PoseBoards, AFarBoardPosedFromOneOrTwoSmallMarkersIsNotReportedWhenItsRotationIsNotPinned) {
  for (int visible : {1, 2, 9}) {
    int reported_off = 0, false_off = 0, reported_on = 0, false_on = 0;
    double worst_on = 0;
    for (unsigned seed = 1; seed <= 40; ++seed) {
      double err = 0, sigma = 0;
      if (far_board_reported(0, visible, 1.0, seed, &err, &sigma)) reported_off++, false_off += err > 5;
      if (far_board_reported(2.5, visible, 1.0, seed, &err, &sigma))
        reported_on++, false_on += err > 5, worst_on = std::max(worst_on, err);
    }
    std::printf("%d far markers, 40 frames: guard off %d posed (%d > 5 deg off), guard on %d posed (%d > 5 deg "
                "off, worst %.1f deg)\n", visible, reported_off, false_off, reported_on, false_on, worst_on);
    EXPECT_EQ(reported_off, 40);
    if (visible < 9) {
      EXPECT_GE(false_off, 20) << "without the guard half the poses are false";
      EXPECT_LE(3 * false_on, false_off) << visible << " markers";
      EXPECT_LE(4 * reported_on, 40) << visible << " markers";
    } else {
      EXPECT_EQ(reported_on, 40) << "the whole far board is reported";
      EXPECT_EQ(false_on, 0);
    }
  }
}

// env4, uwaruco alone: a marker seen exactly face-on whose contour corners form an axis-aligned
// square (930.5, 518.5) .. (972.5, 560.5) was posed by IPPE_SQUARE at rvec (0, 0, 0), the
// marker's face turned away, every corner a whole side (42 px) from its projection, and
// reported with that pose. Such a pose is solved again (SQPnP; IPPE on the plane fails too).
TEST(PoseExact, AMarkerSeenExactlyFaceOnIsPosedFacingTheCameraNotTurnedAway) {
  uwar::pose::PoseSettings s;
  s.marker_length = 0.07;
  uwar::pose::PoseEstimator est(s);
  uwar::pose::Calibration cam;
  cam.camera_matrix = cv::Matx33d(960, 0, 959.5, 0, 960, 539.5, 0, 0, 1);
  const float sq[][2] = {{930.5f, 518.5f}, {882.5f, 518.5f}, {962.5f, 518.5f}};
  for (const auto &c : sq) {
    uwar::pose::PoseInput in;
    in.id = 4;
    in.family = "DICT_6X6_50";
    in.corners = {cv::Point2f(c[0], c[1]), cv::Point2f(c[0] + 42, c[1]), cv::Point2f(c[0] + 42, c[1] + 42),
                  cv::Point2f(c[0], c[1] + 42)};
    std::vector<uwar::pose::MarkerPose> out;
    std::vector<uwar::pose::BoardPose> boards;
    est.reset();
    est.estimate({in}, cam, out, boards);
    ASSERT_EQ(out.size(), 1u);
    std::printf("face-on square at x %.1f: %s, rms %.3f px\n", c[0], out[0].ok ? "posed" : "no pose", out[0].rms);
    ASSERT_TRUE(out[0].ok) << "x " << c[0];
    EXPECT_LT(out[0].rms, 1.0) << "x " << c[0] << ": rvec " << out[0].rvec << " rms " << out[0].rms;
    // Facing the camera: the marker's +Z (out of its face) points back at the camera.
    cv::Matx33d r;
    cv::Rodrigues(out[0].rvec, r);
    EXPECT_LT(r(2, 2), -0.9) << "x " << c[0] << ": rvec " << out[0].rvec;
  }
}
