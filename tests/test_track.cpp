// Tracking and recovery (issue #16): the quad decoder every detector shares, the detectors'
// rejected candidates, board-aware recovery, and the uwtrack element.
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <tuple>

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/detect/marker_bits.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/detect/quad_decoder.hpp"
#include "uwar/detect/tracker.hpp"
#include "uwar/uwarmeta.h"
#include "uwar/detect/uwaruco_detector.hpp"

namespace {

// A grey canvas with `marker` (a square image, its outer black border on its edges) warped
// onto the quad `at` (ArUco order); light grey background.
cv::Mat paste(cv::Mat canvas, const cv::Mat &marker, const uwar::Quad &at) {
  const float s = (float) marker.cols;
  const cv::Point2f src[4] = {{-0.5f, -0.5f}, {s - 0.5f, -0.5f}, {s - 0.5f, s - 0.5f}, {-0.5f, s - 0.5f}};
  const cv::Mat h = cv::getPerspectiveTransform(src, at.data());
  cv::Mat warped, mask;
  cv::warpPerspective(marker, warped, h, canvas.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::warpPerspective(cv::Mat(marker.size(), CV_8UC1, cv::Scalar(255)), mask, h, canvas.size(),
                      cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  warped.copyTo(canvas, mask);
  return canvas;
}

cv::Mat aruco_marker(const std::string &dict, int id, int side) {
  cv::Mat m;
  uwar::detect::cvaruco::draw_marker(*uwar::detect::aruco_dictionary(dict), id, side, m, 1);
  return m;
}

uwar::Quad square(float x, float y, float side) {
  return {cv::Point2f(x, y), cv::Point2f(x + side, y), cv::Point2f(x + side, y + side), cv::Point2f(x, y + side)};
}

uwar::Quad turned(const uwar::Quad &q, int r) {
  uwar::Quad t;
  for (int k = 0; k < 4; ++k) t[k] = q[(k + r) % 4];
  return t;
}

double max_error(const uwar::Quad &a, const uwar::Quad &b) {
  double e = 0;
  for (int k = 0; k < 4; ++k) e = std::max(e, (double) cv::norm(a[k] - b[k]));
  return e;
}

}  // namespace

TEST(QuadDecoder, DecodesAPerspectiveArucoMarkerGivenFromAnyCornerAndReturnsArucoOrder) {
  const uwar::Quad at = {cv::Point2f(100, 80), cv::Point2f(260, 95), cv::Point2f(250, 240), cv::Point2f(90, 220)};
  cv::Mat g = paste(cv::Mat(320, 360, CV_8UC1, cv::Scalar(200)), aruco_marker("DICT_6X6_50", 17, 160), at);
  uwar::detect::QuadDecoder dec(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::detect::QuadDecodeParams{});
  for (int r = 0; r < 4; ++r) {
    uwar::Marker m;
    ASSERT_TRUE(dec.decode(g, turned(at, r), m)) << "rotation " << r;
    EXPECT_EQ(m.id, 17);
    EXPECT_EQ(m.hamming, 0);
    EXPECT_GT(m.confidence, 30.f);
    EXPECT_LT(max_error(m.corners, at), 1e-3) << "rotation " << r;
  }
}

TEST(QuadDecoder, ReadsTheSameIdsAsOpenCvOnEveryMarkerOfFourDictionaries) {
  for (const char *name : {"DICT_4X4_50", "DICT_5X5_100", "DICT_7X7_50", "DICT_APRILTAG_36h11"}) {
    uwar::detect::QuadDecoder dec(uwar::detect::Codebook::resolve(name, ""), uwar::detect::QuadDecodeParams{});
    const int n = dec.codebook()->size();
    for (int id = 0; id < std::min(n, 50); ++id) {
      const uwar::Quad at = square(40, 30, 120);
      cv::Mat g = paste(cv::Mat(200, 200, CV_8UC1, cv::Scalar(230)), aruco_marker(name, id, 120), at);
      uwar::Marker m;
      ASSERT_TRUE(dec.decode(g, turned(at, id % 4), m)) << name << " id " << id;
      EXPECT_EQ(m.id, id) << name;
      EXPECT_LT(max_error(m.corners, at), 1e-3) << name << " id " << id;
    }
  }
}

TEST(QuadDecoder, DecodesLibapriltagsOwnTag36h11BitmapsWhereLibapriltagFindsThem) {
  apriltag_family_t *fam = tag36h11_create();
  auto book = uwar::detect::Codebook::from_apriltag(*fam);
  EXPECT_EQ(book->size(), (int) fam->ncodes);
  EXPECT_EQ(book->correction(), 3);
  uwar::detect::QuadDecoder dec(book, uwar::detect::QuadDecodeParams{});
  uwar::detect::AprilTagDetector det(uwar::detect::AprilTagFamily::native("tag36h11"), uwar::detect::AprilTagParams{});
  for (int id : {0, 1, 7, 42, 300, 586}) {
    image_u8_t *im = apriltag_to_image(fam, id);
    cv::Mat tag(im->height, im->width, CV_8UC1, im->buf, im->stride), big;
    cv::resize(tag, big, cv::Size(), 20, 20, cv::INTER_NEAREST);
    free(im->buf);  // (image_u8_destroy is not exported by libapriltag 3)
    free(im);
    cv::Mat g(260, 260, CV_8UC1, cv::Scalar(255));
    big.copyTo(g(cv::Rect(30, 30, big.cols, big.rows)));
    cv::Mat rotated;
    cv::rotate(g, rotated, id % 2 ? cv::ROTATE_90_CLOCKWISE : cv::ROTATE_180);
    uwar::Markers found;
    det.detect(rotated, found);
    ASSERT_EQ(found.size(), 1u) << id;
    ASSERT_EQ(found[0].id, id);
    // The quad libapriltag found, given to ours from another corner: same id, same corners.
    uwar::Marker m;
    ASSERT_TRUE(dec.decode(rotated, turned(found[0].corners, 1 + id % 3), m)) << id;
    EXPECT_EQ(m.id, id);
    EXPECT_LT(max_error(m.corners, found[0].corners), 1e-3) << id;
  }
  tag36h11_destroy(fam);
}

TEST(QuadDecoder, RejectsPlainSquaresNoiseAndQuadsOutsideTheFrame) {
  uwar::detect::QuadDecoder dec(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::detect::QuadDecodeParams{});
  cv::Mat g(200, 200, CV_8UC1, cv::Scalar(200));
  cv::rectangle(g, cv::Rect(50, 50, 100, 100), cv::Scalar(20), cv::FILLED);
  uwar::Marker m;
  EXPECT_FALSE(dec.decode(g, square(50, 50, 100), m)) << "a black square";
  cv::Mat noise(200, 200, CV_8UC1);
  cv::randu(noise, 0, 255);
  int false_ids = 0;
  for (int y = 0; y < 120; y += 7)
    for (int x = 0; x < 120; x += 7) false_ids += dec.decode(noise, square((float) x, (float) y, 80), m);
  EXPECT_EQ(false_ids, 0);
  EXPECT_FALSE(dec.decode(g, square(150, 150, 100), m)) << "mostly outside";
  const float nan = std::nanf("");
  EXPECT_FALSE(dec.decode(g, {cv::Point2f(nan, 0), cv::Point2f(1, 0), cv::Point2f(1, 1), cv::Point2f(0, 1)}, m));
}

TEST(QuadDecoder, NormalisationReadsAMarkerUnderAStrongLightingGradientThatOtsuAloneMisreads) {
  const uwar::Quad at = square(20, 20, 160);
  cv::Mat g = paste(cv::Mat(200, 200, CV_8UC1, cv::Scalar(255)), aruco_marker("DICT_6X6_50", 5, 160), at);
  // Low contrast (black 90, white 130) under a left-to-right ramp of 120 grey levels.
  cv::Mat f;
  g.convertTo(f, CV_32F, 40.0 / 255.0, 90.0);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) f.at<float>(y, x) += 120.f * x / f.cols - 60.f;
  f.convertTo(g, CV_8U);
  uwar::detect::QuadDecodeParams plain;
  uwar::detect::QuadDecodeParams norm;
  norm.normalize = true;
  uwar::Marker m;
  EXPECT_FALSE(uwar::detect::QuadDecoder(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), plain).decode(g, at, m));
  ASSERT_TRUE(uwar::detect::QuadDecoder(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), norm).decode(g, at, m));
  EXPECT_EQ(m.id, 5);
}

