"""Analytic dough shapes for the camera and perception tests (known area, centre and axes)."""
import numpy as np

TABLE_Z = 0.72


def cap(cx: float, cy: float, a: float, b: float, angle: float, height: float):
    """Ellipsoidal cap h = H sqrt(1 - u^2 - v^2) over an ellipse (semi-axes a, b at angle)."""
    c, s = np.cos(angle), np.sin(angle)

    def heights(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx, dy = x - cx, y - cy
        u, v = (c * dx + s * dy) / a, (-s * dx + c * dy) / b
        return height * np.sqrt(np.clip(1.0 - u * u - v * v, 0.0, None))
    return heights
