// The fuzzers' findings in uwar-core's parsers, as plain tests: each regression input of
// tests/fuzz/corpus/ is refused with a uwar::Error naming the problem, and the hand-made
// valid seeds next to them still parse (so the corpora stay meaningful).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/render/model.hpp"
#include "uwar/scene/scene.hpp"

namespace {

std::string corpus(const std::string &target, const std::string &name) {
  return std::string(UWAR_SOURCE_DIR) + "/tests/fuzz/corpus/" + target + "/" + name;
}

template <typename F>
std::string error_of(F &&f) {
  try {
    f();
  } catch (const uwar::Error &e) {
    return e.what();
  }
  return "(no uwar::Error)";
}

TEST(FuzzRegressions, CalibrationWidthBeyondIntIsRefused) {
  // Was undefined behaviour: (int) 1e300 in the ROS reader.
  const std::string f = corpus("calibration_file", "regression-ros-width-1e300.bin");
  const std::string e = error_of([&] { uwar::pose::load_calibration(f); });
  EXPECT_NE(e.find(f), std::string::npos) << e;
  EXPECT_NE(e.find("image_width"), std::string::npos) << e;
}

TEST(FuzzRegressions, CalibrationWithInfiniteFocalLengthIsRefused) {
  // Was accepted: inf passes "fx > 0" and poisoned every pose.
  const std::string e = error_of([] { uwar::pose::load_calibration(corpus("calibration_file", "regression-opencv-fx-inf.bin")); });
  EXPECT_NE(e.find("camera_matrix: every entry must be a finite number"), std::string::npos) << e;
}

TEST(FuzzRegressions, BoardCornersMustBeFinite) {
  for (const char *name : {"regression-corner-nan.bin", "regression-corner-beyond-float.bin"}) {
    const std::string e = error_of([&] { uwar::pose::load_board_file(corpus("board_file", name)); });
    EXPECT_NE(e.find("marker 0 (id 0): corners must be finite numbers"), std::string::npos) << name << ": " << e;
  }
}

TEST(FuzzRegressions, ModelVertexBeyondFloatIsRefusedWithItsLine) {
  const std::string e = error_of([] { uwar::render::load_obj(corpus("model_file", "regression-vertex-beyond-float.bin")); });
  EXPECT_NE(e.find("line 1: expected 'v x y z'"), std::string::npos) << e;
}

TEST(FuzzRegressions, MarkerLengthIdBeyondIntIsRefused) {
  // Was silently wrapped to id 0.
  const std::string e = error_of([] { uwar::pose::parse_marker_lengths("4294967296:0.1"); });
  EXPECT_NE(e.find("'4294967296:0.1'"), std::string::npos) << e;
  EXPECT_EQ(uwar::pose::parse_marker_lengths("2147483647:0.1").count(2147483647), 1u);
}

TEST(FuzzRegressions, SettingsReadersRefuseNulBytes) {
  // NUL bytes: OpenCV 4.6's YAML parser threw std::length_error (not cv::Exception), which
  // escaped all four readers when they used FileStorage; its XML parser dereferenced a null
  // pointer. uwar's own reader (uwar/io/storage_file.hpp) refuses them first.
  for (const char *name : {"regression-nul-bytes-length-error.bin", "regression-nul-bytes-xml-segv.bin"}) {
    const std::string board = corpus("board_file", name);
    EXPECT_NE(error_of([&] { uwar::pose::load_board_file(board); }).find("holds a NUL byte"), std::string::npos);
    const std::string calib = corpus("calibration_file", name);
    EXPECT_NE(error_of([&] { uwar::pose::load_calibration(calib); }).find("holds a NUL byte"), std::string::npos);
    const std::string dict = corpus("dictionary_file", name);
    EXPECT_NE(error_of([&] { uwar::detect::load_aruco_dictionary(dict); }).find("holds a NUL byte"), std::string::npos);
    const std::string params = corpus("params_file", name);
    cv::aruco::DetectorParameters p;
    EXPECT_NE(error_of([&] { uwar::detect::load_detector_parameters(params, p); }).find("holds a NUL byte"), std::string::npos);
  }
}

TEST(FuzzRegressions, SettingsReadersRefuseWhatHungOpenCv) {
  // "----x" twice: OpenCV 4.6's YAML reader never returned (found by fuzz_calibration_file).
  const std::string calib = corpus("calibration_file", "regression-yaml-dashes-hang.bin");
  EXPECT_NE(error_of([&] { uwar::pose::load_calibration(calib); }).find("line 2: '---' must be followed by a blank"),
            std::string::npos);
  const std::string board = corpus("board_file", "regression-yaml-dashes-hang.bin");
  EXPECT_NE(error_of([&] { uwar::pose::load_board_file(board); }).find("'---' must be"), std::string::npos);
  const std::string dict = corpus("dictionary_file", "regression-yaml-dashes-hang.bin");
  EXPECT_NE(error_of([&] { uwar::detect::load_aruco_dictionary(dict); }).find("'---' must be"), std::string::npos);
  cv::aruco::DetectorParameters p;
  const std::string params = corpus("params_file", "regression-yaml-dashes-hang.bin");
  EXPECT_NE(error_of([&] { uwar::detect::load_detector_parameters(params, p); }).find("'---' must be"), std::string::npos);
}

TEST(FuzzRegressions, StrayClosingBracketsAreRefusedWithTheirLine) {
  // A ']' or '}' closing nothing, then more content: OpenCV 4.6's YAML reader never returned.
  const std::string board = corpus("board_file", "regression-yaml-stray-bracket-hang.bin");
  const std::string e = error_of([&] { uwar::pose::load_board_file(board); });
  EXPECT_NE(e.find(board + "': line 3: unexpected text after the closing ']'"), std::string::npos) << e;
  // The calibration ones (a stray bracket; several "---" documents) are refused at their
  // first line that is not UTF-8 text.
  for (const char *name : {"regression-yaml-stray-bracket-hang.bin", "regression-yaml-two-documents-hang.bin"}) {
    const std::string calib = corpus("calibration_file", name);
    EXPECT_NE(error_of([&] { uwar::pose::load_calibration(calib); }).find(calib + "': line 3: is not valid UTF-8"),
              std::string::npos);
  }
  // board_file's 5th run: "markers:@" then a line starting with a backquote hung
  // cv::FileStorage::open; uwar's reader reads "markers:@" as a value, and the next line
  // cannot follow it.
  const std::string backquote = corpus("board_file", "regression-yaml-backquote-hang.bin");
  EXPECT_NE(error_of([&] { uwar::pose::load_board_file(backquote); }).find("line 3: unexpected content"), std::string::npos);
  // Brackets inside quotes and comments are text.
  const std::string ok = std::string(::testing::TempDir()) + "/quoted-brackets.yml";
  FILE *out = std::fopen(ok.c_str(), "w");
  std::fputs("%YAML:1.0\n---\nname: \"a ] b\"  # a } comment\nmarkers:\n"
             "  - { id: 0, corners: [[0, 0, 0], [1, 0, 0], [1, -1, 0], [0, -1, 0]] }\n", out);
  std::fclose(out);
  EXPECT_EQ(uwar::pose::load_board_file(ok)[0].name, "a ] b");
}

TEST(FuzzRegressions, CalibrationMatrixSizeIsCheckedBeforeItsData) {
  // rows read as a huge number: OpenCV tried to allocate 48 GB before reading the data.
  // The fuzzer's input is high bytes before "3" (refused as not UTF-8); the size check
  // itself is exercised by the same header written as plain digits.
  const std::string e = error_of([] { uwar::pose::load_calibration(corpus("calibration_file", "regression-matrix-rows-oom.bin")); });
  EXPECT_NE(e.find("line 6: is not valid UTF-8"), std::string::npos) << e;
  const std::string huge = std::string(::testing::TempDir()) + "/rows-huge.yml";
  FILE *out = std::fopen(huge.c_str(), "w");
  std::fputs("%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 2000000000\n   cols: 3\n   dt: d\n"
             "   data: [ 600., 0., 319.5, 0., 600., 239.5, 0., 0., 1. ]\n"
             "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
             "   data: [ -0.1, 0.01, 0., 0., 0. ]\n", out);
  std::fclose(out);
  const std::string h = error_of([&] { uwar::pose::load_calibration(huge); });
  EXPECT_NE(h.find("camera_matrix: rows x cols must be 1 to 9 entries"), std::string::npos) << h;
}

TEST(FuzzRegressions, TrajectoryValuesAreBounded) {
  // A camera 4e56 m away gave infinite truth corners.
  const std::string e = error_of([] { uwar::scene::load_trajectory(corpus("trajectory_file", "regression-position-4e56.bin")); });
  EXPECT_NE(e.find("line 1: position (m) and rotation (rad) must be within +-1000"), std::string::npos) << e;
}

TEST(FuzzSeeds, HandMadeSeedsParse) {
  for (const char *n : {"opencv.yml", "opencv.xml", "opencv.json", "ros.yaml", "ros-flow.yaml"}) {
    const uwar::pose::Calibration c = uwar::pose::load_calibration(corpus("calibration_file", n));
    EXPECT_GT(c.fx(), 0) << n;
  }
  EXPECT_EQ(uwar::pose::load_calibration(corpus("calibration_file", "ros.yaml")).distortion[3], 0.00002);
  EXPECT_EQ(uwar::pose::load_board_file(corpus("board_file", "one.yml"))[0].markers.size(), 2u);
  const auto boards = uwar::pose::load_board_file(corpus("board_file", "several.yml"));
  ASSERT_EQ(boards.size(), 2u);
  EXPECT_FALSE(boards[0].planar);
  EXPECT_EQ(boards[1].family, "tag36h11");
  EXPECT_EQ(uwar::pose::load_board_file(corpus("board_file", "board.xml"))[0].markers.count(5), 1u);
  const auto json_boards = uwar::pose::load_board_file(corpus("board_file", "board.json"));
  EXPECT_EQ(json_boards[0].name, "villa");
  EXPECT_EQ(json_boards[0].markers.size(), 2u);
  for (const char *n : {"small.yml", "small.xml", "small.json"}) {
    const auto dict = uwar::detect::load_aruco_dictionary(corpus("dictionary_file", n));
    EXPECT_EQ(dict->bytesList.rows, 2) << n;
    EXPECT_EQ(dict->maxCorrectionBits, 1) << n;
  }
  for (const char *n : {"params.xml", "params.json"}) {
    cv::aruco::DetectorParameters p;
    EXPECT_TRUE(uwar::detect::load_detector_parameters(corpus("params_file", n), p).empty()) << n;
    EXPECT_EQ(p.adaptiveThreshWinSizeMin, 5) << n;
    EXPECT_DOUBLE_EQ(p.adaptiveThreshConstant, 6.5) << n;
    EXPECT_TRUE(p.detectInvertedMarker) << n;
  }
  const uwar::render::Model cube = uwar::render::load_obj(corpus("model_file", "cube.obj"));
  EXPECT_EQ(cube.vertices.size(), 8u);
  EXPECT_EQ(cube.faces.size(), 5u);
  EXPECT_EQ(cube.faces[4].vertices, (std::vector<int>{4, 5, 6, 7}));  // negative indices
  EXPECT_EQ(uwar::scene::load_trajectory(corpus("trajectory_file", "approach.csv")).size(), 3u);
  EXPECT_EQ(uwar::scene::load_trajectory(corpus("trajectory_file", "spaces.csv")).size(), 2u);
}

}  // namespace

TEST(FuzzRegressions, InvalidUtf8IsRefusedWithItsLine) {
  // Stray 0xFF bytes in a garbled YAML file: OpenCV 4.6's YAML reader never returned
  // (found by fuzz_board_file); YAML, XML and JSON are UTF-8 text, so such a file is refused.
  const std::string board = corpus("board_file", "regression-invalid-utf8-hang.bin");
  const std::string e = error_of([&] { uwar::pose::load_board_file(board); });
  EXPECT_NE(e.find("line 3: is not valid UTF-8"), std::string::npos) << e;
  EXPECT_NE(e.find("regression-invalid-utf8-hang.bin"), std::string::npos) << e;
}
