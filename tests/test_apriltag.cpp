// apriltagdetect (libapriltag 3): libapriltag's reference corners on real photos, the same
// markers as arucodetect on OpenCV's photo, canonical tag bitmaps, ArUco dictionaries as
// AprilTag families at four rotations, negatives, bad input; and the family builder itself.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include <dirent.h>
#include <apriltag/apriltag.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/error.hpp"

using uwtest::Found;

namespace {

double max_corner_error(const float *a, const float *b) {
  double e = 0;
  for (int k = 0; k < 4; ++k)
    e = std::max(e, (double) std::hypot(a[2 * k] - b[2 * k], a[2 * k + 1] - b[2 * k + 1]));
  return e;
}

cv::Point2f centre(const float *c) {
  return {(c[0] + c[2] + c[4] + c[6]) / 4, (c[1] + c[3] + c[5] + c[7]) / 4};
}

// The marker of `found` nearest to `c`; nullptr when none is within `radius`.
const Found *nearest(const std::vector<Found> &found, cv::Point2f c, float radius) {
  const Found *best = nullptr;
  double best_d = radius;
  for (const auto &f : found) {
    const double d = cv::norm(centre(f.corners) - c);
    if (d < best_d) best_d = d, best = &f;
  }
  return best;
}

std::vector<Found> detect(const std::string &element, const cv::Mat &bgr, const std::string &format = "GRAY8",
                          std::string *error = nullptr) {
  uwtest::RunResult r = uwtest::run_on_image(bgr, format, element);
  if (error) *error = r.error;
  else EXPECT_EQ(r.error, "") << element;
  if (r.buffers.empty()) return {};
  return uwtest::markers_of(r.buffers[0]);
}

// A grey frame straight into the detector (appsrc caps GRAY8; odd widths get padded rows).
std::vector<Found> detect_gray(const std::string &element, const cv::Mat &gray) {
  const std::string caps = "video/x-raw,format=GRAY8,width=" + std::to_string(gray.cols) +
                           ",height=" + std::to_string(gray.rows) + ",framerate=30/1";
  uwtest::RunResult r = uwtest::run_launch("appsrc name=src ! " + element + " ! appsink name=sink", {gray}, caps);
  EXPECT_EQ(r.error, "") << element;
  if (r.buffers.empty()) return {};
  return uwtest::markers_of(r.buffers[0]);
}

struct Reference {
  int id;
  float corners[8];  // uwar's convention: ArUco order, pixel centres at integers
};

// libapriltag's test .txt: "id, (x y), (x y), (x y), (x y)" in AprilTag order p[0..3],
// pixel centres at +0.5.
std::vector<Reference> read_reference(const std::string &path) {
  std::vector<Reference> out;
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    double p[4][2];
    Reference r;
    const int n = std::sscanf(line.c_str(), "%d, (%lf %lf), (%lf %lf), (%lf %lf), (%lf %lf)", &r.id, &p[0][0],
                              &p[0][1], &p[1][0], &p[1][1], &p[2][0], &p[2][1], &p[3][0], &p[3][1]);
    EXPECT_EQ(n, 9) << path << ": " << line;
    for (int k = 0; k < 4; ++k) {
      r.corners[2 * k] = (float) p[3 - k][0] - 0.5f;
      r.corners[2 * k + 1] = (float) p[3 - k][1] - 0.5f;
    }
    out.push_back(r);
  }
  return out;
}

bool rotation_symmetric(const cv::aruco::Dictionary &dict, int id) {
  cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict.bytesList.row(id), dict.markerSize), turned;
  for (auto rot : {cv::ROTATE_90_CLOCKWISE, cv::ROTATE_180}) {
    cv::rotate(bits, turned, rot);
    if (cv::countNonZero(bits != turned) == 0) return true;
  }
  return false;
}

}  // namespace

// ------------------------------------------------------------------ the family builder

