# The uwar plugin: one source file per element, thin shells around lib/core.
uwar_plugin_sources = files(
  'plugin.cpp',
  'uwcommon.cpp',
  'uwsettings.cpp',
  # enhancers (base classes, then elements)
  'uwcolorenhancer.cpp',
  'uwyenhancer.cpp',
  'uwgaussian.cpp',
  'uwmedian.cpp',
  'uwbilateral.cpp',
  'uwhisteq.cpp',
  'uwclahe.cpp',
  'uwdeblur.cpp',
  'uwwb.cpp',
  'uwmbwb.cpp',
  'uwfusion.cpp',
  'uwbcp.cpp',
  'uwauto.cpp',
  # detectors
  'uwdetector.cpp',
  'arucodetect.cpp',
  'aruco3detect.cpp',
  'uwaruco.cpp',
  'apriltagdetect.cpp',
  # tracking
  'uwtrack.cpp',
  # scoring
  'uwcountsink.cpp',
  # pose and augmented reality
  'uwpose.cpp',
  'uwoverlay.cpp',
  # sources
  'uwscenesrc.cpp',
)

# -static-libgcc: the plugin's unwinder is its own. An application that loads libunwind.so.8
# into the global scope first (Python after `import cv2`, GStreamer's own dependency) otherwise
# binds the plugin's _Unwind_Resume to libunwind's, which cannot resume what libstdc++'s
# libgcc_s raised: any exception with cleanups in the plugin crashed the process
# (tests/python/test_unwind.py).
uwar_plugin = library('gstuwar', uwar_plugin_sources,
  dependencies : [uwar_core_dep, uwar_meta_dep, gst_dep, gstbase_dep, gstvideo_dep],
  link_args : ['-static-libgcc'],
  install : true, install_dir : plugins_install_dir)
