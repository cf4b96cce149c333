// uwfusion and uwbcp: the lib algorithms' properties on real and synthetic images, and
// the elements in real pipelines (formats, odd width, strides, metadata passing through).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include <dirent.h>
#include <gst/app/gstappsink.h>
#include <gst/app/gstappsrc.h>
#include <gst/video/video.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/laplacian.hpp"
#include <opencv2/ximgproc.hpp>

#include "uwar/enhance/bcp.hpp"
#include "uwar/enhance/fusion.hpp"
#include "uwar/imgproc/packed_bgr.hpp"
#include "uwar/imgproc/pyramid.hpp"
#include "uwar/uwarmeta.h"

using namespace uwar::enhance;
using namespace uwar::imgproc;

namespace {

std::vector<std::string> images_in(const std::string &relative_dir) {
  std::vector<std::string> out;
  const std::string dir = uwtest::data_path(relative_dir);
  if (DIR *d = opendir(dir.c_str())) {
    while (dirent *e = readdir(d)) {
      std::string n = e->d_name;
      if (n.size() > 4 && (n.substr(n.size() - 4) == ".jpg" || n.substr(n.size() - 4) == ".png"))
        out.push_back(relative_dir + "/" + n);
    }
    closedir(d);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> underwater_images() {
  auto a = images_in("underwater/suim"), b = images_in("underwater/euvp");
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

double spread_of_means(const cv::Mat &bgr) {
  const cv::Scalar m = cv::mean(bgr);
  return std::max({m[0], m[1], m[2]}) - std::min({m[0], m[1], m[2]});
}

// Grey standard deviation inside a rectangle: the contrast of a marker region.
double contrast(const cv::Mat &bgr, const cv::Rect &r) {
  cv::Mat g;
  cv::cvtColor(bgr(r), g, cv::COLOR_BGR2GRAY);
  cv::Scalar mean, sd;
  cv::meanStdDev(g, mean, sd);
  return sd[0];
}

cv::Mat random_image(cv::Size size, int type, unsigned seed) {
  cv::Mat m(size, type);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 256);
  return m;
}

}  // namespace

// ---------------------------------------------------------------- fusion, lib

TEST(FusionLib, GrayWorldEqualisesChannelMeans) {
  // Without saturation the means are equal up to the rounding of the LUT (half a level).
  cv::Mat img(120, 161, CV_8UC3);
  cv::RNG rng(7);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      img.at<cv::Vec3b>(y, x) = cv::Vec3b(rng.uniform(60, 140), rng.uniform(40, 120), rng.uniform(10, 60));
  cv::Mat out;
  gray_world(img, out);
  EXPECT_GT(spread_of_means(img), 50);
  EXPECT_LT(spread_of_means(out), 1.0);
}

TEST(FusionLib, GrayWorldOnRealUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  auto files = underwater_images();
  ASSERT_GE(files.size(), 20u);
  double worst_ratio = 0;
  for (const auto &f : files) {
    cv::Mat img = uwtest::load_bgr(f), out;
    gray_world(img, out);
    const cv::Scalar in = cv::mean(img), res = cv::mean(out);
    const double target = (in[0] + in[1] + in[2]) / 3;
    for (int c = 0; c < 3; ++c) {
      // A channel scaled down (or kept) cannot saturate: its mean is the target, up to
      // the LUT's rounding. A channel scaled up saturates at 255 where v * gain > 255,
      // so its mean can only fall short of the target.
      if (in[c] >= target) EXPECT_NEAR(res[c], target, 0.5) << f << " channel " << c;
      else EXPECT_LE(res[c], target + 0.5) << f << " channel " << c;
    }
    const double ratio = spread_of_means(out) / spread_of_means(img);
    worst_ratio = std::max(worst_ratio, ratio);
    // Measured on the 30 SUIM/EUVP photos: the spread of the channel means shrinks to
    // at most 0.30 of what it was (red saturating in the strongest casts); 0.4 = margin.
    EXPECT_LT(ratio, 0.4) << f << ": spread " << spread_of_means(img) << " -> " << spread_of_means(out);
  }
  std::printf("gray world: channel-mean spread shrinks to at most %.3f of the input's over %zu photos\n",
              worst_ratio, files.size());
}

TEST(FusionLib, LevelsCappedForSmallFrames) {
  EXPECT_EQ(fusion_levels(cv::Size(1920, 1080), 5), 5);
  EXPECT_EQ(fusion_levels(cv::Size(1920, 1080), 12), 8);  // 1080 / 2^7 = 8
  EXPECT_EQ(fusion_levels(cv::Size(64, 48), 5), 3);       // 48 -> 24 -> 12
  EXPECT_EQ(fusion_levels(cv::Size(10, 10), 5), 1);
  EXPECT_EQ(fusion_levels(cv::Size(641, 481), 1), 1);
}

TEST(FusionLib, WeightOfFlatMidGreyIsExposednessOnly) {
  // Flat L = 0.5 (8-bit 128 -> 0.502): no Laplacian, no saliency, exposedness ~1.
  cv::Mat lab(40, 50, CV_8UC3, cv::Scalar(128, 128, 128)), w;
  WeightScratch s;
  fusion_weight(lab, 0.25, w, s);
  double lo, hi;
  cv::minMaxLoc(w, &lo, &hi);
  const double d = 128 / 255.0 - 0.5, expected = std::exp(-d * d / (2 * 0.25 * 0.25));
  EXPECT_NEAR(lo, expected, 1e-6);
  EXPECT_NEAR(hi, expected, 1e-6);
  // Flat black: exposedness exp(-0.25 / 0.125) = exp(-2).
  lab.setTo(cv::Scalar(0, 128, 128));
  fusion_weight(lab, 0.25, w, s);
  cv::minMaxLoc(w, &lo, &hi);
  EXPECT_NEAR(hi, std::exp(-2.0), 1e-6);
  EXPECT_NEAR(lo, std::exp(-2.0), 1e-6);
}

TEST(FusionLib, WeightsSumToOnePerPixel) {
  UW_REQUIRE_DATA();
  for (const auto &f : images_in("underwater/suim")) {
    cv::Mat img = uwtest::load_bgr(f), out;
    FusionEnhancer fusion;
    fusion.apply(img, out);
    cv::Mat sum = fusion.weight(0) + fusion.weight(1);
    double lo, hi;
    cv::minMaxLoc(sum, &lo, &hi);
    EXPECT_NEAR(lo, 1.0, 1e-5) << f;
    EXPECT_NEAR(hi, 1.0, 1e-5) << f;
    for (int k = 0; k < 2; ++k) {
      cv::minMaxLoc(fusion.weight(k), &lo, &hi);
      EXPECT_GE(lo, 0.0) << f;
      EXPECT_LE(hi, 1.0) << f;
      // Both inputs contribute, and differently in different places.
      EXPECT_GT(hi - lo, 0.1) << f << " weight " << k;
      EXPECT_GT(cv::mean(fusion.weight(k))[0], 0.2) << f << " weight " << k;
    }
  }
  // All-zero weights become equal shares.
  std::vector<cv::Mat> w = {cv::Mat::zeros(5, 7, CV_32F), cv::Mat::zeros(5, 7, CV_32F),
                            cv::Mat::zeros(5, 7, CV_32F)};
  normalize_weights(w);
  for (auto &m : w) EXPECT_NEAR(cv::mean(m)[0], 1.0 / 3, 1e-6);
}

TEST(FusionLib, PyramidBlendOfIdenticalInputsReturnsTheInput) {
  for (cv::Size size : {cv::Size(641, 481), cv::Size(256, 256), cv::Size(37, 23)}) {
    cv::Mat img8 = random_image(size, CV_8UC3, 1), img;
    cv::GaussianBlur(img8, img8, cv::Size(3, 3), 0);
    img8.convertTo(img, CV_32F, 1 / 255.0);
    std::vector<cv::Mat> w = {random_image(size, CV_32F, 2), random_image(size, CV_32F, 3)};
    normalize_weights(w);
    PyramidBlender blender;
    for (int levels = 1; levels <= fusion_levels(size, 8); ++levels) {
      cv::Mat out;
      blender.blend({img, img}, w, levels, out);
      ASSERT_EQ(out.size(), size);
      ASSERT_EQ(out.type(), CV_32FC3);
      EXPECT_LT(cv::norm(out, img, cv::NORM_INF), 1e-4) << size << " levels " << levels;
    }
  }
}

TEST(FusionLib, PyramidBlendFollowsTheWeights) {
  // Weight 1 on input A everywhere: the blend is A, whatever B is.
  cv::Size size(160, 120);
  cv::Mat a, b;
  random_image(size, CV_8UC3, 4).convertTo(a, CV_32F, 1 / 255.0);
  random_image(size, CV_8UC3, 5).convertTo(b, CV_32F, 1 / 255.0);
  std::vector<cv::Mat> w = {cv::Mat::ones(size, CV_32F), cv::Mat::zeros(size, CV_32F)};
  PyramidBlender blender;
  cv::Mat out;
  blender.blend({a, b}, w, 4, out);
  EXPECT_LT(cv::norm(out, a, cv::NORM_INF), 1e-4);
}

// fusion's own filters (no per-call allocation): the rows of cv::pyrUp (PyrUpRows) and the
// Laplacian, the same floats / values as the OpenCV calls, on every size class (odd, tiny, a
// strided view, 1080p), with one and with several threads.
TEST(FusionLib, PyramidFiltersMatchOpenCV) {
  std::vector<cv::Size> sizes = {cv::Size(1, 1),   cv::Size(2, 1),    cv::Size(1, 2),     cv::Size(3, 5),
                                 cv::Size(5, 3),   cv::Size(8, 8),    cv::Size(17, 19),   cv::Size(47, 31),
                                 cv::Size(64, 9),  cv::Size(135, 68), cv::Size(241, 135), cv::Size(1920, 1080)};
  for (int w = 1; w <= 24; ++w)
    for (int h : {1, 2, 3, 7}) sizes.emplace_back(w, h);
  const int threads = cv::getNumThreads();
  cv::RNG rng(31);
  for (int t : {1, threads}) {
    cv::setNumThreads(t);
    for (cv::Size size : sizes) {
      const bool big = size.area() > 100000;
      for (int type : {CV_32FC1, CV_32FC3}) {
        // A view with padded rows, as fusion's inputs may be.
        cv::Mat padded(size.height + 2, size.width + 3, type), mine, theirs;
        rng.fill(padded, cv::RNG::UNIFORM, -1.0, 1.0);
        const cv::Mat f = padded(cv::Rect(1, 1, size.width, size.height));
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const cv::Size up(2 * size.width + dx, 2 * size.height + dy);
            if (up.width < 1 || up.height < 1 || (big && (dx != -1 || dy != 0))) continue;
            // OpenCV 4.6 leaves this column to an unset buffer (see pyramid.hpp).
            if (dx == 1 && (size.width == 1 || type == CV_32FC3)) continue;
            cv::pyrUp(f, theirs, up);
            // Row by row from a third of the way down (a stripe), as blend_pair uses it.
            std::vector<float> ring(PyrUpRows::buffer_size(f));
            PyrUpRows rows(f, up, ring.data());
            cv::Mat row(1, up.width, type);
            for (int y = up.height / 3; y < up.height; ++y) {
              rows.row(y, row.ptr<float>());
              ASSERT_EQ(cv::norm(row, theirs.row(y), cv::NORM_INF), 0) << "PyrUpRows " << size << " -> " << up << " row " << y;
            }
          }
      }
      for (int fill = 0; fill < 3; ++fill) {  // random bytes, all 255, random 0 / 255
        cv::Mat padded(size.height + 2, size.width + 3, CV_8UC3), gray, mine, theirs;
        if (fill == 1) padded = cv::Scalar::all(255);
        else rng.fill(padded, cv::RNG::UNIFORM, 0, fill == 0 ? 256 : 2);
        if (fill == 2) padded *= 255;
        cv::extractChannel(padded, gray, 1);
        const cv::Mat luma = gray(cv::Rect(1, 1, size.width, size.height));
        uwar::imgproc::laplacian4(luma, mine);
        cv::Laplacian(luma.clone(), theirs, CV_16S, 1, 1, 0, cv::BORDER_REPLICATE);
        ASSERT_EQ(mine.type(), CV_16SC1);
        ASSERT_EQ(cv::norm(mine, theirs, cv::NORM_INF), 0) << "Laplacian " << size << " fill " << fill;
      }
    }
  }
  cv::setNumThreads(threads);
}

TEST(FusionLib, EnhancesRealUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  FusionEnhancer fusion;  // one instance over many sizes: the scratch must follow
  for (const auto &f : underwater_images()) {
    cv::Mat img = uwtest::load_bgr(f), out;
    fusion.apply(img, out);
    ASSERT_EQ(out.size(), img.size());
    ASSERT_EQ(out.type(), CV_8UC3);
    // The colour cast is reduced and the image is not flattened.
    EXPECT_LT(spread_of_means(out), spread_of_means(img)) << f;
    cv::Scalar mean, sd;
    cv::meanStdDev(out.reshape(1), mean, sd);
    EXPECT_GT(sd[0], 15) << f;
    EXPECT_GT(fusion.levels_used(), 3) << f;
  }
}

// ---------------------------------------------------------------- BCP, lib

// ---------------------------------------------------------------- fusion, fast paths
// The speed-ups of docs/enhancers.md compute the same thing: the SIMD weight and
// normalisation loops bit-exactly (same operations in the same order), the two-input
// pyramid blend (blend_pair) up to float rounding: at most one grey level.

namespace {
// fusion_weight's definition, one pixel at a time.
cv::Mat reference_weight(const cv::Mat &lab8, double sigma) {
  cv::Mat luma, lap, blurred, w(lab8.size(), CV_32F);
  cv::extractChannel(lab8, luma, 0);
  cv::Laplacian(luma, lap, CV_16S, 1, 1, 0, cv::BORDER_REPLICATE);
  cv::GaussianBlur(lab8, blurred, cv::Size(5, 5), 0, 0, cv::BORDER_REPLICATE);
  const cv::Scalar m = cv::mean(lab8);
  const float m0 = (float) m[0], m1 = (float) m[1], m2 = (float) m[2], inv255 = 1.0f / 255.0f;
  const double k = 1.0 / (2.0 * sigma * sigma);
  for (int y = 0; y < lab8.rows; ++y)
    for (int x = 0; x < lab8.cols; ++x) {
      const cv::Vec3b b = blurred.at<cv::Vec3b>(y, x);
      const float d0 = b[0] - m0, d1 = b[1] - m1, d2 = b[2] - m2;
      const float sal = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv255;
      const double e = luma.at<uchar>(y, x) / 255.0 - 0.5;
      w.at<float>(y, x) = std::abs((float) lap.at<short>(y, x)) * inv255 + sal + (float) std::exp(-e * e * k);
    }
  return w;
}
}  // namespace

TEST(FusionFast, WeightAndNormalisationAreBitExact) {
  for (cv::Size size : {cv::Size(641, 481), cv::Size(16, 3), cv::Size(37, 23)}) {
    cv::Mat bgr = random_image(size, CV_8UC3, 11), lab;
    cv::GaussianBlur(bgr, bgr, cv::Size(5, 5), 0);
    cv::cvtColor(bgr, lab, cv::COLOR_BGR2Lab);
    WeightScratch s;
    cv::Mat w;
    fusion_weight(lab, 0.25, w, s);
    EXPECT_EQ(cv::norm(w, reference_weight(lab, 0.25), cv::NORM_INF), 0) << size;
    std::vector<cv::Mat> ws = {w.clone(), random_image(size, CV_32F, 12)};
    std::vector<cv::Mat> ref = {ws[0].clone(), ws[1].clone()};
    normalize_weights(ws);
    for (int y = 0; y < size.height; ++y)
      for (int x = 0; x < size.width; ++x) {
        float &a = ref[0].at<float>(y, x), &b = ref[1].at<float>(y, x);
        const float inv = 1.0f / (2 * 1e-6f + a + b);
        a = (a + 1e-6f) * inv;
        b = (b + 1e-6f) * inv;
      }
    for (int k = 0; k < 2; ++k) EXPECT_EQ(cv::norm(ws[k], ref[k], cv::NORM_INF), 0) << size << " " << k;
  }
}

TEST(FusionFast, PairBlendIsTheGeneralBlend) {
  for (cv::Size size : {cv::Size(641, 481), cv::Size(256, 256), cv::Size(37, 23)}) {
    cv::Mat a8 = random_image(size, CV_8UC3, 21), b8 = random_image(size, CV_8UC3, 22);
    cv::GaussianBlur(a8, a8, cv::Size(3, 3), 0);
    std::vector<cv::Mat> w = {random_image(size, CV_32F, 23), random_image(size, CV_32F, 24)};
    normalize_weights(w);
    std::vector<cv::Mat> f(2);
    a8.convertTo(f[0], CV_32F, 1 / 255.0);
    b8.convertTo(f[1], CV_32F, 1 / 255.0);
    PyramidBlender general, pair;
    for (int levels = 1; levels <= fusion_levels(size, 8); ++levels) {
      cv::Mat blended, expected, out;
      general.blend(f, w, levels, blended);
      blended.convertTo(expected, CV_8U, 255.0);
      pair.blend_pair(a8, b8, w[0], levels, out);
      ASSERT_EQ(out.type(), CV_8UC3);
      EXPECT_LE(cv::norm(out, expected, cv::NORM_INF), 1) << size << " levels " << levels;
      cv::Mat diff;
      cv::absdiff(out, expected, diff);
      EXPECT_LT(cv::countNonZero(diff.reshape(1)), (int) (0.01 * diff.total() * 3)) << size << " levels " << levels;
    }
  }
}

TEST(FusionFast, EnhancerOutputIsTheGeneralBlendOfItsInputs) {
  UW_REQUIRE_DATA();
  FusionEnhancer fusion;
  for (const auto &f : underwater_images()) {
    cv::Mat img = uwtest::load_bgr(f), out;
    fusion.apply(img, out);
    std::vector<cv::Mat> in(2), w = {fusion.weight(0), fusion.weight(1)};
    for (int k = 0; k < 2; ++k) fusion.input(k).convertTo(in[k], CV_32F, 1 / 255.0);
    PyramidBlender general;
    cv::Mat blended, expected;
    general.blend(in, w, fusion.levels_used(), blended);
    blended.convertTo(expected, CV_8U, 255.0);
    EXPECT_LE(cv::norm(out, expected, cv::NORM_INF), 1) << f;
  }
}

// The default bilateral radius round(sigma) instead of OpenCV's round(1.5 sigma): the
// documented tolerance on the final output, on the real underwater photos.
TEST(FusionFast, DefaultBilateralRadiusIsWithinTheDocumentedTolerance) {
  UW_REQUIRE_DATA();
  FusionParams wide;
  wide.bilateral_radius = 3;  // what cv::bilateralFilter's d = -1 gives at sigma 2
  ASSERT_EQ(FusionEnhancer::bilateral_radius_of(FusionParams()), 2);
  FusionEnhancer fast, reference(wide);
  for (const auto &f : underwater_images()) {
    cv::Mat img = uwtest::load_bgr(f), a, b, diff;
    fast.apply(img, a);
    reference.apply(img, b);
    cv::absdiff(a, b, diff);
    diff = diff.reshape(1);
    std::vector<int> hist(256, 0);
    for (auto it = diff.begin<uchar>(); it != diff.end<uchar>(); ++it) ++hist[*it];
    int p99 = 0;
    for (size_t acc = 0; p99 < 256; ++p99)
      if ((acc += hist[p99]) >= 0.99 * diff.total()) break;
    const double mean = cv::mean(diff)[0];
    std::printf("  %-40s mean %.2f p99 %d\n", f.c_str(), mean, p99);
    EXPECT_LT(mean, 1.0) << f;
    EXPECT_LE(p99, 6) << f;
  }
}

// The guided filter of BcpEnhancer is ximgproc's, recomputed on reused scratch.
TEST(BcpLib, GuidedFilterIsXimgprocs) {
  for (cv::Size size : {cv::Size(641, 481), cv::Size(40, 30)}) {
    cv::Mat g8 = random_image(size, CV_8UC1, 31), p8 = random_image(size, CV_8UC1, 32), guide, p;
    cv::GaussianBlur(g8, g8, cv::Size(9, 9), 0);
    g8.convertTo(guide, CV_32F, 1 / 255.0);
    p8.convertTo(p, CV_32F, 1 / 255.0);
    GrayGuidedFilter mine;
    for (int r : {1, 7, 30}) {
      for (double eps : {1e-3, 1e-1}) {
        cv::Mat expected, q;
        cv::ximgproc::guidedFilter(guide, p, expected, r, eps, CV_32F);
        mine.apply(guide, p, r, eps, q);
        // Float rounding of the running box sums only (a border mismatch would be ~1e-2).
        EXPECT_LT(cv::norm(q, expected, cv::NORM_INF), 1e-4) << size << " r " << r << " eps " << eps;
      }
    }
  }
}

// The dehazer's float box mean is ours (no allocation per frame): it agrees with
// cv::boxFilter to float rounding on odd and even sizes, radii larger than the image, and
// strided views.
TEST(BcpLib, WindowFiltersMatchOpenCV) {
  uwar::imgproc::BoxMeanF32Scratch box;
  cv::Mat mine, theirs;
  for (cv::Size size : {cv::Size(1, 1), cv::Size(5, 3), cv::Size(47, 31), cv::Size(64, 9), cv::Size(200, 150),
                        cv::Size(1920, 1080)}) {
    cv::Mat f(size, CV_32FC1);
    cv::randu(f, 0.f, 1.f);
    for (int r : {0, 1, 3, 7, 30, 61}) {
      if (size.area() > 100000 && r != 30) continue;  // 1080p: the guided filter's radius only
      for (int border : {cv::BORDER_REFLECT, cv::BORDER_REPLICATE}) {
        uwar::imgproc::box_mean_f32(f, r, border, mine, box);
        cv::boxFilter(f, theirs, CV_32F, cv::Size(2 * r + 1, 2 * r + 1), cv::Point(-1, -1), true, border);
        ASSERT_LT(cv::norm(mine, theirs, cv::NORM_INF), 2e-6) << size << " r " << r << " border " << border;
      }
    }
  }
  // A view whose rows are padded (a GStreamer plane's stride).
  cv::Mat wide(40, 80, CV_32FC1);
  cv::randu(wide, 0.f, 1.f);
  const cv::Mat view = wide(cv::Rect(3, 2, 61, 33));
  uwar::imgproc::box_mean_f32(view, 5, cv::BORDER_REFLECT, mine, box);
  cv::boxFilter(view.clone(), theirs, CV_32F, cv::Size(11, 11), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  EXPECT_LT(cv::norm(mine, theirs, cv::NORM_INF), 2e-6);
}

TEST(BcpLib, BrightChannelMatchesItsDefinition) {
  cv::Mat img = random_image(cv::Size(47, 31), CV_8UC3, 9), bright;
  uwar::enhance::BrightChannelScratch scratch;
  const int window = 7, r = window / 2;
  bright_channel(img, window, bright, scratch);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      int best = 0;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
          const int yy = std::clamp(y + dy, 0, img.rows - 1), xx = std::clamp(x + dx, 0, img.cols - 1);
          const cv::Vec3b p = img.at<cv::Vec3b>(yy, xx);
          best = std::max({best, (int) p[2], 255 - p[1], 255 - p[0]});
        }
      ASSERT_EQ(bright.at<uchar>(y, x), best) << x << "," << y;
    }
}