TEST(QuadDecoder, DecodeIdAcceptsMoreErrorsOnlyForTheExpectedIdAndRotation) {
  cv::Mat marker = aruco_marker("DICT_6X6_50", 9, 80);
  // Flip four data cells (the dictionary corrects 6 bits; 0.6 of it is 3).
  for (int k = 0; k < 4; ++k) {
    cv::Mat cell = marker(cv::Rect(10 + 10 * (k + 1), 10 + 10 * (k % 3 + 1), 10, 10));
    cell = 255 - cell;
  }
  const uwar::Quad at = square(20, 20, 160);
  cv::Mat big;
  cv::resize(marker, big, cv::Size(160, 160), 0, 0, cv::INTER_NEAREST);
  cv::Mat g = paste(cv::Mat(200, 200, CV_8UC1, cv::Scalar(255)), big, at);
  uwar::Marker m;
  uwar::detect::QuadDecoder strict(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::detect::QuadDecodeParams{});
  EXPECT_FALSE(strict.decode(g, at, m));
  uwar::detect::QuadDecoder relaxed(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::detect::relaxed_decode_params());
  ASSERT_TRUE(relaxed.decode_id(g, at, 9, true, m));
  EXPECT_EQ(m.hamming, 4);
  EXPECT_FALSE(relaxed.decode_id(g, turned(at, 1), 9, true, m)) << "a turned prediction";
  EXPECT_FALSE(relaxed.decode_id(g, at, 10, true, m)) << "another id";
}

TEST(Rejected, EveryDetectorReportsAnUndecodedSquareAndNotItsMarkers) {
  // One real marker and one marker-like square whose code is destroyed.
  cv::Mat g(480, 640, CV_8UC1, cv::Scalar(220));
  paste(g, aruco_marker("DICT_6X6_50", 3, 160), square(60, 100, 160));
  cv::Mat fake = aruco_marker("DICT_6X6_50", 4, 160);
  fake(cv::Rect(27, 27, 106, 106)).setTo(0);
  cv::rectangle(fake, cv::Rect(60, 60, 40, 40), cv::Scalar(255), cv::FILLED);
  paste(g, fake, square(380, 140, 160));
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  std::vector<std::unique_ptr<uwar::detect::MarkerDetector>> dets;
  dets.emplace_back(new uwar::detect::ArucoDetector(dict, cv::aruco::DetectorParameters()));
  dets.emplace_back(new uwar::detect::UwArucoDetector(dict, uwar::detect::UwArucoParams{}));
  for (auto &d : dets) {
    uwar::Markers out;
    d->detect(g, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].id, 3);
    bool fake_seen = false;
    for (const auto &q : d->rejected()) {
      const cv::Point2f c = (q[0] + q[1] + q[2] + q[3]) * 0.25f;
      EXPECT_FALSE(c.x < 230 && c.y > 90 && c.y < 270) << "a rejected quad on the decoded marker: " << c;
      fake_seen = fake_seen || cv::norm(c - cv::Point2f(460, 220)) < 5;
    }
    EXPECT_TRUE(fake_seen);
  }
  uwar::detect::AprilTagDetector at(uwar::detect::AprilTagFamily::resolve("DICT_6X6_50", "", nullptr), uwar::detect::AprilTagParams{});
  uwar::Markers out;
  at.detect(g, out);
  EXPECT_TRUE(at.rejected().empty()) << "libapriltag does not return its undecoded quads";
}

