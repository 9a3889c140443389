"""Pictures for people: colourised disparity and confidence, wave lines and horizon drawn on.

Plain numpy/OpenCV (no rclpy); used by the Foxglove bridge and the demo report. Images are
RGB uint8, HxWx3; line endpoints and the horizon are in pixels of that image (u right, v down).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

#: colours (RGB) of the overlays
LINE_COLOURS = {0: (255, 255, 0), 1: (0, 255, 0), 2: (255, 165, 0), 3: (255, 0, 0)}  # by size class
HORIZON_COLOUR = (255, 0, 255)


def colourise(
    values: np.ndarray, low: float, high: float, valid: np.ndarray | None = None, colormap: int = cv2.COLORMAP_TURBO
) -> np.ndarray:
    """RGB picture of a float map scaled from [low, high]; invalid (or NaN) pixels black."""
    v = np.asarray(values, dtype=np.float32)
    ok = np.isfinite(v) if valid is None else (valid & np.isfinite(v))
    span = max(high - low, 1e-6)
    scaled = np.clip((np.where(ok, v, low) - low) / span * 255.0, 0, 255).astype(np.uint8)
    bgr = cv2.applyColorMap(scaled, colormap)
    bgr[~ok] = 0
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def to_rgb(image: np.ndarray) -> np.ndarray:
    """An RGB uint8 copy of a grey or RGB image."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = cv2.convertScaleAbs(img.astype(np.float32), alpha=255.0 if img.max() <= 1.0 else 1.0)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if img.ndim == 2 else img.copy()


def draw_lines(
    image: np.ndarray, lines: Iterable[Sequence[float]], size_classes: Iterable[int] | None = None, thickness: int = 2
) -> np.ndarray:
    """Draw (u1, v1, u2, v2) segments, coloured by size class (0 unknown .. 3 large), in place."""
    classes = list(size_classes) if size_classes is not None else None
    for i, (u1, v1, u2, v2) in enumerate(lines):
        colour = LINE_COLOURS.get(classes[i] if classes else 0, LINE_COLOURS[0])
        cv2.line(
            image, (int(round(u1)), int(round(v1))), (int(round(u2)), int(round(v2))), colour, thickness, cv2.LINE_AA
        )
    return image


def draw_horizon(image: np.ndarray, slope: float, intercept: float, thickness: int = 1) -> np.ndarray:
    """Draw the line v = slope * u + intercept across the image, in place."""
    w = image.shape[1]
    p1 = (0, int(round(intercept)))
    p2 = (w - 1, int(round(slope * (w - 1) + intercept)))
    cv2.line(image, p1, p2, HORIZON_COLOUR, thickness, cv2.LINE_AA)
    return image