TEST(BcpLib, TransmittanceIsOneWhereTheBrightChannelIsOne) {
  cv::Mat bright(3, 4, CV_8U, cv::Scalar(255)), t;
  raw_transmittance(bright, cv::Vec3f(0.7f, 0.6f, 0.1f), t);
  EXPECT_NEAR(cv::norm(t - 1.0, cv::NORM_INF), 0.0, 1e-5);
  // At the background light itself (J_bcp = max A') the mean of the three terms.
  bright.setTo(102);  // max(0.1, 0.4, 0.3) * 255
  raw_transmittance(bright, cv::Vec3f(0.7f, 0.6f, 0.1f), t);
  const double j = 102 / 255.0;
  const double expected = ((j - 0.1) / 0.9 + (j - 0.4) / 0.6 + (j - 0.3) / 0.7) / 3;
  EXPECT_NEAR(t.at<float>(0, 0), expected, 1e-5);
}

TEST(BcpLib, HazeFreePhotoNearlyUnchanged) {
  UW_REQUIRE_DATA();
  // The prior holds where an in-air photo is saturated or black/white (J_bcp near 1, t
  // near 1) but not on its low-saturation mid-grey areas (J_bcp about 0.5), which it reads
  // as haze, with A a mid grey: there BCP stretches the contrast around A. So the grey
  // levels change (measured mean |change| per channel value: singlemarkersoriginal 34.5,
  // gboriginal 28.3, choriginal 42.0 of 255) but the image does not: "nearly unchanged"
  // here = the grey images stay linearly related: Pearson correlation measured 0.947,
  // 0.947, 0.952; asserted > 0.9.
  for (const char *name : {"singlemarkersoriginal.jpg", "gboriginal.jpg", "choriginal.jpg"}) {
    cv::Mat img = uwtest::load_bgr(std::string("markers/opencv/") + name), out;
    BcpEnhancer bcp;
    bcp.apply(img, out);
    cv::Mat diff, g0, g1;
    cv::absdiff(img, out, diff);
    const double mean = cv::mean(diff.reshape(1))[0];
    cv::cvtColor(img, g0, cv::COLOR_BGR2GRAY);
    cv::cvtColor(out, g1, cv::COLOR_BGR2GRAY);
    g0.convertTo(g0, CV_32F);
    g1.convertTo(g1, CV_32F);
    cv::Scalar m0, s0, m1, s1;
    cv::meanStdDev(g0, m0, s0);
    cv::meanStdDev(g1, m1, s1);
    const double corr = cv::mean((g0 - m0[0]).mul(g1 - m1[0]))[0] / (s0[0] * s1[0]);
    std::printf("BCP on haze-free %s: mean |change| %.2f, grey correlation %.3f\n", name, mean, corr);
    EXPECT_GT(corr, 0.9) << name;
  }
}