// ---- board-aware recovery ----

namespace {

// The Baiae board (3x3 DICT_6X6_50, ids 0-8) seen in perspective on a 640x480 grey frame.
// Markers in `cut` get a 4-pixel white line across them at a cell boundary: their black
// border no longer forms a quad (no detector finds them), their cells are still readable.
struct BoardScene {
  cv::Mat gray;
  std::map<int, uwar::Quad> truth;
};

BoardScene board_scene(const std::set<int> &cut) {
  const uwar::pose::Board board = uwar::pose::preset_board("baiae");
  const cv::Point2f plane[4] = {{-0.335f, 0.335f}, {0.335f, 0.335f}, {0.335f, -0.335f}, {-0.335f, -0.335f}};
  const cv::Point2f image[4] = {{130, 70}, {540, 100}, {520, 430}, {110, 400}};
  const cv::Matx33d h = uwar::detect::quad_homography(plane, image);
  BoardScene s;
  s.gray = cv::Mat(480, 640, CV_8UC1, cv::Scalar(210));
  for (const auto &[id, corners] : board.markers) {
    uwar::Quad q;
    for (int k = 0; k < 4; ++k) q[k] = uwar::detect::apply_homography(h, uwar::detect::board_plane_point(corners[k]));
    cv::Mat m = aruco_marker("DICT_6X6_50", id, 160);
    if (cut.count(id)) m(cv::Rect(0, 58, 160, 5)).setTo(255);
    // paste() maps pixel centres -0.5..s-0.5 onto the quad: the quad is the outer edge.
    paste(s.gray, m, q);
    s.truth[id] = q;
  }
  cv::GaussianBlur(s.gray, s.gray, cv::Size(3, 3), 0.8);
  return s;
}

std::vector<std::pair<std::string, std::unique_ptr<uwar::detect::MarkerDetector>>> four_detectors() {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  std::vector<std::pair<std::string, std::unique_ptr<uwar::detect::MarkerDetector>>> d;
  d.emplace_back("arucodetect", new uwar::detect::ArucoDetector(dict, cv::aruco::DetectorParameters()));
  d.emplace_back("aruco3detect", new uwar::detect::ArucoDetector(dict, uwar::detect::aruco3_parameters()));
  d.emplace_back("uwaruco", new uwar::detect::UwArucoDetector(dict, uwar::detect::UwArucoParams{}));
  d.emplace_back("apriltagdetect", new uwar::detect::AprilTagDetector(uwar::detect::AprilTagFamily::resolve("DICT_6X6_50", "", nullptr),
                                                             uwar::detect::AprilTagParams{}));
  return d;
}

}  // namespace

TEST(BoardRecovery, ABoardWithFourOfNineMarkersDetectedGetsTheOtherFiveRecoveredByEveryDetector) {
  const BoardScene s = board_scene({1, 3, 5, 7, 8});
  for (auto &[name, det] : four_detectors()) {
    uwar::Markers found;
    det->detect(s.gray, found);
    std::set<int> ids;
    for (const auto &m : found) ids.insert(m.id);
    ASSERT_EQ(ids, (std::set<int>{0, 2, 4, 6})) << name << ": the scene must leave 5 markers undetected";
    uwar::detect::BoardRecovery rec(uwar::pose::preset_board("baiae"), uwar::detect::Codebook::resolve("DICT_6X6_50", ""));
    EXPECT_EQ(rec.recover(s.gray, found, det->rejected()), 5) << name;
    ASSERT_EQ(found.size(), 9u) << name;
    for (const auto &m : found) {
      const bool recovered = (m.flags & uwar::kMarkerRecovered) != 0;
      EXPECT_EQ(recovered, !ids.count(m.id)) << name << " id " << m.id;
      if (!recovered) continue;
      EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.5) << name << " id " << m.id;
    }
  }
}

TEST(BoardRecovery, RecoversNothingWhereTheBoardsMissingMarkersAreNotInTheImage) {
  // Only markers 0, 2, 4 and 6 are printed: the predicted places of the others are blank.
  BoardScene s = board_scene({});
  for (int id : {1, 3, 5, 7, 8}) {
    std::vector<cv::Point> poly;
    for (const auto &p : s.truth[id]) poly.emplace_back(cvRound(p.x), cvRound(p.y));
    cv::fillConvexPoly(s.gray, poly, cv::Scalar(210));
  }
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::Markers found;
  det.detect(s.gray, found);
  ASSERT_EQ(found.size(), 4u);
  uwar::detect::BoardRecovery rec(uwar::pose::preset_board("baiae"), uwar::detect::Codebook::resolve("DICT_6X6_50", ""));
  EXPECT_EQ(rec.recover(s.gray, found, det.rejected()), 0);
  EXPECT_EQ(found.size(), 4u);
}

TEST(BoardRecovery, AFoundMarkerOffTheBoardsHomographyIsAnOutlier) {
  const BoardScene s = board_scene({});
  uwar::Markers found;
  for (int id : {0, 1, 2, 4}) {
    uwar::Marker m;
    m.id = id;
    m.corners = s.truth.at(id);
    found.push_back(m);
  }
  // A false 8 far from where the board puts it.
  uwar::Marker f;
  f.id = 8;
  f.corners = square(20, 20, 60);
  found.push_back(f);
  uwar::detect::BoardRecovery rec(uwar::pose::preset_board("baiae"), uwar::detect::Codebook::resolve("DICT_6X6_50", ""));
  cv::Matx33d h;
  std::vector<int> outliers;
  ASSERT_TRUE(rec.fit(found, h, &outliers));
  EXPECT_EQ(outliers, std::vector<int>{4});
  uwar::Quad q;
  ASSERT_TRUE(rec.predict(h, 8, q));
  EXPECT_LT(max_error(q, s.truth.at(8)), 1.0);
}