// Our ArUco families use libapriltag's own bit layout: compare with its 4x4/5x5/6x6 tags.
TEST(AprilTagFamily, QuadrantOrderIsLibapriltags) {
  struct {
    int n;
    apriltag_family_t *(*create)();
    void (*destroy)(apriltag_family_t *);
  } natives[] = {{4, tag16h5_create, tag16h5_destroy}, {5, tag25h9_create, tag25h9_destroy},
                 {6, tag36h11_create, tag36h11_destroy}};
  for (auto &nat : natives) {
    apriltag_family_t *f = nat.create();
    auto order = uwar::detect::AprilTagFamily::quadrant_order(nat.n);
    ASSERT_EQ(order.size(), f->nbits);
    for (size_t i = 0; i < order.size(); ++i) {
      EXPECT_EQ((uint32_t) order[i].x, f->bit_x[i]) << nat.n << "x" << nat.n << " bit " << i;
      EXPECT_EQ((uint32_t) order[i].y, f->bit_y[i]) << nat.n << "x" << nat.n << " bit " << i;
    }
    nat.destroy(f);
  }
  // 7x7: 49 distinct cells, the centre last.
  auto order = uwar::detect::AprilTagFamily::quadrant_order(7);
  std::set<std::pair<int, int>> cells;
  for (auto p : order) cells.insert({p.x, p.y});
  EXPECT_EQ(cells.size(), 49u);
  EXPECT_EQ(order.back(), cv::Point(4, 4));
}

TEST(AprilTagFamily, ArucoGeometryAndCodes) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  auto fam = uwar::detect::AprilTagFamily::from_aruco(*dict, "DICT_6X6_50");
  const apriltag_family_t *f = fam->get();
  EXPECT_EQ(f->ncodes, 50u);
  EXPECT_EQ(f->nbits, 36u);
  EXPECT_EQ(f->width_at_border, 8);
  EXPECT_EQ(f->total_width, 10);
  EXPECT_FALSE(f->reversed_border);
  // Marker 0's first bit is its top-left data cell, white = 1.
  cv::Mat img;
  uwar::detect::cvaruco::draw_marker(*dict, 0, 8, img, 1);  // one pixel per cell, border included
  const bool white = img.at<uint8_t>(1, 1) > 127;
  EXPECT_EQ((f->codes[0] >> 35) & 1, white ? 1u : 0u);
  EXPECT_NE(f->codes[0], f->codes[1]);
}

