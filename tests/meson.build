# Every test is a gtest binary run by meson; ./uwar test sums their JUnit reports.
gtest_dep = dependency('gtest')
gstapp_dep = dependency('gstreamer-app-1.0')

test_util = static_library('uwtest', 'testutil.cpp', 'main.cpp',
  cpp_args : ['-DUWAR_SOURCE_DIR="' + meson.project_source_root() + '"'],
  dependencies : [gtest_dep, gst_dep, gstapp_dep, gstvideo_dep, uwar_meta_dep, opencv_dep])
test_util_dep = declare_dependency(link_with : test_util,
  dependencies : [gtest_dep, gst_dep, gstapp_dep, gstvideo_dep, uwar_meta_dep, uwar_core_dep])

# The same counter as a library for LD_PRELOAD: `./uwar stress longrun` logs gst-launch-1.0's
# live heap with it (UWAR_HEAP_LOG).
uw_heapcount = shared_module('uwheapcount', 'heapcount.c', dependencies : dependency('threads'))

# The tests' environment; test_env_sse2 is the same with OpenCV kept to its SSE2 baseline.
test_envs = []
foreach cpu_disable : ['', 'AVX2']
  e = environment()
  e.set('GST_PLUGIN_PATH', meson.project_build_root() / 'plugins')
  e.set('GST_REGISTRY', meson.project_build_root() / 'tests' / 'registry.bin')
  e.set('GST_PLUGIN_SYSTEM_PATH_1_0', '')
  e.append('GST_PLUGIN_SYSTEM_PATH_1_0', '/usr/lib/x86_64-linux-gnu/gstreamer-1.0')
  e.set('UWAR_RESULTS', meson.project_build_root() / 'test-results')
  if cpu_disable != ''
    e.set('OPENCV_CPU_DISABLE', cpu_disable)
  endif
  test_envs += e
endforeach
test_env = test_envs[0]
test_env_sse2 = test_envs[1]

# [name, sources]: one binary each. Keep one file per area.
uwar_tests = [
  ['meta', files('test_meta.cpp')],
  ['detectors', files('test_detectors.cpp')],
  ['uwaruco', files('test_uwaruco.cpp')],
  ['stress', files('test_stress.cpp')],
  ['enhancers', files('test_enhancers.cpp')],
  ['fusion_bcp', files('test_fusion_bcp.cpp')],
  ['scene', files('test_scene.cpp')],
  ['countsink', files('test_countsink.cpp')],
  ['apriltag', files('test_apriltag.cpp')],
  ['pose', files('test_pose.cpp')],
  ['fuzz_regressions', files('test_fuzz_regressions.cpp')],
  ['storage_file', files('test_storage_file.cpp')],
  ['files', files('test_files.cpp')],
  ['track', files('test_track.cpp')],
  ['id_set', files('test_id_set.cpp')],
  ['chain', files('test_chain.cpp')],
  ['auto', files('test_auto.cpp')],
  # heapcount.c replaces malloc in this binary: live allocations counted (docs/reliability.md)
  ['memory', files('test_memory.cpp', 'heapcount.c')],
]

foreach t : uwar_tests
  exe = executable('test_' + t[0], t[1], dependencies : [test_util_dep],
    cpp_args : ['-DUWAR_SOURCE_DIR="' + meson.project_source_root() + '"'])
  test(t[0], exe, env : test_env, timeout : 900,
    args : ['--gtest_output=xml:' + meson.project_build_root() / 'test-results' / t[0] + '.xml'],
    depends : uwar_plugin)
endforeach

# The filters that equal OpenCV's on the code path OpenCV dispatches to, again with OpenCV
# (and so ours) kept to its SSE2 baseline, as on a CPU without AVX2.
test('enhancers_sse2', executable('test_enhancers_sse2', files('test_enhancers.cpp'), dependencies : [test_util_dep],
    cpp_args : ['-DUWAR_SOURCE_DIR="' + meson.project_source_root() + '"']),
  env : test_env_sse2, timeout : 900,
  args : ['--gtest_filter=Bilateral.*:GaussianBlur.*:Clahe.*',
          '--gtest_output=xml:' + meson.project_build_root() / 'test-results' / 'enhancers_sse2.xml'],
  depends : uwar_plugin)

# The C example of docs/metadata.md builds against the meta library and finds markers.
read_markers = executable('read_markers', meson.project_source_root() / 'docs/examples/read_markers.c',
  dependencies : [uwar_meta_dep, gst_dep])
