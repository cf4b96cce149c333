project('uwar', 'cpp', 'c',
  version : '0.1.0',
  license : 'LGPL-2.1-or-later',
  meson_version : '>= 1.0.0',
  default_options : ['cpp_std=c++17', 'buildtype=release', 'warning_level=2',
                     'b_ndebug=if-release'])

gst_api = '1.0'
gst_dep = dependency('gstreamer-1.0', version : '>= 1.22')
gstbase_dep = dependency('gstreamer-base-1.0', version : '>= 1.22')
gstvideo_dep = dependency('gstreamer-video-1.0', version : '>= 1.22')
glib_dep = dependency('glib-2.0')
opencv_dep = dependency('opencv4', version : '>= 4.6')
apriltag_dep = dependency('apriltag')
eigen_dep = dependency('eigen3')
threads_dep = dependency('threads')

add_project_arguments('-DGST_USE_UNSTABLE_API', language : ['c', 'cpp'])
# OpenCV's headers are noisy at warning_level=2.
add_project_arguments('-Wno-unused-parameter', '-Wno-missing-field-initializers',
                      language : ['c', 'cpp'])

plugins_install_dir = get_option('libdir') / 'gstreamer-1.0'

if get_option('fuzz')
  # Coverage instrumentation for our own code, so the fuzzers see into uwar-core.
  add_project_arguments('-fsanitize=fuzzer-no-link,address,undefined', '-g', language : ['c', 'cpp'])
  add_project_link_arguments('-fsanitize=address,undefined', language : ['c', 'cpp'])
endif
subdir('lib')
if get_option('fuzz')
  # A fuzzing build (clang, ./uwar fuzz) needs only the libraries and the targets.
  subdir('tests/fuzz')
  subdir_done()
endif
subdir('plugins')
subdir('tests')
subdir('bench')