TEST(BcpLib, SyntheticHazeIsRemovedAndBackgroundLightFound) {
  UW_REQUIRE_DATA();
  cv::Mat clear8 = uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"), clear;
  clear8.convertTo(clear, CV_32FC3, 1 / 255.0);
  // Turquoise water (B, G, R). A' = (R, 1-G, 1-B) = (0.3, 0.3, 0.3) is balanced: then
  // max_c(t J'_c + (1-t) A'_c) = t max J' + (1-t) A' grows with t wherever the prior
  // holds, so the darkest bright channel is the haziest place. With an unbalanced A'
  // (e.g. B .7, G .6, R .1: A' = (.1, .4, .3)) a white object at t ~ 0.3 has a darker
  // bright channel than the water itself and A is picked on it (measured: R 0.33
  // instead of 0.10): a limitation of the method, documented in docs/uwbcp.md.
  const cv::Vec3f A(0.70f, 0.70f, 0.30f);
  // Transmittance falls from 0.6 at the bottom to 0.02 at the top (far water).
  cv::Mat hazy(clear.size(), CV_32FC3);
  for (int y = 0; y < clear.rows; ++y) {
    const float t = 0.02f + 0.58f * y / (clear.rows - 1);
    for (int x = 0; x < clear.cols; ++x) hazy.at<cv::Vec3f>(y, x) = clear.at<cv::Vec3f>(y, x) * t + A * (1 - t);
  }
  cv::Mat hazy8, out;
  hazy.convertTo(hazy8, CV_8UC3, 255);
  BcpEnhancer bcp;
  bcp.apply(hazy8, out);
  const cv::Vec3f a = bcp.background_light();
  std::printf("BCP: true A (B,G,R) = %.3f %.3f %.3f, estimated %.3f %.3f %.3f\n", A[0], A[1], A[2],
              a[0], a[1], a[2]);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], A[c], 0.03) << "channel " << c;

  // The markers' regions (from the ground truth) get their contrast back.
  cv::FileStorage fs(uwtest::data_path("markers/opencv/ground_truth.json"), cv::FileStorage::READ);
  int checked = 0;
  for (const auto &m : fs["singlemarkersoriginal.jpg"]["markers"]) {
    std::vector<cv::Point> quad;
    for (const auto &c : m["corners"]) quad.emplace_back((int) (double) c[0], (int) (double) c[1]);
    const cv::Rect r = cv::boundingRect(quad) & cv::Rect(0, 0, clear8.cols, clear8.rows);
    const double before = contrast(hazy8, r), after = contrast(out, r), truth = contrast(clear8, r);
    std::printf("marker %d: contrast clear %.1f hazy %.1f restored %.1f\n", (int) m["id"], truth, before, after);
    EXPECT_GT(after, 1.5 * before) << "marker " << (int) m["id"];
    ++checked;
  }
  EXPECT_EQ(checked, 6);
  // And the whole image moves towards the clear one.
  EXPECT_LT(cv::norm(out, clear8, cv::NORM_L1), 0.6 * cv::norm(hazy8, clear8, cv::NORM_L1));
}

