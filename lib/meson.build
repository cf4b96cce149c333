# uwar-core: the algorithms, GStreamer-free. Images in as cv::Mat views, plain structs out.
uwar_core_sources = files(
  'core/uwar/enhance/fusion.cpp',
  'core/uwar/enhance/pyramid.cpp',
  'core/uwar/enhance/bcp.cpp',
  'core/uwar/enhance/packed_bgr.cpp',
  'core/uwar/enhance/filters.cpp',
  'core/uwar/enhance/clahe.cpp',
  'core/uwar/enhance/white_balance.cpp',
  'core/uwar/enhance/yuv420.cpp',
  'core/uwar/gray.cpp',
  'core/uwar/pose/calibration.cpp',
  'core/uwar/pose/board.cpp',
  'core/uwar/pose/pose_estimator.cpp',
  'core/uwar/pose/model.cpp',
  'core/uwar/pose/canvas.cpp',
  'core/uwar/dictionary.cpp',
  'core/uwar/aruco_parameters.cpp',
  'core/uwar/storage_file.cpp',
  'core/uwar/polygon.cpp',
  'core/uwar/contours.cpp',
  'core/uwar/alloc_free.cpp',
  'core/uwar/marker_bits.cpp',
  'core/uwar/aruco_detector.cpp',
  'core/uwar/scene/scene.cpp',
  'core/uwar/uwaruco_detector.cpp',
  'core/uwar/apriltag_detector.cpp',
  'core/uwar/score/match.cpp',
)
uwar_core_inc = include_directories('core')
uwar_core = static_library('uwar-core', uwar_core_sources,
  include_directories : uwar_core_inc,
  dependencies : [opencv_dep, apriltag_dep, eigen_dep, threads_dep],
  pic : true)
uwar_core_dep = declare_dependency(link_with : uwar_core,
  include_directories : uwar_core_inc,
  dependencies : [opencv_dep, apriltag_dep, eigen_dep, threads_dep])

# uwar-meta: the public GStreamer metadata (C API), installed with a pkg-config file.
uwar_meta_inc = include_directories('gst')
uwar_meta = library('uwarmeta-' + gst_api, 'gst/uwar/uwarmeta.c',
  include_directories : uwar_meta_inc,
  dependencies : [gst_dep, gstvideo_dep],
  version : '0.1.0', install : true)
install_headers('gst/uwar/uwarmeta.h', subdir : 'uwar-' + gst_api + '/uwar')
uwar_meta_dep = declare_dependency(link_with : uwar_meta,
  include_directories : uwar_meta_inc, dependencies : [gst_dep, gstvideo_dep])
pkg = import('pkgconfig')
pkg.generate(uwar_meta, name : 'uwar-meta-' + gst_api,
  description : 'uwar marker and timing metadata for GStreamer buffers',
  subdirs : 'uwar-' + gst_api, requires : ['gstreamer-1.0', 'gstreamer-video-1.0'])