namespace {

// board_scene at env2's contrast: the print's 210 / black spread over 40..65 grey levels,
// noise (sigma 2) on it.
cv::Mat turbid(const cv::Mat &gray) {
  cv::Mat g;
  gray.convertTo(g, CV_32F, 25.0 / 210.0, 40.0);
  cv::Mat noise(g.size(), CV_32F);
  cv::RNG rng(5);
  rng.fill(noise, cv::RNG::NORMAL, 0, 2);
  g += noise;
  g.convertTo(g, CV_8U);
  return g;
}

// The markers `ids` of the scene as found, their corners spread by `scale` about the
// board's centre (a homography of a few small, noisy markers predicts the others a cell off).
uwar::Markers found_spread(const BoardScene &s, const std::set<int> &ids, float scale) {
  cv::Point2f c(0, 0);
  for (const auto &[id, q] : s.truth)
    for (const auto &p : q) c += p * (1.f / 36);
  uwar::Markers found;
  for (int id : ids) {
    uwar::Marker m;
    m.id = id;
    for (int k = 0; k < 4; ++k) m.corners[k] = c + (s.truth.at(id)[k] - c) * scale;
    found.push_back(m);
  }
  return found;
}

}  // namespace

TEST(BoardRecovery, AMarkerPredictedACellOffIsReportedOnItsOwnEdgesOrNotAtAll) {
  // env2's far board: the ids decode a cell off their place, the corners must not come from
  // there (they were 5-12 px off on 80 px markers: 10 false recovered markers in 10 s).
  const BoardScene s = board_scene({1, 3, 5, 7, 8});
  const cv::Mat g = turbid(s.gray);
  uwar::detect::BoardRecovery rec(uwar::pose::preset_board("baiae"),
                                  uwar::detect::Codebook::resolve("DICT_6X6_50", ""));
  uwar::Markers found = found_spread(s, {0, 2, 4, 6}, 1.04f);
  const int n = rec.recover(g, found, {});
  EXPECT_GE(n, 4) << "the markers are readable: most are recovered";
  for (const auto &m : found) {
    if (!(m.flags & uwar::kMarkerRecovered)) continue;
    EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.5) << "id " << m.id;
  }
}

TEST(FitQuadEdges, SnapsAQuadACellOffOntoTheMarkersBorderAndRefusesABlankPlace) {
  const BoardScene s = board_scene({});
  const cv::Mat g = turbid(s.gray);
  for (int id : {1, 4, 8}) {
    uwar::Quad q = s.truth.at(id), out;
    const float cell = (float) cv::norm(q[1] - q[0]) / 8;
    for (auto &p : q) p += cv::Point2f(0.5f * cell, -0.4f * cell);
    q[2] += cv::Point2f(0.2f * cell, 0.3f * cell);
    ASSERT_TRUE(uwar::detect::fit_quad_edges(g, q, 8, 1.0, out)) << "id " << id;
    EXPECT_LT(max_error(out, s.truth.at(id)), 1.0) << "id " << id;
  }
  cv::Mat blank = turbid(cv::Mat(480, 640, CV_8UC1, cv::Scalar(210)));
  uwar::Quad out;
  EXPECT_FALSE(uwar::detect::fit_quad_edges(blank, s.truth.at(4), 8, 1.0, out));
}

// ---- tracking (uwar::MarkerTracker, uwtrack) ----

namespace {

// Frame k of a marker (DICT_6X6_50 id 3, 120 px) moving 2 px right per frame over a
// textured background; in frames [hide_from, hide_to) its cells are covered by a grey patch
// (the border and its corners stay visible: no detector reads it, the flow can follow it).
cv::Mat moving_marker(int k, int hide_from, int hide_to, uwar::Quad *truth) {
  cv::Mat g(360, 480, CV_8UC1);
  cv::RNG rng(7);
  rng.fill(g, cv::RNG::UNIFORM, 150, 230);
  cv::GaussianBlur(g, g, cv::Size(9, 9), 3);
  cv::Mat m = aruco_marker("DICT_6X6_50", 3, 160);
  if (k >= hide_from && k < hide_to) m(cv::Rect(24, 24, 112, 112)).setTo(128);
  const uwar::Quad q = square(120.f + 2.f * k, 100.f + 0.5f * k, 120.f);
  paste(g, m, q);
  if (truth) *truth = q;
  return g;
}

}  // namespace

TEST(MarkerTracker, AMarkerHiddenForTenFramesIsCarriedByTheTrackAndFlaggedTracked) {
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""), std::nullopt);
  float last_confidence = 1e9f;
  for (int k = 0; k < 20; ++k) {
    uwar::Quad truth;
    const cv::Mat g = moving_marker(k, 5, 15, &truth);
    uwar::Markers found;
    det.detect(g, found);
    const bool hidden = k >= 5 && k < 15;
    ASSERT_EQ(found.size(), hidden ? 0u : 1u) << "frame " << k << ": the scene must hide the marker from the detector";
    tr.update(g, det.rejected(), found);
    ASSERT_EQ(found.size(), 1u) << "frame " << k;
    EXPECT_EQ(found[0].id, 3);
    EXPECT_EQ((found[0].flags & uwar::kMarkerTracked) != 0, hidden) << "frame " << k;
    EXPECT_LT(max_error(found[0].corners, truth), 1.5) << "frame " << k;
    if (hidden) {
      EXPECT_LT(found[0].confidence, last_confidence) << "frame " << k << ": confidence decays";
      last_confidence = found[0].confidence;
      EXPECT_EQ(tr.stats().flowed, 1);
    }
  }
}