TEST(BcpLib, OutputValidOnRealUnderwaterPhotos) {
  UW_REQUIRE_DATA();
  BcpEnhancer bcp;
  for (const auto &f : underwater_images()) {
    cv::Mat img = uwtest::load_bgr(f), out;
    bcp.apply(img, out);
    ASSERT_EQ(out.size(), img.size());
    ASSERT_EQ(out.type(), CV_8UC3);
    double lo, hi;
    cv::minMaxLoc(bcp.transmittance(), &lo, &hi);
    EXPECT_GE(lo, bcp.params().t_min - 1e-6) << f;
    EXPECT_LE(hi, 1.0 + 1e-6) << f;
    // A lies inside the image's colours and is blue-green (water), not red.
    const cv::Vec3f a = bcp.background_light();
    EXPECT_GT(std::max(a[0], a[1]), a[2]) << f;
  }
}

// ---------------------------------------------------------------- elements

namespace {

bool have_element(const std::string &name) {
  GstElementFactory *f = gst_element_factory_find(name.c_str());
  if (f) gst_object_unref(f);
  return f != nullptr;
}

// The packed image of an output buffer as BGR, through its real stride.
cv::Mat bgr_of(GstBuffer *buf, const char *format, int w, int h) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, gst_video_format_from_string(format), w, h);
  GstVideoFrame frame;
  EXPECT_TRUE(gst_video_frame_map(&frame, &info, buf, GST_MAP_READ));
  uwar::imgproc::PackedLayout layout;
  const GstVideoFormatInfo *fi = info.finfo;
  layout.pixel_stride = GST_VIDEO_FORMAT_INFO_PSTRIDE(fi, 0);
  layout.r = GST_VIDEO_FORMAT_INFO_POFFSET(fi, GST_VIDEO_COMP_R);
  layout.g = GST_VIDEO_FORMAT_INFO_POFFSET(fi, GST_VIDEO_COMP_G);
  layout.b = GST_VIDEO_FORMAT_INFO_POFFSET(fi, GST_VIDEO_COMP_B);
  cv::Mat view(h, w, CV_8UC(layout.pixel_stride), GST_VIDEO_FRAME_PLANE_DATA(&frame, 0),
               GST_VIDEO_FRAME_PLANE_STRIDE(&frame, 0));
  cv::Mat bgr;
  packed_to_bgr(view, layout, bgr);
  gst_video_frame_unmap(&frame);
  return bgr;
}

