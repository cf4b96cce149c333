// uwar's reader of YAML/JSON/XML settings files (lib/core/uwar/io/storage_file.hpp): what
// OpenCV's FileStorage writes reads back the same, hand-written YAML and ROS files read, and
// everything else is an error with its line.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include <opencv2/core.hpp>

#include "testutil.h"
#include "uwar/detect/aruco_parameters.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/io/storage_file.hpp"

namespace {

using uwar::io::StorageNode;

StorageNode parse(const std::string &text) { return uwar::io::parse_storage_text(text, "t.yml", "test file"); }

std::string error_of(const std::string &text) {
  try {
    parse(text);
  } catch (const uwar::Error &e) {
    return e.what();
  }
  return "(no uwar::Error)";
}

std::string tmp(const std::string &name) { return std::string(::testing::TempDir()) + "/" + name; }

// text written to path and given to load(path): the uwar::Error it throws, or a marker.
template <typename Load>
std::string error_loading(const std::string &path, const std::string &text, Load &&load) {
  FILE *f = std::fopen(path.c_str(), "w");
  std::fputs(text.c_str(), f);
  std::fclose(f);
  try {
    load(path);
  } catch (const uwar::Error &e) {
    return e.what();
  }
  return "(no uwar::Error)";
}

std::vector<double> numbers(const StorageNode &n) {
  std::vector<double> out;
  for (const StorageNode &i : n.items) {
    double v = NAN;
    EXPECT_TRUE(i.number(&v)) << i.text;
    out.push_back(v);
  }
  return out;
}

// The same matrices and values written by OpenCV in each format read back identically.
TEST(StorageFile, ReadsWhatOpenCvWrites) {
  const cv::Mat k = (cv::Mat_<double>(3, 3) << 1400.25, 0, 959.5, 0, 1399.75, 539.5, 0, 0, 1);
  const cv::Mat d = (cv::Mat_<double>(1, 5) << -0.125, 0.0625, 1e-5, -2e-4, 0.5);
  for (const char *ext : {".yml", ".xml", ".json"}) {
    const std::string path = tmp(std::string("opencv-written") + ext);
    {
      cv::FileStorage fs(path, cv::FileStorage::WRITE);
      fs << "image_width" << 1920 << "camera_name" << "left cam";
      fs << "camera_matrix" << k << "distortion_coefficients" << d;
      fs << "corners" << "[" << std::vector<double>{0.5, -0.5, 0} << std::vector<double>{1, 2, 3} << "]";
      fs << "board" << "{" << "id" << 7 << "name" << "a: b # c" << "}";
      fs << "rvecs" << std::vector<cv::Mat>{k, d};  // tagged list entries
      fs << "quote" << "He said \"hi\" #1";
      fs << "empty" << cv::Mat();
    }
    const StorageNode root = uwar::io::read_storage_file(path, "test file");
    ASSERT_TRUE(root.is_map()) << ext;
    long long w = 0;
    EXPECT_TRUE(root.find("image_width")->integer(&w, 0, 100000)) << ext;
    EXPECT_EQ(w, 1920);
    EXPECT_EQ(root.find("camera_name")->text, "left cam") << ext;
    const StorageNode *km = root.find("camera_matrix");
    ASSERT_NE(km, nullptr);
    EXPECT_EQ(km->type, "opencv-matrix") << ext;
    EXPECT_EQ(km->find("dt")->text, "d") << ext;
    EXPECT_EQ(numbers(*km->find("data")), std::vector<double>(k.begin<double>(), k.end<double>())) << ext;
    EXPECT_EQ(numbers(*root.find("distortion_coefficients")->find("data")),
              std::vector<double>(d.begin<double>(), d.end<double>())) << ext;
    const StorageNode *corners = root.find("corners");
    ASSERT_TRUE(corners && corners->is_sequence()) << ext;
    ASSERT_EQ(corners->items.size(), 2u) << ext;
    EXPECT_EQ(numbers(corners->items[1]), (std::vector<double>{1, 2, 3})) << ext;
    EXPECT_EQ(root.find("board")->find("name")->text, "a: b # c") << ext;
    const StorageNode *rvecs = root.find("rvecs");
    ASSERT_TRUE(rvecs && rvecs->is_sequence() && rvecs->items.size() == 2) << ext;
    EXPECT_EQ(rvecs->items[1].type, "opencv-matrix") << ext;
    EXPECT_EQ(numbers(*rvecs->items[1].find("data")), std::vector<double>(d.begin<double>(), d.end<double>())) << ext;
    EXPECT_EQ(root.find("quote")->text, "He said \"hi\" #1") << ext;
    EXPECT_TRUE(root.find("empty")) << ext;
    std::remove(path.c_str());
  }
}

TEST(StorageFile, HandWrittenYaml) {
  const StorageNode r = parse(
      "# a board\n"
      "boards:\n"
      "- name: 'it''s'   # compact list at the key's indentation\n"
      "  markers:\n"
      "    - id: 3\n"
      "      corners: [[0, 0, 0.1],\n"
      "                [0.1, 0, 0.1], [0.1, 0, 0], [0, 0, 0]]\n"
      "    - {id: 4, corners: [], note: \"tab\\there \\u00e9\"}\n"
      "- - nested\n"
      "  - list\n"
      "empty:\n"
      "url: http://x/y#z\n"
      "villa: 'Villa ''B'' #2'  # quotes doubled, then a comment\n"
      "emoji: \"\\ud83d\\ude00\"\n");
  const StorageNode &boards = *r.find("boards");
  ASSERT_EQ(boards.items.size(), 2u);
  EXPECT_EQ(boards.items[0].find("name")->text, "it's");
  const StorageNode &m = *boards.items[0].find("markers");
  ASSERT_EQ(m.items.size(), 2u);
  EXPECT_EQ(m.items[0].find("corners")->items.size(), 4u);
  EXPECT_EQ(m.items[0].find("corners")->line, 6);
  EXPECT_EQ(m.items[1].find("note")->text, "tab\there \xc3\xa9");
  EXPECT_EQ(boards.items[1].items[1].text, "list");
  EXPECT_EQ(r.find("empty")->kind, StorageNode::Kind::Empty);
  EXPECT_EQ(r.find("url")->text, "http://x/y#z");
  EXPECT_EQ(r.find("villa")->text, "Villa 'B' #2");
  EXPECT_EQ(r.find("emoji")->text, "\xf0\x9f\x98\x80");  // a JSON surrogate pair, U+1F600
}

TEST(StorageFile, NumbersAreUnquotedAndFinite) {
  const StorageNode r = parse("a: 1.\nb: \"2\"\nc: .NaN\nd: 1e999\ne: -3\nf: 2.5\n");
  double v;
  long long i;
  EXPECT_TRUE(r.find("a")->number(&v));
  EXPECT_FALSE(r.find("b")->number(&v));  // a string
  EXPECT_FALSE(r.find("c")->number(&v));
  EXPECT_FALSE(r.find("d")->number(&v));
  EXPECT_TRUE(r.find("e")->integer(&i, -5, 5));
  EXPECT_FALSE(r.find("e")->integer(&i, 0, 5));
  EXPECT_FALSE(r.find("f")->integer(&i, 0, 5));
}

struct Bad {
  const char *text;
  const char *error;
};

// Each malformed input gives its line and what is wrong.
TEST(StorageFile, MalformedInputNamesItsLine) {
  const Bad cases[] = {
      {"a: 1\n  b: 2\n", "line 2: unexpected indentation"},
      {"a: 1\na: 2\n", "line 2: the key 'a' appears twice"},
      {"a: [1, 2\nb: 3\n", "line 2: expected ',' or ']'"},
      {"a: [1, 2\n", "line 1: the '[' opened on line 1 is not closed"},
      {"a: {b: 1}}\n", "line 1: unexpected text after the closing '}'"},
      {"a: ]\n", "expected a value, found ']'"},
      {"a: \"open\n", "line 1: a quoted value is not closed"},
      {"a: \"\\q\"\n", "unknown escape '\\q'"},
      {"a: |\n  text\n", "block scalars"},
      {"a: &x 1\nb: *x\n", "anchors and aliases"},
      {"this: is: not [yaml\n", "': ' inside a plain value"},
      {"a: 1\n- b\n", "line 2: a '- ' list entry among the keys"},
      {"a:\n\t- 1\n", "line 2: a tab in the indentation"},
      {"%YAML:1.0\n---\na: 1\n---\nb: 2\n", "line 4: a second YAML document"},
      {"%YAML:1.0\n----x\n", "line 2: '---' must be followed by a blank"},
      {"a: 1\n...\nb: 2\n", "line 3: content after the document's end"},
      {"", "line 1: holds no settings"},
      {"# only a comment\n", "holds no settings"},
      {"a: 1\nb\n", "line 2: expected 'key: value'"},
      {"{\"a\": 1, \"a\": 2}", "the key 'a' appears twice"},
      {"{\"a\" 1}", "expected ':' after the key 'a'"},
      {"a: 1\nb: \x01\xff\n", "line 2: is not valid UTF-8"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<a>1</b>\n</opencv_storage>\n", "line 3: </b> closes <a>"},
      {"<?xml version=\"1.0\"?>\n<opencv_storage>\n<a>1\n", "line 3: <a> is not closed"},
      {"<opencv_storage><a>1<b>2</b></a></opencv_storage>", "<a> mixes text and elements"},
      {"<opencv_storage><a><_>1</_><b>2</b></a></opencv_storage>", "<a> mixes <_> entries and named elements"},
      {"<opencv_storage><a>1</a><a>2</a></opencv_storage>", "<a> appears twice"},
      {"<opencv_storage><a>&bogus;</a></opencv_storage>", "an unknown entity"},
      {"<opencv_storage>\n<!DOCTYPE x>\n</opencv_storage>", "line 2: DTDs, CDATA"},
      {"<storage><a>1</a></storage>", "the root element is <storage>, expected <opencv_storage>"},
      {"<opencv_storage></opencv_storage>\n<more/>", "line 2: content after </opencv_storage>"},
  };
  for (const Bad &b : cases) {
    const std::string e = error_of(b.text);
    EXPECT_NE(e.find(b.error), std::string::npos) << "input: " << b.text << "\nerror: " << e;
    EXPECT_EQ(e.rfind("test file 't.yml': line ", 0), 0u) << e;
  }
  std::string nul = "a: 1\nb: x";
  nul += '\0';
  EXPECT_NE(error_of(nul).find("line 2: holds a NUL byte"), std::string::npos);
}

TEST(StorageFile, NestingAndSizeAreBounded) {
  std::string deep(200, '[');
  deep = "a: " + deep + std::string(200, ']') + "\n";
  EXPECT_NE(error_of(deep).find("nested deeper than 64 levels"), std::string::npos);
  std::string xml = "<opencv_storage>";
  for (int i = 0; i < 100; ++i) xml += "<a>";
  EXPECT_NE(error_of(xml).find("nested deeper than 64 levels"), std::string::npos);
  std::string block;
  for (int i = 0; i < 100; ++i) block += std::string(i, ' ') + "k:\n";
  EXPECT_NE(error_of(block).find("nested deeper than 64 levels"), std::string::npos);
  EXPECT_NE(error_of(std::string(uwar::io::kMaxStorageFileBytes + 1, ' ')).find("is larger than 8 MB"), std::string::npos);
  // Values are bounded too: memory stays small whatever fits in 8 MB.
  std::string many = "a: [";
  for (size_t i = 0; i <= uwar::io::kMaxStorageValues; ++i) many += "0,";
  EXPECT_NE(error_of(many + "0]\n").find("holds more than 300000 values"), std::string::npos);
  std::string lines;
  for (size_t i = 0; i <= uwar::io::kMaxStorageValues; ++i) lines += "-\n";
  EXPECT_NE(error_of(lines).find("holds more than 300000 lines"), std::string::npos);
  const std::string dir = ::testing::TempDir();
  try {
    uwar::io::read_storage_file(dir, "test file");
    ADD_FAILURE() << "a directory was read";
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

TEST(StorageFile, OpenCvSampleFilesRead) {
  UW_REQUIRE_DATA();
  // OpenCV's own samples: the detector parameters (with keys that are not parameters), the
  // tutorial camera and dictionary.
  cv::aruco::DetectorParameters p;
  p.adaptiveThreshWinSizeMax = 99;
  const auto ignored = uwar::detect::load_detector_parameters(uwtest::data_path("markers/opencv/detector_params.yml"), p);
  EXPECT_EQ(p.adaptiveThreshWinSizeMax, 23);
  EXPECT_DOUBLE_EQ(p.perspectiveRemoveIgnoredMarginPerCell, 0.13);
  EXPECT_FLOAT_EQ(p.minMarkerLengthRatioOriginalImg, 0.02f);
  EXPECT_EQ(ignored, (std::vector<std::string>{"adaptiveThreshWinSize", "minMarkerDistance", "cameraMotionSpeed",
                                                "useGlobalThreshold"}));
  const auto dict = uwar::detect::load_aruco_dictionary(uwtest::data_path("markers/opencv/tutorial_dict.yml"));
  EXPECT_EQ(dict->bytesList.rows, 35);
  EXPECT_EQ(dict->markerSize, 6);
}

TEST(StorageFile, CalibrationOfAnotherDistortionModelIsRefused) {
  const std::string path = tmp("calib-model.yaml");
  auto error_for = [&](const std::string &text) {
    return error_loading(path, text, [](const std::string &p) { uwar::pose::load_calibration(p); });
  };
  const std::string k = "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n";
  EXPECT_NE(error_for(k + "distortion_model: equidistant\ndistortion_coefficients: {rows: 1, cols: 4, data: [0.1, 0, 0, 0]}\n")
                .find("line 2: distortion_model 'equidistant' is not supported"),
            std::string::npos);
  EXPECT_NE(error_for(k + "distortion_coefficients: {rows: 1, cols: 8, data: [0.1, 0, 0, 0, 0, 0.2, 0, 0]}\n")
                .find("coefficient 6 is 0.2"),
            std::string::npos);
  EXPECT_EQ(error_for(k + "distortion_coefficients: {rows: 1, cols: 8, data: [0.1, 0, 0, 0, 0, 0, 0, 0]}\n"), "(no uwar::Error)");
  EXPECT_EQ(error_for(k + "distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 0, data: []}\n"), "(no uwar::Error)");
  EXPECT_NE(error_for("camera_matrix: {rows: 3, cols: 3, data: [\"500\", 0, 320, 0, 500, 240, 0, 0, 1]}\n"
                      "distortion_coefficients: []\n").find("('500' is not: it is quoted, a text)"),
            std::string::npos);
  std::remove(path.c_str());
}

TEST(StorageFile, ParameterValuesKeepTheirRanges) {
  const std::string path = tmp("params-range.yml");
  auto error_for = [&](const std::string &text) {
    return error_loading(path, text, [](const std::string &p) {
      cv::aruco::DetectorParameters params;
      uwar::detect::load_detector_parameters(p, params);
    });
  };
  EXPECT_NE(error_for("%YAML:1.0\nadaptiveThreshWinSizeMin: 1\n").find("line 2: adaptiveThreshWinSizeMin: 1 is not an integer in 3..1001"),
            std::string::npos);
  EXPECT_NE(error_for("minOtsuStdDev: lots\n").find("minOtsuStdDev: 'lots' is not a number in 0..255"), std::string::npos);
  EXPECT_NE(error_for("markerBorderBits: 1.5\n").find("is not an integer"), std::string::npos);
  EXPECT_NE(error_for("detectInvertedMarker: 2\n").find("0 or 1"), std::string::npos);
  EXPECT_NE(error_for("cameraMotionSpeed: 0.1\n").find("holds no detector parameters"), std::string::npos);
  EXPECT_EQ(error_for("detectInvertedMarker: true\nerrorCorrectionRate: 0.25\n"), "(no uwar::Error)");
  std::remove(path.c_str());
}

}  // namespace