TEST(AprilTagFamily, HammingIsCapped) {
  // ArUco: at the dictionary's maxCorrectionBits (OpenCV's own field).
  EXPECT_EQ(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_6X6_50"), "a")->hamming_limit(), 3);
  EXPECT_EQ(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_4X4_50"), "a")->hamming_limit(), 1);
  EXPECT_EQ(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_4X4_1000"), "a")->hamming_limit(), 0);
  EXPECT_EQ(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_ARUCO_ORIGINAL"), "a")->hamming_limit(), 0);
  // 7x7_1000 could correct 6, but a 3-bit table would hold 331M entries.
  EXPECT_EQ(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_7X7_1000"), "a")->hamming_limit(), 2);
  // tag36h11 could correct 5; 3 bits would take a 75M-entry table: libapriltag's default 2.
  EXPECT_EQ(uwar::detect::AprilTagFamily::native("tag36h11")->hamming_limit(), 2);
  EXPECT_EQ(uwar::detect::AprilTagFamily::native("tag16h5")->hamming_limit(), 2);
  EXPECT_EQ(uwar::detect::AprilTagFamily::native("tagStandard52h13")->hamming_limit(), 1);
  EXPECT_EQ(uwar::detect::AprilTagFamily::native("tagCustom48h12")->hamming_limit(), 1);
  uwar::detect::AprilTagParams p;
  p.max_hamming = 3;
  uwar::detect::AprilTagDetector det(uwar::detect::AprilTagFamily::native("tag25h9"), p);
  EXPECT_EQ(det.hamming(), 3);
  uwar::detect::AprilTagDetector det2(uwar::detect::AprilTagFamily::from_aruco(*uwar::detect::aruco_dictionary("DICT_5X5_250"), "a"), p);
  EXPECT_EQ(det2.hamming(), 2);
}

TEST(AprilTagFamily, BadNamesAndSizes) {
  try {
    uwar::detect::AprilTagFamily::resolve("tag99h1", "", nullptr);
    FAIL() << "no error";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find("tag99h1"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("tag36h11"), std::string::npos);  // names what is valid
  }
  cv::aruco::Dictionary big(cv::Mat(1, 8, CV_8UC4, cv::Scalar::all(0)), 8, 0);  // 8x8: 64 bits
  try {
    uwar::detect::AprilTagFamily::from_aruco(big, "big.yml");
    FAIL() << "no error";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find("big.yml"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("8x8"), std::string::npos) << e.what();
  }
  std::string family;
  auto f = uwar::detect::AprilTagFamily::resolve("tagCircle21h7", "", &family);
  EXPECT_EQ(family, "tagCircle21h7");
  EXPECT_EQ(f->get()->ncodes, 38u);
}

// ------------------------------------------------------------------ the element

// (a) libapriltag's own test: its saved detections with quad_decimate=1, refine_edges=false.
TEST(AprilTagDetect, ReproducesLibapriltagReferenceCorners) {
  UW_REQUIRE_DATA();
  int tags = 0;
  for (const char *name : {"33369213973_9d9bb4cc96_c", "34085369442_304b6bafd9_c"}) {
    const std::string base = std::string("markers/apriltag/") + name;
    // JPEG's own luma, as the reference decoder read it; 799 px wide: padded GRAY8 rows.
    cv::Mat gray = cv::imread(uwtest::data_path(base + ".jpg"), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(gray.empty()) << base;
    auto ref = read_reference(uwtest::data_path(base + ".txt"));
    ASSERT_FALSE(ref.empty());
    auto found = detect_gray("apriltagdetect dictionary=tag36h11 quad-decimate=1 refine-edges=false", gray);
    EXPECT_EQ(found.size(), ref.size()) << name;
    double worst = 0;
    for (const auto &r : ref) {
      const Found *f = nearest(found, centre(r.corners), 10);
      ASSERT_NE(f, nullptr) << name << ": no detection near reference tag at " << centre(r.corners);
      EXPECT_EQ(f->id, r.id);
      EXPECT_EQ(f->family, "tag36h11");
      const double e = max_corner_error(f->corners, r.corners);
      worst = std::max(worst, e);
      EXPECT_LE(e, 0.5) << name << " tag at " << centre(r.corners);
      ++tags;
    }
    std::printf("[ info ] %s: %zu tags, worst corner error %.4f px\n", name, ref.size(), worst);
  }
  EXPECT_EQ(tags, 37);
}

// (b) DICT_6X6_250 on OpenCV's photo: the markers arucodetect finds, where it finds them.
TEST(AprilTagDetect, SameMarkersAsArucodetectOnOpenCVPhoto) {
  UW_REQUIRE_DATA();
  cv::Mat img = uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg");
  auto aruco = detect("arucodetect dictionary=DICT_6X6_250", img);
  auto april = detect("apriltagdetect dictionary=DICT_6X6_250", img);
  ASSERT_EQ(aruco.size(), 6u);
  ASSERT_EQ(april.size(), aruco.size());
  std::map<int, Found> by_id;
  for (auto &f : april) by_id[f.id] = f;
  double worst = 0;
  for (auto &a : aruco) {
    ASSERT_TRUE(by_id.count(a.id)) << "apriltagdetect lacks id " << a.id;
    const double e = max_corner_error(by_id[a.id].corners, a.corners);
    worst = std::max(worst, e);
    EXPECT_LE(e, 1.5) << "id " << a.id;
    EXPECT_EQ(by_id[a.id].family, "DICT_6X6_250");
  }
  std::printf("[ info ] worst corner difference to arucodetect %.3f px\n", worst);
}

// (c) The canonical bitmaps, one pixel per cell: scaled up, on a white margin.
TEST(AprilTagDetect, CanonicalTagBitmaps) {
  UW_REQUIRE_DATA();
  const int scale = 16, margin = 48;
  int images = 0;
  for (auto fam : {std::pair<const char *, const char *>{"tag16_05", "tag16h5"}, {"tag25_09", "tag25h9"},
                   {"tag36_11", "tag36h11"}}) {
    for (int id = 0; id < 10; ++id) {
      char file[64];
      std::snprintf(file, sizeof file, "markers/tagimgs/%s_%05d.png", fam.first, id);
      cv::Mat bmp = cv::imread(uwtest::data_path(file), cv::IMREAD_GRAYSCALE);
      ASSERT_FALSE(bmp.empty()) << file;
      cv::Mat big, img;
      cv::resize(bmp, big, cv::Size(), scale, scale, cv::INTER_NEAREST);
      cv::copyMakeBorder(big, img, margin, margin, margin, margin, cv::BORDER_CONSTANT, cv::Scalar(255));
      auto found = detect_gray(std::string("apriltagdetect dictionary=") + fam.second, img);
      ASSERT_EQ(found.size(), 1u) << file;
      EXPECT_EQ(found[0].id, id) << file;
      EXPECT_EQ(found[0].family, fam.second);
      // The black border starts one cell in (the bitmap has a one-cell white ring); its
      // outer corners lie on pixel edges, half a pixel off the pixel centres.
      const float lo = margin + scale - 0.5f, hi = margin + (bmp.cols - 1) * scale - 0.5f;
      const float want[8] = {lo, lo, hi, lo, hi, hi, lo, hi};
      EXPECT_LE(max_corner_error(found[0].corners, want), 0.5) << file;
      ++images;
    }
  }
  EXPECT_EQ(images, 30);
}

// (d) ArUco dictionaries as AprilTag families: ids and corner order as arucodetect, at
// four rotations, and the top-left corner where the marker was drawn.
TEST(AprilTagDetect, ArucoFamiliesAtFourRotations) {
  const int side = 96, cell = 160;
  for (const char *name : {"DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL"}) {
    auto dict = uwar::detect::aruco_dictionary(name);
    const int n = dict->bytesList.rows;
    // A marker that looks the same turned by 180 degrees has no defined corner order
    // (DICT_ARUCO_ORIGINAL's last one does): take the last one that has one.
    int last = n - 1;
    while (last > 1 && rotation_symmetric(*dict, last)) --last;
    const int ids[] = {0, 1, n / 2, last};
    cv::Mat img(4 * cell, 4 * cell, CV_8UC1, cv::Scalar(255));
    // Where each drawn marker's own top-left corner ends up after rotating it.
    std::vector<std::pair<int, cv::Point2f>> placed;
    for (int r = 0; r < 4; ++r) {
      for (int i = 0; i < 4; ++i) {
        cv::Mat m;
        uwar::detect::cvaruco::draw_marker(*dict, ids[i], side, m);
        const int x = r * cell + (cell - side) / 2, y = i * cell + (cell - side) / 2;
        cv::Point2f tl(x - 0.5f, y - 0.5f);
        if (r == 1) cv::rotate(m, m, cv::ROTATE_90_CLOCKWISE), tl = {x + side - 0.5f, y - 0.5f};
        if (r == 2) cv::rotate(m, m, cv::ROTATE_180), tl = {x + side - 0.5f, y + side - 0.5f};
        if (r == 3) cv::rotate(m, m, cv::ROTATE_90_COUNTERCLOCKWISE), tl = {x - 0.5f, y + side - 0.5f};
        m.copyTo(img(cv::Rect(x, y, side, side)));
        placed.push_back({ids[i], tl});
      }
    }
    cv::Mat bgr;
    cv::cvtColor(img, bgr, cv::COLOR_GRAY2BGR);
    auto april = detect(std::string("apriltagdetect dictionary=") + name, bgr);
    auto aruco = detect(std::string("arucodetect dictionary=") + name, bgr);
    EXPECT_EQ(april.size(), 16u) << name;
    EXPECT_EQ(aruco.size(), 16u) << name;
    for (size_t k = 0; k < placed.size(); ++k) {
      const int r = (int) k / 4;
      const float x0 = r * cell, y0 = (k % 4) * cell;
      const cv::Point2f c(x0 + cell / 2.f - 0.5f, y0 + cell / 2.f - 0.5f);
      const Found *a = nearest(april, c, side / 2.f);
      const Found *o = nearest(aruco, c, side / 2.f);
      ASSERT_NE(a, nullptr) << name << " id " << placed[k].first << " rotation " << r;
      EXPECT_EQ(a->id, placed[k].first) << name << " rotation " << r;
      EXPECT_LE(cv::norm(cv::Point2f(a->corners[0], a->corners[1]) - placed[k].second), 1.0)
          << name << " id " << a->id << " rotation " << r << ": top-left corner";
      if (o) {
        EXPECT_EQ(a->id, o->id) << name << " rotation " << r;
        EXPECT_LE(max_corner_error(a->corners, o->corners), 1.5) << name << " id " << a->id << " rotation " << r;
      }
    }
  }
}

// (e) Nothing on real underwater photos, with the default dictionary and with tag36h11.
TEST(AprilTagDetect, NothingOnUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  int images = 0;
  for (const char *sub : {"underwater/suim", "underwater/euvp"}) {
    DIR *d = opendir(uwtest::data_path(sub).c_str());
    ASSERT_NE(d, nullptr);
    while (dirent *e = readdir(d)) {
      std::string n = e->d_name;
      if (n.size() < 4 || (n.substr(n.size() - 4) != ".jpg" && n.substr(n.size() - 4) != ".png")) continue;
      cv::Mat img = uwtest::load_bgr(std::string(sub) + "/" + n);
      for (const char *el : {"apriltagdetect", "apriltagdetect dictionary=tag36h11 quad-decimate=1"}) {
        auto found = detect(el, img, "I420");
        EXPECT_TRUE(found.empty()) << el << " found " << found.size() << " markers on " << n;
      }
      ++images;
    }
    closedir(d);
  }
  EXPECT_GE(images, 30);
}

TEST(AprilTagDetect, DictionaryFileWithTooLargeMarkersFailsToStart) {
  const std::string path = ::testing::TempDir() + "/uw_dict_8x8.yml";
  std::ofstream(path) << "%YAML:1.0\nnmarkers: 1\nmarkersize: 8\nmaxCorrectionBits: 0\nmarker_0: \""
                      << std::string(64, '1') << "\"\n";
  std::string error;
  detect("apriltagdetect dictionary-file=" + path, cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(255)), "GRAY8",
         &error);
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("8x8"), std::string::npos) << error;
}

TEST(AprilTagDetect, PropertiesHaveLibapriltagDefaults) {
  GstElement *e = gst_element_factory_make("apriltagdetect", nullptr);
  ASSERT_NE(e, nullptr);
  gdouble decimate = 0, sigma = 1, sharpening = 0;
  gint threads = 0, hamming = 0;
  gboolean refine = FALSE;
  gint dict = -1;
  g_object_get(e, "quad-decimate", &decimate, "quad-sigma", &sigma, "threads", &threads, "refine-edges", &refine,
               "decode-sharpening", &sharpening, "max-hamming", &hamming, "dictionary", &dict, nullptr);
  apriltag_detector_t *td = apriltag_detector_create();
  EXPECT_DOUBLE_EQ(decimate, td->quad_decimate);
  EXPECT_DOUBLE_EQ(sigma, td->quad_sigma);
  EXPECT_EQ(threads, td->nthreads);
  EXPECT_EQ((bool) refine, td->refine_edges);
  EXPECT_DOUBLE_EQ(sharpening, td->decode_sharpening);
  EXPECT_EQ(hamming, 2);  // apriltag_detector_add_family's
  GEnumValue *dict_value = g_enum_get_value(G_ENUM_CLASS(g_type_class_peek(
      G_PARAM_SPEC_VALUE_TYPE(g_object_class_find_property(G_OBJECT_GET_CLASS(e), "dictionary")))), dict);
  ASSERT_NE(dict_value, nullptr);
  EXPECT_STREQ(dict_value->value_nick, "DICT_6X6_50");
  apriltag_detector_destroy(td);
  gst_object_unref(e);
}

// libapriltag blurs and decimates copies: the frame it was handed comes out unchanged, and
// more threads find the same markers.
TEST(AprilTagDetect, SettingsKeepPixelsAndResults) {
  cv::Mat gray(480, 641, CV_8UC1, cv::Scalar(200));  // odd width: padded rows
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  for (int i = 0; i < 3; ++i) {
    cv::Mat m;
    uwar::detect::cvaruco::draw_marker(*dict, i, 100 + 20 * i, m);
    cv::rectangle(gray, cv::Rect(40 + 200 * i - 20, 120, m.cols + 40, m.rows + 40), cv::Scalar(255), cv::FILLED);
    m.copyTo(gray(cv::Rect(40 + 200 * i, 140, m.cols, m.rows)));
  }
  cv::Mat noise(gray.size(), CV_8UC1);
  cv::randu(noise, 0, 12);
  gray += noise;
  const std::string caps = "video/x-raw,format=GRAY8,width=641,height=480,framerate=30/1";
  std::vector<Found> ref;
  for (const char *props : {"", "quad-sigma=0.8 quad-decimate=1", "quad-sigma=-0.8 quad-decimate=1.5",
                            "threads=2", "threads=2 quad-decimate=1 refine-edges=false decode-sharpening=0"}) {
    uwtest::RunResult r = uwtest::run_launch(std::string("appsrc name=src ! apriltagdetect ") + props +
                                             " ! appsink name=sink", {gray}, caps);
    ASSERT_EQ(r.error, "") << props;
    ASSERT_EQ(r.buffers.size(), 1u);
    GstMapInfo map;
    gst_buffer_map(r.buffers[0], &map, GST_MAP_READ);
    bool same = true;
    for (int y = 0; y < gray.rows && same; ++y) same = memcmp(map.data + y * 644, gray.ptr(y), gray.cols) == 0;
    gst_buffer_unmap(r.buffers[0], &map);
    EXPECT_TRUE(same) << props << ": the detector changed pixels";
    auto found = uwtest::markers_of(r.buffers[0]);
    std::set<int> ids;
    for (auto &f : found) ids.insert(f.id);
    EXPECT_EQ(ids, (std::set<int>{0, 1, 2})) << props;
    if (ref.empty()) ref = found;
    for (auto &f : found) {
      for (auto &g : ref) {
        if (f.id == g.id) {
          EXPECT_LE(max_corner_error(f.corners, g.corners), 1.0) << props << " id " << f.id;
        }
      }
    }
  }
}

// Frames around the smallest size a tag fits in, at every decimation: no marker, no crash.
TEST(AprilTagDetect, SmallFramesAtAnyDecimation) {
  for (cv::Size sz : {cv::Size(10, 10), cv::Size(11, 13), cv::Size(33, 10), cv::Size(10, 40), cv::Size(17, 17)}) {
    cv::Mat gray(sz, CV_8UC1);
    cv::randu(gray, 0, 256);
    for (const char *props : {"quad-decimate=1", "quad-decimate=1.5", "quad-decimate=32 quad-sigma=2",
                              "dictionary=tagStandard41h12 quad-decimate=4"}) {
      const std::string caps = "video/x-raw,format=GRAY8,width=" + std::to_string(sz.width) +
                               ",height=" + std::to_string(sz.height) + ",framerate=30/1";
      uwtest::RunResult r = uwtest::run_launch(std::string("appsrc name=src ! apriltagdetect ") + props +
                                               " ! appsink name=sink", {gray}, caps);
      EXPECT_EQ(r.error, "") << sz << " " << props;
      ASSERT_EQ(r.buffers.size(), 1u) << sz << " " << props;
      EXPECT_TRUE(uwtest::markers_of(r.buffers[0]).empty()) << sz << " " << props;
    }
  }
}

TEST(AprilTagDetect, FramesTooWideForLibapriltagAreAnErrorNotAnAbort) {
  // Before: libapriltag's assert(w < 32768) aborted the process on a 32768x64 GRAY8 frame at
  // quad-decimate=1. Now an error gives the reason; decimated below the limit, it is searched.
  cv::Mat gray(64, 32768, CV_8UC1, cv::Scalar(128));
  const std::string caps = "video/x-raw,format=GRAY8,width=32768,height=64,framerate=30/1";
  uwtest::RunResult r = uwtest::run_launch("appsrc name=src ! apriltagdetect quad-decimate=1 ! appsink name=sink",
                                           {gray}, caps);
  EXPECT_NE(r.error.find("libapriltag takes sides below 32768 px after decimation"), std::string::npos) << r.error;
  EXPECT_NE(r.error.find("raise quad-decimate"), std::string::npos) << r.error;
  uwtest::RunResult ok = uwtest::run_launch("appsrc name=src ! apriltagdetect quad-decimate=2 ! appsink name=sink",
                                            {gray}, caps);
  EXPECT_EQ(ok.error, "");
  ASSERT_EQ(ok.buffers.size(), 1u);
  EXPECT_TRUE(uwtest::markers_of(ok.buffers[0]).empty());
}