class EnhancerElement : public ::testing::TestWithParam<const char *> {
 protected:
  void SetUp() override {
    if (!have_element(GetParam())) GTEST_SKIP() << GetParam() << " is not built";
  }
};

}  // namespace

TEST_P(EnhancerElement, FormatsOddWidthAndMetadataPassThrough) {
  UW_REQUIRE_DATA();
  cv::Mat img;
  cv::resize(uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg"), img, cv::Size(641, 481),
             0, 0, cv::INTER_AREA);
  const std::string det = "arucodetect dictionary=DICT_6X6_250";
  for (const char *fmt : {"BGRx", "RGB", "I420", "NV12"}) {
    uwtest::RunResult ref = uwtest::run_on_image(img, fmt, det, 2);
    uwtest::RunResult r = uwtest::run_on_image(img, fmt, det + " ! " + GetParam(), 2);
    ASSERT_EQ(r.error, "") << fmt;
    ASSERT_EQ(r.buffers.size(), 2u) << fmt;
    GstVideoInfo info;
    gst_video_info_set_format(&info, gst_video_format_from_string(fmt), 641, 481);
    ASSERT_EQ(ref.buffers.size(), 2u);
    for (size_t i = 0; i < r.buffers.size(); ++i) {
      EXPECT_EQ(gst_buffer_get_size(r.buffers[i]), GST_VIDEO_INFO_SIZE(&info)) << fmt;
      // The detector's markers, found upstream, are still on the enhanced buffer.
      auto want = uwtest::markers_of(ref.buffers[i]), got = uwtest::markers_of(r.buffers[i]);
      ASSERT_GE(want.size(), 4u) << fmt;
      ASSERT_EQ(got.size(), want.size()) << fmt;
      for (size_t k = 0; k < got.size(); ++k) {
        EXPECT_EQ(got[k].id, want[k].id);
        for (int c = 0; c < 8; ++c) EXPECT_EQ(got[k].corners[c], want[k].corners[c]);
      }
      // The element recorded its time, after the detector's.
      gpointer state = nullptr;
      bool found = false;
      for (GstMeta *m; (m = gst_buffer_iterate_meta(r.buffers[i], &state));)
        if (m->info->api == UW_TIMING_META_API_TYPE) found = true;
      EXPECT_TRUE(found) << fmt;
      // And the pixels did change.
      GstMapInfo a, b;
      gst_buffer_map(ref.buffers[i], &a, GST_MAP_READ);
      gst_buffer_map(r.buffers[i], &b, GST_MAP_READ);
      size_t differing = 0;
      for (size_t k = 0; k < std::min(a.size, b.size); ++k) differing += a.data[k] != b.data[k];
      gst_buffer_unmap(ref.buffers[i], &a);
      gst_buffer_unmap(r.buffers[i], &b);
      EXPECT_GT(differing, a.size / 4) << fmt;
    }
  }
}

