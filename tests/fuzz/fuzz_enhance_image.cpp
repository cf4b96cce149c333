// Every enhancer of uwar-core on images of random size (1x1, 1xN, Nx1 included), row
// padding and content, with parameters anywhere in the ranges the elements allow: an
// image of the same size and type, never a crash or an exception. Luma enhancers run on
// a GRAY8/Y plane or, as uwyenhancer does, on packed RGB through its luma; colour ones
// on packed RGB in any byte order, as uwcolorenhancer does.
// Bytes: width, height, row padding, layout, enhancer, then parameters and pixels.
#include <cstring>
#include <vector>

#include "fuzz_util.h"
#include "uwar/enhance/bcp.hpp"
#include "uwar/enhance/filters.hpp"
#include "uwar/enhance/fusion.hpp"
#include "uwar/imgproc/packed_bgr.hpp"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/imgproc/gray.hpp"

namespace {

using uwfuzz::require;
namespace en = uwar::enhance;
namespace ip = uwar::imgproc;

enum Enhancer { kGaussian, kMedian, kBilateral, kEqualize, kClahe, kUnsharp, kFusion, kBcp, kWb, kMbwb, kCount };

// Layouts of GStreamer's formats: GRAY8 (Y plane), BGR, RGB, BGRx, RGBx, xRGB, xBGR.
const uwar::imgproc::PackedLayout kLayouts[] = {
    {1, 0, 0, 0}, {3, 2, 1, 0}, {3, 0, 1, 2}, {4, 2, 1, 0}, {4, 0, 1, 2}, {4, 1, 2, 3}, {4, 3, 2, 1}};

// Scratch kept across inputs, as the elements keep it across frames.
struct State {
  cv::Mat y, scratch, bgr_in, bgr_out, mask, lut;
  ip::GaussianBlur blur;
  ip::Clahe clahe;
  ip::BilateralFilter bilateral;
  en::FusionEnhancer fusion;
  en::BcpEnhancer bcp;
  en::RgbHistograms hist;
};

void luma(State &st, Enhancer which, cv::Mat &y, uwfuzz::ByteReader &in) {
  switch (which) {
    case kGaussian: en::gaussian(y, in.range(0, 50), st.blur); break;
    case kMedian: en::median(y, 1 + 2 * (in.byte() % 128), st.scratch); break;
    case kBilateral: {
      const double color = in.range(0, 255);
      // Mostly small spatial sigmas: the cost grows with its square.
      const uint8_t s = in.byte();
      en::bilateral(y, color, s < 240 ? s / 48.0 : in.range(0, 50), st.bilateral);
      break;
    }
    case kEqualize: en::equalize(y); break;
    case kClahe: {
      const double clip = in.range(0, 256);
      const int tx = 1 + in.byte(), ty = 1 + in.byte();
      st.clahe.apply(y, clip, tx, ty);
      break;
    }
    case kUnsharp: {
      const double sigma = in.range(0, 50);
      en::unsharp(y, sigma, in.range(0, 20), st.blur, st.scratch);
      break;
    }
    default: break;
  }
}

void colour(State &st, Enhancer which, cv::Mat &packed, const uwar::imgproc::PackedLayout &layout,
            uwfuzz::ByteReader &in) {
  switch (which) {
    case kFusion:
    case kBcp: {
      if (which == kFusion) {
        en::FusionParams p;
        p.levels = 1 + in.byte() % 12;
        p.bilateral_sigma_color = in.range(0.1, 255);
        p.bilateral_sigma_space = in.range(0.5, 10);
        p.clahe_clip_limit = in.range(0.1, 100);
        p.clahe_tiles = 1 + in.byte() % 64;
        p.exposedness_sigma = in.range(0.01, 2);
        st.fusion.set_params(p);
      } else {
        en::BcpParams p;
        p.window = 1 + 2 * (in.byte() % 64);  // uwbcp scales it to the frame: odd, >= 1
        p.guide_radius = 1 + in.byte() % 64;
        p.guide_eps = in.range(1e-6, 1);
        p.t_min = in.range(0.01, 1);
        p.dark_fraction = in.range(1e-5, 1);
        st.bcp.set_params(p);
      }
      const bool bgr = ip::is_bgr(layout);
      if (!bgr) ip::packed_to_bgr(packed, layout, st.bgr_in);
      const cv::Mat &src = bgr ? packed : st.bgr_in;
      if (which == kFusion) {
        st.fusion.apply(src, st.bgr_out);
      } else {
        st.bcp.apply(src, st.bgr_out);
        const cv::Vec3f a = st.bcp.background_light();
        for (int c = 0; c < 3; ++c) require(a[c] >= 0 && a[c] <= 1, "BCP background light in [0,1]");
        double lo, hi;
        cv::minMaxLoc(st.bcp.transmittance(), &lo, &hi);
        require(lo >= st.bcp.params().t_min - 1e-6 && hi <= 1 + 1e-6, "BCP transmittance in [t_min, 1]");
      }
      require(st.bgr_out.size() == packed.size() && st.bgr_out.type() == CV_8UC3, "output BGR, same size");
      ip::bgr_to_packed(st.bgr_out, layout, packed);
      break;
    }
    case kWb:
    case kMbwb: {
      const double black = in.range(0, 100), white = in.range(0, 100);
      if (black >= white) return;  // the elements refuse this with an error
      en::RgbStretch s;
      if (which == kWb) {
        s = en::white_balance(packed, layout, black, white, st.hist, st.lut);
      } else {
        // Quads as a detector downstream reports them, scaled from its frame size: any
        // float at all (an upstream event carries them).
        const int from_w = 1 + in.byte() * 16, from_h = 1 + in.byte() * 16;
        const double margin = in.range(0, 2);
        std::vector<float> quads(8 * (in.byte() % 4));
        const bool raw = in.byte() & 1;
        for (float &q : quads) q = raw ? in.raw_float() : (float) in.range(-0.5, 1.5) * from_w;
        const cv::Rect box = en::marker_region_mask(quads, from_w, from_h, margin, packed.size(), st.mask);
        require(st.mask.size() == packed.size() && st.mask.type() == CV_8UC1, "mask size and type");
        require((box & cv::Rect(0, 0, packed.cols, packed.rows)) == box, "mask box inside the image");
        bool counted = false;
        if (!box.empty()) {
          en::rgb_histograms(packed, layout, st.hist, st.mask, box);
          counted = st.hist.count > 0;
        }
        if (!counted) en::rgb_histograms(packed, layout, st.hist);
        s = en::percentile_stretch(st.hist, black, white);
        en::stretch_lut(s, layout, st.lut);
        en::apply_lut(packed, st.lut);
      }
      for (int c = 0; c < 3; ++c)
        require(s.low[c] >= 0 && s.high[c] <= 255 && s.low[c] <= s.high[c], "stretch within 0..255");
      break;
    }
    default: break;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static State *state = [] {
    cv::setNumThreads(0);  // one core each: the fuzzers share the machine
    uwfuzz::quiet_opencv();
    return new State;
  }();
  if (size < 5) return 0;
  // Sizes up to 64 with 1 and 2 over-represented: 1x1, 1xN, Nx1 and 2xN are the edge cases.
  auto side = [](uint8_t b) { return b < 32 ? 1 + b % 2 : 1 + b % 64; };
  const int w = side(data[0]), h = side(data[1]), pad = data[2] % 8;
  const uwar::imgproc::PackedLayout &layout = kLayouts[data[3] % (sizeof kLayouts / sizeof kLayouts[0])];
  const Enhancer which = (Enhancer) (data[4] % kCount);
  const bool is_luma = which <= kUnsharp;
  if (!is_luma && layout.pixel_stride == 1) return 0;  // colour enhancers take RGB only
  uwfuzz::ByteReader in{data + 5, size - 5};
  // Parameters first (kParamBytes, fixed: MBUWWB's raw float quads need 39), then the
  // pixels cycle through what is left.
  constexpr size_t kParamBytes = 48;
  uwfuzz::ByteReader params{in.data, std::min<size_t>(in.size, kParamBytes)};
  const uint8_t *px = in.data + params.size;
  const size_t npx = in.size - params.size;

  const int ps = layout.pixel_stride;
  const size_t stride = (size_t) w * ps + pad;
  std::vector<uint8_t> buf(stride * h, 0x5A);  // padding keeps 0x5A
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w * ps && npx; ++x) buf[y * stride + x] = px[((size_t) y * w * ps + x) % npx];
  cv::Mat image(h, w, CV_8UC(ps), buf.data(), stride);  // a padded view, as from GStreamer
  State &st = *state;
  if (is_luma) {
    if (ps == 1) {
      luma(st, which, image, params);
    } else {
      uwar::imgproc::packed_to_gray(image, layout, st.y);
      luma(st, which, st.y, params);
      require(st.y.size() == image.size() && st.y.type() == CV_8UC1, "luma same size and type");
      uwar::enhance::apply_luma_change(image, layout, st.y);
    }
  } else {
    colour(st, which, image, layout, params);
  }
  require(image.data == buf.data() && image.rows == h && image.cols == w && image.type() == CV_8UC(ps),
          "enhanced in place: same buffer, size and type");
  for (int y = 0; y < h; ++y)
    for (size_t x = (size_t) w * ps; x < stride; ++x)
      require(buf[y * stride + x] == 0x5A, "row padding untouched");
  return 0;
}
