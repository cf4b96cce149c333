# Benchmarks (not tests: speed is measured here, never asserted in timed tests).
executable('bench_enhancers', 'bench_enhancers.cpp',
  dependencies : [uwar_core_dep, uwar_meta_dep, gst_dep, dependency('gstreamer-app-1.0'), gstvideo_dep])
executable('bench_detectors', 'bench_detectors.cpp',
  dependencies : [uwar_core_dep, uwar_meta_dep, gst_dep, dependency('gstreamer-app-1.0'), gstvideo_dep])
executable('bench_alloc', 'bench_alloc.cpp',
  dependencies : [uwar_core_dep, uwar_meta_dep, gst_dep, dependency('gstreamer-app-1.0'), gstvideo_dep])
executable('bench_scene', 'bench_scene.cpp', dependencies : [uwar_core_dep])
executable('bench_imgproc', 'bench_imgproc.cpp', dependencies : [uwar_core_dep])
executable('scene_frames', 'scene_frames.cpp', dependencies : [uwar_core_dep, opencv_dep])
executable('auto_replay', 'auto_replay.cpp', dependencies : [uwar_core_dep])
executable('bench_acquire', 'bench_acquire.cpp', dependencies : [uwar_core_dep, opencv_dep])
