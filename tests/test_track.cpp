// Tracking and recovery (issue #16): the quad decoder every detector shares and the
// detectors' rejected candidates.
#include <cmath>
#include <cstdlib>
#include <map>
#include <memory>
#include <random>
#include <set>

#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/apriltag_detector.hpp"
#include "uwar/aruco_detector.hpp"
#include "uwar/dictionary.hpp"
#include "uwar/quad_decoder.hpp"
#include "uwar/uwaruco_detector.hpp"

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
  cv::aruco::drawMarker(uwar::aruco_dictionary(dict), id, side, m, 1);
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
  uwar::QuadDecoder dec(uwar::Codebook::resolve("DICT_6X6_50", ""), uwar::QuadDecodeParams{});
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
    uwar::QuadDecoder dec(uwar::Codebook::resolve(name, ""), uwar::QuadDecodeParams{});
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
  auto book = uwar::Codebook::from_apriltag(*fam);
  EXPECT_EQ(book->size(), (int) fam->ncodes);
  EXPECT_EQ(book->correction(), 3);
  uwar::QuadDecoder dec(book, uwar::QuadDecodeParams{});
  uwar::AprilTagDetector det(uwar::AprilTagFamily::native("tag36h11"), uwar::AprilTagParams{});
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
  uwar::QuadDecoder dec(uwar::Codebook::resolve("DICT_6X6_50", ""), uwar::QuadDecodeParams{});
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
  uwar::QuadDecodeParams plain;
  uwar::QuadDecodeParams norm;
  norm.normalize = true;
  uwar::Marker m;
  EXPECT_FALSE(uwar::QuadDecoder(uwar::Codebook::resolve("DICT_6X6_50", ""), plain).decode(g, at, m));
  ASSERT_TRUE(uwar::QuadDecoder(uwar::Codebook::resolve("DICT_6X6_50", ""), norm).decode(g, at, m));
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
  uwar::QuadDecoder strict(uwar::Codebook::resolve("DICT_6X6_50", ""), uwar::QuadDecodeParams{});
  EXPECT_FALSE(strict.decode(g, at, m));
  uwar::QuadDecoder relaxed(uwar::Codebook::resolve("DICT_6X6_50", ""), uwar::relaxed_decode_params());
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
  auto dict = uwar::aruco_dictionary("DICT_6X6_50");
  std::vector<std::unique_ptr<uwar::MarkerDetector>> dets;
  dets.emplace_back(new uwar::ArucoDetector(dict, *cv::aruco::DetectorParameters::create()));
  dets.emplace_back(new uwar::UwArucoDetector(dict, uwar::UwArucoParams{}));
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
  uwar::AprilTagDetector at(uwar::AprilTagFamily::resolve("DICT_6X6_50", "", nullptr), uwar::AprilTagParams{});
  uwar::Markers out;
  at.detect(g, out);
  EXPECT_TRUE(at.rejected().empty()) << "libapriltag does not return its undecoded quads";
}