TEST(MarkerTracker, AMarkerHiddenLongerThanMaxAgeIsDropped) {
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::detect::TrackerParams p;
  p.max_age = 3;
  uwar::detect::MarkerTracker tr(p, uwar::detect::Codebook::resolve("DICT_6X6_50", ""), std::nullopt);
  for (int k = 0; k < 12; ++k) {
    const cv::Mat g = moving_marker(k, 5, 100, nullptr);
    uwar::Markers found;
    det.detect(g, found);
    tr.update(g, det.rejected(), found);
    EXPECT_EQ(found.size(), k < 5 + 3 ? 1u : 0u) << "frame " << k;
  }
}

TEST(MarkerTracker, AFalseQuadOffTheBoardAndAnIdNotOnItAreRejected) {
  // The board without its marker 4, which is printed far from its place instead, and a
  // marker 20 (not on the board) beside it.
  BoardScene s = board_scene({});
  std::vector<cv::Point> poly;
  for (const auto &p : s.truth[4]) poly.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::fillConvexPoly(s.gray, poly, cv::Scalar(210));
  cv::Mat wide(480, 760, CV_8UC1, cv::Scalar(210));
  s.gray.copyTo(wide(cv::Rect(0, 0, 640, 480)));
  paste(wide, aruco_marker("DICT_6X6_50", 4, 80), square(660, 20, 80));
  paste(wide, aruco_marker("DICT_6X6_50", 20, 80), square(660, 300, 80));
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::Markers found;
  det.detect(wide, found);
  ASSERT_EQ(found.size(), 10u);
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::pose::preset_board("baiae"));
  tr.update(wide, det.rejected(), found);
  EXPECT_EQ(tr.stats().rejected, 2);
  EXPECT_EQ(found.size(), 8u);
  for (const auto &m : found) {
    EXPECT_NE(m.id, 20);
    EXPECT_NE(m.id, 4) << "nothing at marker 4's place either";
    EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.5);
  }
}

TEST(Uwtrack, AddsNoLatencyAndFlagsTheCarriedMarkerInItsMetaAndMessage) {
  // Latency: a live source, with and without uwtrack.
  auto latency = [](const std::string &middle) {
    GError *err = nullptr;
    GstElement *p = gst_parse_launch(("videotestsrc is-live=true ! video/x-raw,format=GRAY8,width=320,height=240,"
                                      "framerate=30/1 ! uwaruco ! " + middle + "fakesink name=out").c_str(), &err);
    EXPECT_TRUE(p && !err);
    gst_element_set_state(p, GST_STATE_PLAYING);
    gst_element_get_state(p, nullptr, nullptr, 10 * GST_SECOND);
    GstQuery *q = gst_query_new_latency();
    gboolean live = FALSE;
    GstClockTime min = 0, max = 0;
    // What the sink is told: the answer of everything upstream of it.
    GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "out");
    GstPad *pad = gst_element_get_static_pad(sink, "sink");
    EXPECT_TRUE(gst_pad_peer_query(pad, q));
    gst_object_unref(pad);
    gst_object_unref(sink);
    gst_query_parse_latency(q, &live, &min, &max);
    gst_query_unref(q);
    gst_element_set_state(p, GST_STATE_NULL);
    gst_object_unref(p);
    return std::make_tuple(live, min, max);
  };
  const auto without = latency(""), with = latency("uwtrack ! ");
  EXPECT_TRUE(std::get<0>(with));
  EXPECT_EQ(std::get<1>(with), std::get<1>(without));
  EXPECT_EQ(std::get<2>(with), std::get<2>(without));

  // The hidden marker through a real pipeline.
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 20; ++k) {
    cv::Mat bgr;
    cv::cvtColor(moving_marker(k, 5, 15, nullptr), bgr, cv::COLOR_GRAY2BGR);
    frames.push_back(bgr);
  }
  auto res = uwtest::run_launch("appsrc name=src ! videoconvert ! video/x-raw,format=GRAY8 ! uwaruco ! "
                                "uwtrack post-messages=true ! appsink name=sink",
                                frames, "video/x-raw,format=BGR,width=480,height=360,framerate=30/1");
  ASSERT_EQ(res.error, "");
  ASSERT_EQ(res.buffers.size(), 20u);
  int messages = 0;
  for (GstStructure *s : res.messages)
    if (gst_structure_has_name(s, "uw-markers") && gst_structure_has_field(s, "rejected")) ++messages;
  EXPECT_EQ(messages, 20);
  for (int k = 0; k < 20; ++k) {
    UwMarkerMeta *m = uw_buffer_get_marker_meta(res.buffers[k], "uwtrack");
    ASSERT_NE(m, nullptr);
    ASSERT_EQ(uw_marker_meta_n_markers(m), 1u) << "frame " << k;
    const UwMarker *mk = uw_marker_meta_get_marker(m, 0);
    EXPECT_EQ(mk->id, 3);
    EXPECT_EQ((mk->flags & UW_MARKER_FLAG_TRACKED) != 0, k >= 5 && k < 15) << "frame " << k;
    UwMarkerMeta *d = uw_buffer_get_marker_meta(res.buffers[k], "uwaruco");
    ASSERT_NE(d, nullptr);
    EXPECT_EQ(uw_marker_meta_n_markers(d), k >= 5 && k < 15 ? 0u : 1u) << "the detector's meta is kept";
  }
}

TEST(Uwtrack, AnUnknownBoardFailsAtStartNamingIt) {
  auto res = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco ! uwtrack board=villa ! fakesink");
  EXPECT_NE(res.error.find("villa"), std::string::npos) << res.error;
  auto res2 = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco board=villa ! fakesink");
  EXPECT_NE(res2.error.find("villa"), std::string::npos) << res2.error;
}

