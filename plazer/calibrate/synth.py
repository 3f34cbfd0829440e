"""Small renderer of calibration views: a chessboard on a flat white target, and the laser line on it.

Used to prove the calibration against exact ground truth (and by the end-to-end demo test).  The target is
an unbounded white plane with the board printed on it, so a laser line can fall on white beside the board;
pixels are supersampled (``ss`` x ``ss``) so board edges and the laser's Gaussian profile are area-averaged
like a real sensor's, and sensor noise is added after that.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..camera import Camera, LaserPlane

__all__ = ["TargetRenderer", "pose_looking_at"]

WHITE = 210.0
BLACK = 25.0


def pose_looking_at(centre: np.ndarray, tilt_x_deg: float = 0.0, tilt_y_deg: float = 0.0,
                    roll_deg: float = 0.0) -> np.ndarray:
    """Rotation of a target facing the camera (board z away from the camera), tilted about its x and y axes."""
    def rot(axis: int, deg: float) -> np.ndarray:
        v = np.zeros(3)
        v[axis] = np.radians(deg)
        return cv2.Rodrigues(v)[0]
    return rot(2, roll_deg) @ rot(1, tilt_y_deg) @ rot(0, tilt_x_deg)


@dataclass
class TargetRenderer:
    """Renders views of one camera; the per-subpixel rays are computed once (undistortion is the slow part)."""

    camera: Camera
    ss: int = 3

    def __post_init__(self) -> None:
        w, h, s = self.camera.width, self.camera.height, self.ss
        off = (np.arange(s) + 0.5) / s - 0.5
        u = (np.arange(w)[None, :, None] + off[None, None, :]).repeat(h, 0)  # (h, w, s)
        v = (np.arange(h)[:, None, None] + off[None, None, :]).repeat(w, 1)
        uu = np.repeat(u[:, :, None, :], s, axis=2)  # (h, w, s, s): [.., j, i] -> column offset i
        vv = np.repeat(v[:, :, :, None], s, axis=3)  # row offset j
        px = np.stack([uu.ravel(), vv.ravel()], axis=1)
        self._rays = self.camera.rays(px).astype(np.float64)

    def _hits(self, r: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = r[:, 2]
        d = float(n @ t)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = d / (self._rays @ n)
        ok = np.isfinite(s) & (s > 0)
        pts = self._rays * np.where(ok, s, 0.0)[:, None]
        board = (pts - t) @ r
        return pts, board, ok

    def _finish(self, sub: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
        h, w, s = self.camera.height, self.camera.width, self.ss
        img = sub.reshape(h, w, s * s).mean(axis=2)
        if noise > 0:
            img = img + rng.normal(0.0, noise, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def albedo(self, r: np.ndarray, t: np.ndarray, pattern: tuple[int, int], square_m: float) -> np.ndarray:
        """Per-subpixel reflectance of the target (0 where the ray misses it)."""
        _, b, ok = self._hits(np.asarray(r, float), np.asarray(t, float).reshape(3))
        cols, rows = pattern
        i = np.floor(b[:, 0] / square_m)
        j = np.floor(b[:, 1] / square_m)
        inside = (i >= -1) & (i <= cols - 1) & (j >= -1) & (j <= rows - 1)
        black = inside & ((i + j) % 2 == 0)
        return np.where(ok, np.where(black, BLACK, WHITE), 0.0) / 255.0

    def board(self, r: np.ndarray, t: np.ndarray, pattern: tuple[int, int], square_m: float, *,
              ambient: float = 255.0, noise: float = 2.0, seed: int = 0) -> np.ndarray:
        """Greyscale (H, W) uint8 image of the board at pose (R, t): X_cam = R X_board + t."""
        rng = np.random.default_rng(seed)
        return self._finish(ambient * self.albedo(r, t, pattern, square_m), rng, noise)

    def laser(self, r: np.ndarray, t: np.ndarray, pattern: tuple[int, int], square_m: float,
              laser: LaserPlane, *, ambient: float = 60.0, peak: float = 320.0, sheet_sigma_m: float = 0.0005,
              divergence_rad: float = 0.001,
              noise: float = 2.0, seed: int = 0, laser_on: bool = True) -> np.ndarray:
        """RGB (H, W, 3) uint8 frame of the target under dim ambient light, with the laser line if ``laser_on``.

        The laser is red: it adds to the red channel only; the sheet has a Gaussian thickness profile that
        widens with the distance from the laser (``sheet_sigma_m + divergence_rad * range``), as a real fan does.
        """
        rng = np.random.default_rng(seed)
        r = np.asarray(r, float)
        t = np.asarray(t, float).reshape(3)
        a = self.albedo(r, t, pattern, square_m)
        pts, _, ok = self._hits(r, t)
        base = ambient * a
        red = base.copy()
        if laser_on:
            dist = pts @ laser.n - laser.offset
            sigma = sheet_sigma_m + divergence_rad * np.linalg.norm(pts - np.asarray(laser.origin), axis=1)
            red = red + np.where(ok, peak * a * np.exp(-0.5 * (dist / sigma) ** 2), 0.0)
        chans = [self._finish(red, rng, noise), self._finish(base, rng, noise), self._finish(base, rng, noise)]
        return np.stack(chans, axis=2)
