"""The tests' marker helper (aruco_markers.py) on both of OpenCV's Python ArUco APIs."""
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import cv2  # noqa: E402
import aruco_markers  # noqa: E402


def test_marker_images_come_from_generate_image_marker_where_opencv_has_it(monkeypatch):
    real = getattr(cv2.aruco, "generateImageMarker", None) or cv2.aruco.drawMarker
    calls = []

    def generate(d, marker_id, side):
        calls.append(marker_id)
        return real(d, marker_id, side)

    monkeypatch.setattr(cv2.aruco, "generateImageMarker", generate, raising=False)
    img = aruco_markers.marker_image(aruco_markers.dictionary(), 7, 80)
    assert calls == [7]
    assert img.shape == (80, 80)


def test_marker_images_fall_back_to_draw_marker_on_opencv_4_6(monkeypatch):
    if not hasattr(cv2.aruco, "drawMarker"):
        pytest.skip(f"OpenCV {cv2.__version__} has no cv2.aruco.drawMarker (4.7+)")
    monkeypatch.delattr(cv2.aruco, "generateImageMarker", raising=False)
    img = aruco_markers.marker_image(aruco_markers.dictionary(), 7, 80)
    assert img.shape == (80, 80)
    # A 6x6 marker in 8 cells of 10 px: the one-cell border is black, the inside has white.
    assert (img[:10] == 0).all() and (img[:, -10:] == 0).all()
    assert img[10:70, 10:70].max() == 255


def test_the_board_image_holds_four_markers_that_opencv_finds(tmp_path):
    path = tmp_path / "board.png"
    aruco_markers.board_png(path)
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    d = aruco_markers.dictionary()
    if hasattr(cv2.aruco, "ArucoDetector"):  # OpenCV 4.7+
        _, ids, _ = cv2.aruco.ArucoDetector(d).detectMarkers(img)
    else:
        _, ids, _ = cv2.aruco.detectMarkers(img, d)
    assert sorted(ids.ravel().tolist()) == [10, 11, 12, 13]