// A board file whose board is not planar: the error names the file (it said "board 'file'").
TEST(Uwtrack, ANonPlanarBoardFileFailsAtStartNamingTheFile) {
  const std::string path = ::testing::TempDir() + "uwtrack_cube_face.yml";
  {
    FILE *f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("%YAML:1.0\nmarkers:\n"
               "  - { id: 0, corners: [[0, 0.1, 0], [0.1, 0.1, 0], [0.1, 0, 0], [0, 0, 0]] }\n"
               "  - { id: 1, corners: [[0.2, 0.1, 0], [0.2, 0.1, -0.1], [0.2, 0, -0.1], [0.2, 0, 0]] }\n", f);
    std::fclose(f);
  }
  auto res = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco ! uwtrack board=file board-file=" + path +
                                " ! fakesink");
  EXPECT_NE(res.error.find("board file '" + path + "'"), std::string::npos) << res.error;
  EXPECT_NE(res.error.find("not planar"), std::string::npos) << res.error;
  std::remove(path.c_str());
}

// The cause of uwtrack's false markers in env3 (precision 0.918): a marker the detector missed
// while the camera closed in was decoded again at its constant-velocity or stale prediction,
// and reported with those lagging corners (off by more than the scorer's 5 px). Now its corners
// are followed by optical flow first and decoded on the flowed quad.
TEST(MarkerTracker, AMarkerMissedWhileTheCameraClosesInKeepsCornersWithinTwoPixels) {
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 std::nullopt);
  const cv::Mat m = aruco_marker("DICT_6X6_50", 3, 240);
  cv::Mat bg(480, 640, CV_8UC1);
  cv::RNG rng(11);
  rng.fill(bg, cv::RNG::UNIFORM, 150, 230);
  cv::GaussianBlur(bg, bg, cv::Size(9, 9), 3);
  for (int k = 0; k < 12; ++k) {
    const float side = 80.f * std::pow(1.1f, (float) k);  // 10 % nearer per frame
    const uwar::Quad truth = square(320.f - side / 2 + 2.f * k, 240.f - side / 2, side);
    const cv::Mat g = paste(bg.clone(), m, truth);
    uwar::Markers found;
    det.detect(g, found);
    const bool missed = k >= 4 && k < 10;
    if (missed) found.clear();  // the detector misses it (as in turbid water)
    ASSERT_TRUE(missed || found.size() == 1u) << "frame " << k;
    tr.update(g, det.rejected(), found);
    ASSERT_EQ(found.size(), 1u) << "frame " << k << ": the track carries the marker";
    double mean = 0;
    for (int c = 0; c < 4; ++c) mean += cv::norm(found[0].corners[c] - truth[c]) / 4;
    EXPECT_LT(mean, 2.0) << "frame " << k << " (side " << side << " px)";
    if (missed) {
      EXPECT_TRUE(found[0].flags & (uwar::kMarkerTracked | uwar::kMarkerRecovered)) << "frame " << k;
    }
  }
}

TEST(MarkerTracker, DetectionsFoundSmallerThanTheirBorderOrWithACornerOffAreReportedOnTheirEdges) {
  // A thresholded blurred square is found smaller than it is (1 px of the half-diagonal at
  // 40 px in env1/env3/env4: the pose 3 % too far); a glove moves one corner (env3).
  const BoardScene s = board_scene({});
  cv::Mat g = turbid(s.gray);
  cv::GaussianBlur(g, g, cv::Size(5, 5), 1.2);
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  uwar::Markers found;
  for (const auto &[id, q] : s.truth) {
    uwar::Marker m;
    m.id = id;
    m.hamming = 2;
    const cv::Point2f c = (q[0] + q[1] + q[2] + q[3]) * 0.25f;
    for (int k = 0; k < 4; ++k) m.corners[k] = c + (q[k] - c) * 0.97f;  // 3 % small
    if (id == 4) m.corners[2] += cv::Point2f(7, 5);                     // one corner off
    found.push_back(m);
  }
  tr.update(g, {}, found);
  ASSERT_EQ(found.size(), 9u);
  for (const auto &m : found) EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.0) << "id " << m.id;
}

namespace {

// The nine markers of the scene as a detector reports them, on their truth corners.
uwar::Markers board_detections(const BoardScene &s) {
  uwar::Markers found;
  for (const auto &[id, q] : s.truth) {
    uwar::Marker m;
    m.id = id;
    m.hamming = 1;
    m.corners = q;
    found.push_back(m);
  }
  return found;
}

}  // namespace

// env3's false markers (precision 0.9938 with uwtrack): uwaruco's own quads with one corner a
// cell off, whose edges do not fit from there, passed through unchanged. Where the board's
// homography of the other markers puts the marker, its edges fit: it is reported there.
TEST(MarkerTracker, ADetectionWithACornerACellOffIsReportedOnTheEdgesWhereTheBoardPutsIt) {
  const BoardScene s = board_scene({});
  const cv::Mat g = turbid(s.gray);
  uwar::Markers found = board_detections(s);
  const uwar::Quad &t4 = s.truth.at(4);
  const float cell = (float) cv::norm(t4[1] - t4[0]) / 8;
  const cv::Point2f c = (t4[0] + t4[1] + t4[2] + t4[3]) * 0.25f;
  const cv::Point2f out = (t4[2] - c) * (float) (1.0 / cv::norm(t4[2] - c));
  for (auto &m : found)
    if (m.id == 4) m.corners[2] += out * (1.1f * cell);
  {
    // The precondition: from the detector's corners the edges do not fit.
    uwar::detect::QuadDecoder dec(uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                  uwar::detect::relaxed_decode_params());
    uwar::Marker m = found[4];
    ASSERT_EQ(m.id, 4);
    ASSERT_FALSE(uwar::detect::snap_to_edges(g, dec, 4, 1.0, m)) << "the scene must defeat the plain snapping";
  }
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  tr.update(g, {}, found);
  ASSERT_EQ(found.size(), 9u);
  EXPECT_EQ(tr.stats().corrected, 1);
  for (const auto &m : found) EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.0) << "id " << m.id;
}