TEST_P(EnhancerElement, PackedOutputIsTheLibraryResult) {
  UW_REQUIRE_DATA();
  // The element must be a thin shell: on packed RGB it gives exactly what the lib gives
  // (with the sizes scaled as documented), through the padded strides of RGB at 641.
  cv::Mat img;
  cv::resize(uwtest::load_bgr("underwater/suim/" + std::string("d_r_47_.jpg")), img, cv::Size(641, 480));
  cv::Mat expected;
  if (std::string(GetParam()) == "uwfusion") {
    FusionEnhancer f;
    f.apply(img, expected);
  } else {
    BcpParams p;
    p.window = 7;        // 15 * 480 / 1080 = 6.7 -> 7
    p.guide_radius = 13; // 30 * 480 / 1080 = 13.3 -> 13
    BcpEnhancer b(p);
    b.apply(img, expected);
  }
  for (const char *fmt : {"BGR", "RGB", "BGRx", "xRGB", "RGBA"}) {
    uwtest::RunResult r = uwtest::run_on_image(img, fmt, GetParam());
    ASSERT_EQ(r.error, "") << fmt;
    ASSERT_EQ(r.buffers.size(), 1u);
    cv::Mat got = bgr_of(r.buffers[0], fmt, 641, 480);
    EXPECT_EQ(cv::norm(got, expected, cv::NORM_INF), 0.0) << fmt;
  }
}

