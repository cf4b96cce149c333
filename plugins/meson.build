# The uwar plugin: one source file per element, thin shells around lib/core.
uwar_plugin_sources = files(
  'plugin.cpp',
  'uwcommon.cpp',
  'uwsettings.cpp',
  # enhancers (base classes, then elements)
  'uwrgbframe.cpp',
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

# --wrap=_Unwind_Resume: the plugin's landing pads resume with the unwinder libstdc++ raised
# with (libgcc_s's or libunwind.so.8's, by the application's load order; unwind_bridge.cpp).
# Neither the dynamic linker's choice (Python after `import cv2`) nor a static libgcc
# (gst-launch-1.0) is right in every order: either way an exception with cleanups in the plugin
# aborted the process (tests/python/test_unwind.py).
uwar_plugin = library('gstuwar', uwar_plugin_sources + files('unwind_bridge.cpp'),
  dependencies : [uwar_core_dep, uwar_meta_dep, gst_dep, gstbase_dep, gstvideo_dep],
  link_args : ['-Wl,--wrap=_Unwind_Resume'],
  install : true, install_dir : plugins_install_dir)