// A detection more than half a cell from where the board of the others puts it, with no
// marker edges there or on its own corners, is rejected; the board's fit alone (a corner
// within 0.15 of a side) let it through.
TEST(MarkerTracker, ADetectionOffTheBoardsPlaceWhereNoMarkerEdgesFitIsRejected) {
  BoardScene s = board_scene({});
  std::vector<cv::Point> poly;
  for (const auto &p : s.truth.at(4)) poly.emplace_back(cvRound(p.x), cvRound(p.y));
  cv::fillConvexPoly(s.gray, poly, cv::Scalar(210));
  const cv::Mat g = turbid(s.gray);
  uwar::Markers found = board_detections(s);
  const uwar::Quad &t4 = s.truth.at(4);
  const float cell = (float) cv::norm(t4[1] - t4[0]) / 8;
  for (auto &m : found)
    if (m.id == 4)
      for (auto &p : m.corners) p += cv::Point2f(0.8f * cell, 0.f);
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  tr.update(g, {}, found);
  EXPECT_EQ(tr.stats().rejected, 1);
  ASSERT_EQ(found.size(), 8u);
  for (const auto &m : found) {
    EXPECT_NE(m.id, 4);
    EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.0) << "id " << m.id;
  }
}

// Without a board, a detection whose corner is a cell off is looked at where its track's
// optical flow from the last frame puts it, and reported on its edges there.
TEST(MarkerTracker, WithoutABoardADetectionWithACornerACellOffIsReportedWhereItsTrackFollowsIt) {
  uwar::detect::UwArucoDetector det(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 std::nullopt);
  uwar::detect::QuadDecoder dec(uwar::detect::Codebook::resolve("DICT_6X6_50", ""), uwar::detect::relaxed_decode_params());
  for (int k = 0; k < 8; ++k) {
    uwar::Quad truth;
    const cv::Mat g = moving_marker(k, 100, 100, &truth);
    uwar::Markers found;
    det.detect(g, found);
    ASSERT_EQ(found.size(), 1u) << "frame " << k;
    if (k == 6) {
      // Corner 2 pushed a cell and a tenth outward: the edges do not fit from there.
      const cv::Point2f c = (truth[0] + truth[1] + truth[2] + truth[3]) * 0.25f;
      const cv::Point2f out = (truth[2] - c) * (float) (1.0 / cv::norm(truth[2] - c));
      found[0].corners[2] += out * (1.1f * 120.f / 8);
      uwar::Marker m = found[0];
      ASSERT_FALSE(uwar::detect::snap_to_edges(g, dec, 3, 1.0, m)) << "the scene must defeat the plain snapping";
    }
    tr.update(g, det.rejected(), found);
    ASSERT_EQ(found.size(), 1u) << "frame " << k;
    EXPECT_LT(max_error(found[0].corners, truth), 1.5) << "frame " << k;
    if (k == 6) {
      EXPECT_EQ(tr.stats().corrected, 1);
    }
  }
}

TEST(LazyLuma, ConvertsOnlyTheTilesAskedForAndThemAsTheWholeFrameConversionDoes) {
  cv::Mat rgb(200, 300, CV_8UC3);
  cv::RNG(5).fill(rgb, cv::RNG::UNIFORM, 0, 256);
  uwar::imgproc::PackedLayout layout;  // RGB
  cv::Mat whole;
  uwar::imgproc::packed_to_gray(rgb, layout, whole);
  uwar::imgproc::LazyLuma luma;
  luma.set_packed(rgb, layout);
  const cv::Rect r(70, 30, 100, 50);
  luma.ensure(r);
  luma.ensure(r);  // twice: converted once
  EXPECT_EQ(luma.converted_pixels(), 4L * 64 * 64) << "the four 64-px tiles r touches (x 64..191, y 0..127)";
  EXPECT_EQ(cv::norm(luma.mat()(r), whole(r), cv::NORM_INF), 0.0);
  luma.ensure(cv::Rect(0, 0, 300, 200));
  EXPECT_EQ(cv::norm(luma.mat(), whole, cv::NORM_INF), 0.0);
  EXPECT_EQ(luma.converted_pixels(), 300L * 200);
}

namespace {

cv::Point2f centre_of(const uwar::Quad &q) { return (q[0] + q[1] + q[2] + q[3]) * 0.25f; }

// The Baiae board at 6 grey levels of contrast (env2's far board in 5 C water): uwaruco's
// threshold constant of 4 does not close its outlines, 2 does. Markers cut from `keep` are
// left out; marker 4 may be printed off its place and marker 20 (not on the board) beside it.
cv::Mat faint_board(const std::set<int> &keep, bool strays, BoardScene *truth) {
  BoardScene s = board_scene({});
  if (truth) *truth = s;
  cv::Mat wide(480, 760, CV_8UC1, cv::Scalar(210));
  s.gray.copyTo(wide(cv::Rect(0, 0, 640, 480)));
  for (const auto &[id, q] : s.truth) {
    if (keep.count(id)) continue;
    std::vector<cv::Point> poly;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2f c = centre_of(q), d = q[k] - c;
      poly.emplace_back(cvRound(c.x + 1.15f * d.x), cvRound(c.y + 1.15f * d.y));
    }
    cv::fillConvexPoly(wide, poly, cv::Scalar(210));
  }
  if (strays) {
    paste(wide, aruco_marker("DICT_6X6_50", 4, 80), square(665, 20, 80));
    paste(wide, aruco_marker("DICT_6X6_50", 20, 80), square(665, 300, 80));
  }
  cv::Mat faint;
  wide.convertTo(faint, CV_8U, 6.0 / 210.0, 200);
  return faint;
}

