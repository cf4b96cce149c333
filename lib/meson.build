# uwar-core: the algorithms, GStreamer-free. Images in as cv::Mat views, plain structs out.
uwar_core_sources = files(
  'core/uwar/enhance/bcp.cpp',
  'core/uwar/imgproc/packed_bgr.cpp',
  'core/uwar/enhance/filters.cpp',
  'core/uwar/enhance/white_balance.cpp',
  'core/uwar/enhance/auto.cpp',
  'core/uwar/imgproc/yuv420.cpp',
  'core/uwar/imgproc/gray.cpp',
  'core/uwar/pose/calibration.cpp',
  'core/uwar/pose/board.cpp',
  'core/uwar/pose/pose_estimator.cpp',
  'core/uwar/pose/pose_filter.cpp',
  'core/uwar/render/model.cpp',
  'core/uwar/render/canvas.cpp',
  'core/uwar/detect/dictionary.cpp',
  'core/uwar/detect/aruco_parameters.cpp',
  'core/uwar/io/storage_file.cpp',
  'core/uwar/io/files.cpp',
  'core/uwar/detect/opencv_aruco.cpp',
  'core/uwar/detect/marker_bits.cpp',
  'core/uwar/detect/quad_decoder.cpp',
  'core/uwar/detect/board_recovery.cpp',
  'core/uwar/detect/tracker.cpp',
  'core/uwar/detect/id_set.cpp',
  'core/uwar/detect/aruco_detector.cpp',
  'core/uwar/scene/scene.cpp',
  'core/uwar/detect/uwaruco_detector.cpp',
  'core/uwar/detect/apriltag_detector.cpp',
  'core/uwar/score/match.cpp',
)
# uwar_imgproc_config.h: which image operations this build has (imgproc/backend.hpp).
imgproc_conf = configuration_data()
imgproc_conf.set10('UWAR_IMGPROC_REFERENCE', get_option('imgproc') == 'reference')
configure_file(output : 'uwar_imgproc_config.h', configuration : imgproc_conf)
uwar_core_inc = include_directories('core', '.')
# The image operations (imgproc/*.hpp), by the meson option imgproc: uwar's own (fast,
# allocation-free, bit-exact with OpenCV 4.6 where tested) or plain OpenCV calls (reference,
# imgproc/reference.cpp).
uwar_core_whole = []
# Files whose tests compare them with OpenCV's float results bit for bit, in a library of
# their own for its flag: the compiler must not fuse a multiply and an add where the code does
# not (it would once FMA is enabled, e.g. -march=native).
exact_sources = ['core/uwar/enhance/fusion.cpp']
if get_option('imgproc') == 'fast'
  uwar_core_sources += files(
    'core/uwar/imgproc/contours.cpp',
    'core/uwar/imgproc/laplacian.cpp',
  )
  exact_sources += [
    'core/uwar/imgproc/pyramid.cpp',
    'core/uwar/imgproc/clahe.cpp',
    'core/uwar/imgproc/gaussian_blur.cpp',
    'core/uwar/imgproc/resize.cpp',
    'core/uwar/imgproc/box_filter.cpp',
  ]
  # The bilateral filter (bilateral.hpp) in its own libraries, for their flags: the AVX2 and
  # AVX-512 row kernels are built for those (called only on CPUs that have them), and neither file
  # lets the compiler fuse multiply-adds on its own: bit-exactness with OpenCV depends on
  # exactly which operations are fused.
  bilateral_args = ['-ffp-contract=off']
  bilateral_avx2_args = bilateral_args
  bilateral_avx512_args = bilateral_args
  if host_machine.cpu_family() == 'x86_64'
    bilateral_avx2_args += ['-mavx2', '-mfma']
    bilateral_avx512_args += ['-mavx2', '-mfma', '-mavx512f', '-mavx512cd', '-mavx512bw', '-mavx512dq', '-mavx512vl']
    # GCC 12 warns inside its own AVX-512 headers (their __Y = __Y idiom).
    bilateral_avx512_args += meson.get_compiler('cpp').get_supported_arguments('-Wno-maybe-uninitialized')
  endif
  uwar_bilateral = static_library('uwar-bilateral', 'core/uwar/imgproc/bilateral.cpp',
    include_directories : uwar_core_inc, dependencies : [opencv_dep],
    cpp_args : bilateral_args, pic : true,
    link_whole : [
      static_library('uwar-bilateral-avx2', 'core/uwar/imgproc/bilateral_avx2.cpp',
        include_directories : uwar_core_inc, dependencies : [opencv_dep],
        cpp_args : bilateral_avx2_args, pic : true),
      static_library('uwar-bilateral-avx512', 'core/uwar/imgproc/bilateral_avx512.cpp',
        include_directories : uwar_core_inc, dependencies : [opencv_dep],
        cpp_args : bilateral_avx512_args, pic : true)])
  uwar_core_whole += uwar_bilateral
else
  uwar_core_sources += files('core/uwar/imgproc/reference.cpp')
endif
uwar_core_whole += static_library('uwar-exact', files(exact_sources),
  include_directories : uwar_core_inc, dependencies : [opencv_dep],
  cpp_args : ['-ffp-contract=off'], pic : true)
uwar_core = static_library('uwar-core', uwar_core_sources,
  include_directories : uwar_core_inc,
  link_whole : uwar_core_whole,
  dependencies : [opencv_dep, apriltag_dep, eigen_dep, threads_dep],
  pic : true)
uwar_core_dep = declare_dependency(link_with : uwar_core,
  include_directories : uwar_core_inc,
  dependencies : [opencv_dep, apriltag_dep, eigen_dep, threads_dep])

# uwar-meta: the public GStreamer metadata (C API), installed with a pkg-config file.
uwar_meta_inc = include_directories('gst')
libm_dep = meson.get_compiler('c').find_library('m', required : false)
uwar_meta = library('uwarmeta-' + gst_api, 'gst/uwar/uwarmeta.c',
  include_directories : uwar_meta_inc,
  dependencies : [gst_dep, gstvideo_dep, libm_dep],
  version : '0.1.0', install : true)
install_headers('gst/uwar/uwarmeta.h', subdir : 'uwar-' + gst_api + '/uwar')
uwar_meta_dep = declare_dependency(link_with : uwar_meta,
  include_directories : uwar_meta_inc, dependencies : [gst_dep, gstvideo_dep])
pkg = import('pkgconfig')
pkg.generate(uwar_meta, name : 'uwar-meta-' + gst_api,
  description : 'uwar marker and timing metadata for GStreamer buffers',
  subdirs : 'uwar-' + gst_api, requires : ['gstreamer-1.0', 'gstreamer-video-1.0'])

# GObject-Introspection typelib (Uwar-1.0): Python and other bindings read UwMarkerMeta with
# gi alone (docs/metadata.md). Found from the build folder with GI_TYPELIB_PATH=build/lib.
# Not in a fuzzing build: g-ir-scanner links its introspection program without the sanitizer
# runtime the instrumented library needs (and the fuzzers do not use the typelib).
if not get_option('fuzz')
gnome = import('gnome')
uwar_meta_gir = gnome.generate_gir(uwar_meta,
  sources : files('gst/uwar/uwarmeta.h', 'gst/uwar/uwarmeta.c'),
  namespace : 'Uwar', nsversion : '1.0',
  identifier_prefix : 'Uw', symbol_prefix : 'uw',
  includes : ['Gst-1.0'],
  header : 'uwar/uwarmeta.h',
  export_packages : 'uwar-meta-' + gst_api,
  extra_args : ['--quiet', '--warn-all'],
  install : true)
endif