TEST_P(EnhancerElement, PropertiesChangeWhilePlaying) {
  UW_REQUIRE_DATA();
  // Two frames through one element, a property changed in between from another thread's
  // point of view (set on the element before the second push): the second frame must
  // follow the new value. Frames are identical so only the setting can differ.
  cv::Mat img = uwtest::load_bgr("underwater/suim/d_r_47_.jpg");
  const bool fusion = std::string(GetParam()) == "uwfusion";
  const std::string a = fusion ? "uwfusion clahe-clip-limit=1" : "uwbcp t-min=0.5";
  const std::string b = fusion ? "uwfusion clahe-clip-limit=8" : "uwbcp t-min=0.1";
  uwtest::RunResult ra = uwtest::run_on_image(img, "BGR", a), rb = uwtest::run_on_image(img, "BGR", b);
  ASSERT_EQ(ra.error, "");
  ASSERT_EQ(rb.error, "");
  cv::Mat ia = bgr_of(ra.buffers[0], "BGR", img.cols, img.rows);
  cv::Mat ib = bgr_of(rb.buffers[0], "BGR", img.cols, img.rows);
  EXPECT_GT(cv::norm(ia, ib, cv::NORM_L1) / ia.total(), 1.0);

  // Now change it on a running pipeline: PAUSED with the first value, then PLAYING.
  GstElement *pipe = gst_parse_launch(
      ("appsrc name=src format=time ! " + a + " name=enh ! appsink name=sink sync=false").c_str(), nullptr);
  ASSERT_NE(pipe, nullptr);
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipe), "src");
  GstElement *sink = gst_bin_get_by_name(GST_BIN(pipe), "sink");
  GstElement *enh = gst_bin_get_by_name(GST_BIN(pipe), "enh");
  GstCaps *caps = gst_caps_from_string(("video/x-raw,format=BGR,width=" + std::to_string(img.cols) +
                                        ",height=" + std::to_string(img.rows) + ",framerate=30/1").c_str());
  g_object_set(src, "caps", caps, NULL);
  gst_caps_unref(caps);
  gst_element_set_state(pipe, GST_STATE_PLAYING);
  std::vector<cv::Mat> outs;
  for (int i = 0; i < 2; ++i) {
    if (i == 1) {
      if (fusion) g_object_set(enh, "clahe-clip-limit", 8.0, NULL);
      else g_object_set(enh, "t-min", 0.1, NULL);
    }
    const size_t row = img.cols * 3, stride = GST_ROUND_UP_4(row);
    GstBuffer *buf = gst_buffer_new_allocate(nullptr, stride * img.rows, nullptr);
    GstMapInfo map;
    gst_buffer_map(buf, &map, GST_MAP_WRITE);
    for (int y = 0; y < img.rows; ++y) memcpy(map.data + y * stride, img.ptr(y), row);
    gst_buffer_unmap(buf, &map);
    GST_BUFFER_PTS(buf) = i * GST_SECOND / 30;
    ASSERT_EQ(gst_app_src_push_buffer(GST_APP_SRC(src), buf), GST_FLOW_OK);
    GstSample *s = gst_app_sink_try_pull_sample(GST_APP_SINK(sink), 30 * GST_SECOND);
    ASSERT_NE(s, nullptr);
    outs.push_back(bgr_of(gst_sample_get_buffer(s), "BGR", img.cols, img.rows));
    gst_sample_unref(s);
  }
  gst_element_set_state(pipe, GST_STATE_NULL);
  gst_object_unref(src);
  gst_object_unref(sink);
  gst_object_unref(enh);
  gst_object_unref(pipe);
  EXPECT_EQ(cv::norm(outs[0], ia, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(outs[1], ib, cv::NORM_INF), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Enhancers, EnhancerElement, ::testing::Values("uwfusion", "uwbcp"));

// ---------------------------------------------------------------- benchmark (not run by default)
// tests/run-one fusion_bcp --gtest_also_run_disabled_tests --gtest_filter='*Benchmark*'
TEST(FusionBcpBenchmark, DISABLED_Milliseconds1080p) {
  UW_REQUIRE_DATA();
  cv::Mat img;
  cv::resize(uwtest::load_bgr("underwater/suim/d_r_47_.jpg"), img, cv::Size(1920, 1080));
  FusionEnhancer fusion;
  BcpParams p;  // the element's defaults at 1080 lines
  BcpEnhancer bcp(p);
  cv::Mat out;
  for (int which = 0; which < 2; ++which) {
    const int n = 20;
    double total = 0;
    for (int i = 0; i < n + 2; ++i) {
      auto t0 = std::chrono::steady_clock::now();
      if (which == 0) fusion.apply(img, out);
      else bcp.apply(img, out);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (i >= 2) total += ms;  // the first frames allocate the scratch
    }
    std::printf("%s 1920x1080: %.1f ms/frame (%d threads)\n", which ? "bcp" : "fusion", total / n,
                cv::getNumThreads());
  }
}
