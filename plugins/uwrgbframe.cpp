#include "uwrgbframe.h"

#include <opencv2/imgproc.hpp>

#include "uwcommon.h"

namespace {

uwar::imgproc::Yuv420Views yuv_views(GstVideoFrame *frame) {
  uwar::imgproc::Yuv420Views v;
  v.y = uw_plane_view(frame, 0);
  switch (GST_VIDEO_FRAME_FORMAT(frame)) {
    case GST_VIDEO_FORMAT_NV12: case GST_VIDEO_FORMAT_NV21:
      v.uv = uw_plane_view(frame, 1);
      v.v_first = GST_VIDEO_FRAME_FORMAT(frame) == GST_VIDEO_FORMAT_NV21;
      break;
    case GST_VIDEO_FORMAT_YV12:  /* V is plane 1 */
      v.v = uw_plane_view(frame, 1);
      v.u = uw_plane_view(frame, 2);
      break;
    default:
      v.u = uw_plane_view(frame, 1);
      v.v = uw_plane_view(frame, 2);
      break;
  }
  return v;
}

GstStructure *converter_options() {
  /* One thread (the pipeline has other elements to run) and no dithering: the round
   * trip should change the image as little as possible. */
  return gst_structure_new("options",
      GST_VIDEO_CONVERTER_OPT_THREADS, G_TYPE_UINT, 1u,
      GST_VIDEO_CONVERTER_OPT_DITHER_METHOD, GST_TYPE_VIDEO_DITHER_METHOD, GST_VIDEO_DITHER_NONE,
      NULL);
}

}  // namespace

void UwRgbFrame::clear_conversion() {
  if (to_rgb_) gst_video_converter_free(to_rgb_);
  if (from_rgb_) gst_video_converter_free(from_rgb_);
  if (rgb_buffer_) gst_buffer_unref(rgb_buffer_);
  to_rgb_ = from_rgb_ = nullptr;
  rgb_buffer_ = nullptr;
}

void UwRgbFrame::clear() {
  clear_conversion();
  if (path_ == kConverted) path_ = kNone;  /* set_info again at the next caps */
}

bool UwRgbFrame::set_info(const GstVideoInfo *in_info, std::string *error) {
  clear_conversion();
  path_ = kNone;
  const GstVideoFormat format = GST_VIDEO_INFO_FORMAT(in_info);
  if (uw_packed_layout(in_info, &layout_)) {
    path_ = kPacked;
    return true;
  }
  const bool yuv420 = format == GST_VIDEO_FORMAT_I420 || format == GST_VIDEO_FORMAT_YV12 ||
                      format == GST_VIDEO_FORMAT_NV12 || format == GST_VIDEO_FORMAT_NV21;
  layout_ = uwar::imgproc::PackedLayout{3, 0, 1, 2};
  if (format == GST_VIDEO_FORMAT_GRAY8) {
    path_ = kGray;
    return true;
  }
  if (!yuv420 && format != GST_VIDEO_FORMAT_Y42B && format != GST_VIDEO_FORMAT_Y444) {
    *error = std::string("unsupported format ") + gst_video_format_to_string(format);
    return false;
  }
  if (yuv420 && uwar::imgproc::Yuv420Rgb::supported(GST_VIDEO_INFO_WIDTH(in_info), GST_VIDEO_INFO_HEIGHT(in_info))) {
    path_ = kYuv420;
    return true;
  }
  gst_video_info_set_format(&rgb_info_, GST_VIDEO_FORMAT_RGB, GST_VIDEO_INFO_WIDTH(in_info),
                            GST_VIDEO_INFO_HEIGHT(in_info));
  /* The converter wants the same rate and aspect on both sides. */
  rgb_info_.fps_n = in_info->fps_n;
  rgb_info_.fps_d = in_info->fps_d;
  rgb_info_.par_n = in_info->par_n;
  rgb_info_.par_d = in_info->par_d;
  rgb_info_.interlace_mode = in_info->interlace_mode;
  /* Y42B, Y444 and odd-sized 4:2:0 (OpenCV converts neither): GstVideoConverter, told to read
   * the frame as BT.601 limited range like the OpenCV path, so both give the same RGB; the caps
   * are not changed. */
  GstVideoInfo yuv_info = *in_info;
  yuv_info.colorimetry.matrix = GST_VIDEO_COLOR_MATRIX_BT601;
  yuv_info.colorimetry.range = GST_VIDEO_COLOR_RANGE_16_235;
  rgb_info_.colorimetry = yuv_info.colorimetry;
  rgb_info_.colorimetry.matrix = GST_VIDEO_COLOR_MATRIX_RGB;
  rgb_info_.colorimetry.range = GST_VIDEO_COLOR_RANGE_0_255;
  to_rgb_ = gst_video_converter_new(&yuv_info, &rgb_info_, converter_options());
  from_rgb_ = gst_video_converter_new(&rgb_info_, &yuv_info, converter_options());
  rgb_buffer_ = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&rgb_info_), NULL);
  if (!to_rgb_ || !from_rgb_ || !rgb_buffer_) {
    clear_conversion();
    *error = std::string("cannot convert ") + gst_video_format_to_string(format) + " to RGB";
    return false;
  }
  path_ = kConverted;
  return true;
}

gboolean UwRgbFrame::run(GstVideoFrame *frame, Process process, void *data, std::string *error) {
  switch (path_) {
    case kPacked: {
      cv::Mat image = uw_plane_view(frame, 0);
      return process(data, image, layout_, error);
    }
    case kGray: {
      /* The algorithm runs on the grey image as RGB with R = G = B (its colour maths then
       * reduces to what it does to brightness), and the result's BT.601 luma is written back. */
      cv::Mat gray = uw_plane_view(frame, 0);
      cv::cvtColor(gray, rgb_scratch_, cv::COLOR_GRAY2RGB);
      if (!process(data, rgb_scratch_, layout_, error)) return FALSE;
      cv::cvtColor(rgb_scratch_, gray, cv::COLOR_RGB2GRAY);  /* same size and type: into the frame */
      return TRUE;
    }
    case kYuv420: {
      uwar::imgproc::Yuv420Views planes = yuv_views(frame);
      yuv_.to_rgb(planes, rgb_scratch_);
      if (!process(data, rgb_scratch_, layout_, error)) return FALSE;
      yuv_.from_rgb(rgb_scratch_, planes);
      return TRUE;
    }
    case kConverted: {
      GstVideoFrame rgb;
      if (!gst_video_frame_map(&rgb, &rgb_info_, rgb_buffer_, GST_MAP_READWRITE)) {
        *error = "could not map the RGB scratch frame";
        return FALSE;
      }
      gst_video_converter_frame(to_rgb_, frame, &rgb);
      cv::Mat image = uw_plane_view(&rgb, 0);
      gboolean ok = process(data, image, layout_, error);
      if (ok) gst_video_converter_frame(from_rgb_, &rgb, frame);
      gst_video_frame_unmap(&rgb);
      return ok;
    }
    case kNone: break;
  }
  *error = "no colour conversion for this format (caps not set)";
  return FALSE;
}