std::unique_ptr<uwar::detect::MarkerDetector> relaxed_uwaruco() {
  uwar::detect::UwArucoParams p;
  p.threshold_constant = 2;
  return std::make_unique<uwar::detect::UwArucoDetector>(uwar::detect::aruco_dictionary("DICT_6X6_50"), p);
}

}  // namespace

// env2: uwaruco finds the far board first in frame 108 of 300; at a threshold constant of 2
// in frame 58, with false markers a board does not allow. uwtrack's acquisition searches the
// frame at the relaxed thresholds while the board is not followed and takes what fits it.
TEST(MarkerTracker, AFaintBoardIsAcquiredByTheRelaxedSearchAndAStrayMarkerOffItsLayoutIsNot) {
  BoardScene s;
  std::set<int> all;
  for (int i = 0; i < 9; ++i) all.insert(i);
  all.erase(4);
  const cv::Mat faint = faint_board(all, true, &s);
  uwar::detect::UwArucoDetector plain(uwar::detect::aruco_dictionary("DICT_6X6_50"), uwar::detect::UwArucoParams{});
  uwar::Markers found;
  plain.detect(faint, found);
  EXPECT_LT(found.size(), 3u) << "the default threshold constant finds the faint board";
  uwar::detect::TrackerParams tp;
  uwar::detect::MarkerTracker tr(tp, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  tr.set_acquirer(relaxed_uwaruco());
  tr.update(faint, plain.rejected(), found);
  EXPECT_TRUE(tr.stats().searched);
  EXPECT_GE(tr.stats().acquired, 6);
  int board_markers = 0;
  for (const auto &m : found) {
    EXPECT_NE(m.id, 20) << "not on the board";
    EXPECT_NE(m.id, 4) << "off its place on the board";
    if (!s.truth.count(m.id)) continue;
    board_markers++;
    EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.5) << m.id;
  }
  EXPECT_GE(board_markers, 6);
  // The board followed now: the next frame is not searched again.
  uwar::Markers next;
  plain.detect(faint, next);
  tr.update(faint, plain.rejected(), next);
  EXPECT_FALSE(tr.stats().searched);
  EXPECT_GE((int) next.size(), board_markers - 1);
}

// The search's cost bound (TrackerParams::acquire_tiles_x): one tile a searched frame, in turn,
// its contours found on a smoothed copy; the board is found in the tile that holds it.
TEST(MarkerTracker, TheTiledAcquisitionFindsAFaintBoardInTheTileThatHoldsItWithinOneRound) {
  BoardScene s;
  std::set<int> all;
  for (int i = 0; i < 9; ++i) all.insert(i);
  const cv::Mat faint = faint_board(all, false, &s);
  uwar::detect::TrackerParams tp;
  tp.acquire_every = 1;
  tp.acquire_tiles_x = 2;
  tp.acquire_tiles_y = 1;
  tp.acquire_overlap = 0.4;
  tp.acquire_blur = 3;
  uwar::detect::MarkerTracker tr(tp, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  tr.set_default_acquirer(uwar::detect::aruco_dictionary("DICT_6X6_50"));
  int acquired = 0, frames = 0;
  std::vector<cv::Rect> tiles;
  uwar::Markers found;
  while (acquired == 0 && frames < 2) {
    found.clear();
    tr.update(faint, {}, found);
    ++frames;
    ASSERT_TRUE(tr.stats().searched);
    tiles.push_back(tr.stats().searched_rect);
    acquired = tr.stats().acquired;
  }
  EXPECT_GE(acquired, 6) << "in " << frames << " frames";
  for (const cv::Rect &t : tiles) EXPECT_LT(t.width, faint.cols) << "a tile, not the frame";
  for (const auto &m : found) {
    ASSERT_TRUE(s.truth.count(m.id)) << m.id;
    EXPECT_LT(max_error(m.corners, s.truth.at(m.id)), 1.5) << m.id;
  }
}

TEST(MarkerTracker, TwoFaintMarkersOfABoardAreNotAcquired) {
  BoardScene s;
  const cv::Mat faint = faint_board({0, 8}, true, &s);
  uwar::detect::MarkerTracker tr(uwar::detect::TrackerParams{}, uwar::detect::Codebook::resolve("DICT_6X6_50", ""),
                                 uwar::pose::preset_board("baiae"));
  tr.set_acquirer(relaxed_uwaruco());
  uwar::Markers found;
  tr.update(faint, {}, found);
  EXPECT_TRUE(tr.stats().searched);
  EXPECT_EQ(tr.stats().acquired, 0);
  EXPECT_TRUE(found.empty()) << found.size() << " markers taken from two board markers and two strays";
}

TEST(Uwtrack, AnAcquireDictionaryWithoutABoardOrUnknownFailsAtStartAndOneWithABoardRuns) {
  auto a = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco ! uwtrack acquire=DICT_6X6_50 ! fakesink");
  EXPECT_NE(a.error.find("acquire 'DICT_6X6_50' needs a board"), std::string::npos) << a.error;
  auto b = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco ! uwtrack board=baiae acquire=DICT_FOO ! fakesink");
  EXPECT_NE(b.error.find("DICT_FOO"), std::string::npos) << b.error;
  auto c = uwtest::run_launch("videotestsrc num-buffers=3 ! uwaruco ! uwtrack board=baiae acquire=DICT_6X6_50 ! fakesink");
  EXPECT_TRUE(c.error.empty()) << c.error;
  // Another dictionary than the board's: the search would never run (it ran silently as none).
  auto d = uwtest::run_launch("videotestsrc num-buffers=1 ! uwaruco ! uwtrack board=baiae acquire=DICT_4X4_50 ! fakesink");
  EXPECT_NE(d.error.find("is not the board's dictionary 'DICT_6X6_50'"), std::string::npos) << d.error;
}
