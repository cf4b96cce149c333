/* arucodetect: OpenCV's classic ArUco detector. aruco3detect derives from it. */
#pragma once

#include "uwdetector.h"

#include "uwar/detect/opencv_aruco.hpp"

G_BEGIN_DECLS

#define UW_TYPE_ARUCO_DETECT (uw_aruco_detect_get_type())
G_DECLARE_DERIVABLE_TYPE(UwArucoDetect, uw_aruco_detect, UW, ARUCO_DETECT, UwDetector)

struct _UwArucoDetectClass {
  UwDetectorClass parent_class;
  /* Turns the property values into the parameters handed to OpenCV (aruco3detect adds
   * its fast mode here). Called with the object lock held. */
  void (*adjust_parameters)(UwArucoDetect *self, cv::aruco::DetectorParameters *params);
};

G_END_DECLS

GST_ELEMENT_REGISTER_DECLARE(arucodetect);
