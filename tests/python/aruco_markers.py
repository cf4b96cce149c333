"""ArUco marker images for the Python tests, through one helper on both of OpenCV's Python
APIs: cv2.aruco.drawMarker (OpenCV 4.6's contrib module, Debian 12) and
cv2.aruco.generateImageMarker (4.7+, where drawMarker is gone). The C++ side has the same
split in lib/core/uwar/detect/opencv_aruco.cpp."""
import cv2
import numpy as np


def dictionary(name="DICT_6X6_50"):
    """A predefined dictionary by name (the same call in both APIs)."""
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def marker_image(d, marker_id, side):
    """The side x side 8-bit image of marker marker_id of dictionary d, with a one-cell black
    border, as either API draws it."""
    if hasattr(cv2.aruco, "generateImageMarker"):  # OpenCV 4.7+
        return cv2.aruco.generateImageMarker(d, marker_id, side)
    return cv2.aruco.drawMarker(d, marker_id, side)


def board_png(path, first_id=10):
    """A 640x480 grey PNG with four 120 px DICT_6X6_50 markers (ids first_id .. first_id + 3)
    on white squares."""
    img = np.full((480, 640), 100, np.uint8)
    d = dictionary()
    for i, (x, y) in enumerate([(80, 60), (380, 60), (80, 280), (380, 280)]):
        img[y - 30:y + 150, x - 30:x + 150] = 255
        img[y:y + 120, x:x + 120] = marker_image(d, first_id + i, 120)
    cv2.imwrite(str(path), img)
