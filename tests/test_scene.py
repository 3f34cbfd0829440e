"""The scene renderer: exact truth, shadows/occlusions, reflections, targets, determinism, bad input.

Small cameras keep these fast; the full 640x480 demo is in tests/test_demo.py (slow).
"""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from plazer import model, scene
from plazer.camera import Camera, LaserPlane
from plazer.errors import ConfigError, FrameError

CAM = Camera(160, 120, 150.0, 150.0, 79.5, 59.5)
LASER = LaserPlane.through((0.0, 0.1, 0.0), (0.0, 1.0, 0.0))
CLEAN = scene.RenderSettings(noise_sigma=0.0, speckle_contrast=0.0, laser_power=600.0)
WALL = scene.Material(albedo=(0.6, 0.6, 0.6), laser_albedo=0.8, texture="plain")


def wall_at(z: float, **kw: object) -> scene.Rectangle:
    return scene.Rectangle(scene.Pose.at((0.0, 0.0, z)), kw.get("material", WALL))


def test_flat_wall_truth_is_analytic() -> None:
    # Laser plane y = 0.1 parallel to the axis, wall at z = 1: every column sees the line at cy + f*b/z.
    r = scene.render(scene.Scene((wall_at(1.0),)), CAM, LASER, CLEAN)
    t = r.truth
    assert np.all(np.isfinite(t.row))
    np.testing.assert_allclose(t.row, 59.5 + 150.0 * 0.1 / 1.0, atol=1e-9)
    x = (np.arange(160) - 79.5) / 150.0
    np.testing.assert_allclose(t.point, np.stack([x, np.full(160, 0.1), np.ones(160)], axis=1), atol=1e-9)
    np.testing.assert_allclose(t.range_camera, np.sqrt(x**2 + 0.01 + 1.0), atol=1e-9)
    np.testing.assert_allclose(t.range_laser, np.sqrt(x**2 + 1.0), atol=1e-9)
    assert np.all(np.isnan(t.reflection_row)) and np.all(t.surface == 0) and np.all(t.lit_count == 1)


def test_truth_is_the_centre_of_the_rendered_profile() -> None:
    # A slanted wall and a cylinder: the truth (geometric crossing) and the noise-free centroid of the rendered
    # direct laser light agree, so "true row" is where the camera sees the line's centre.
    metal = scene.Material(albedo=(0.5, 0.5, 0.5), laser_albedo=0.9, texture="plain")
    s = scene.Scene((scene.Rectangle(scene.Pose.at((0.0, 0.0, 1.2), yaw_deg=30), WALL),
                     scene.Cylinder(scene.Pose.at((0.15, 0.1, 0.6)), metal, radius=0.05, half_height=0.2)))
    # A line at least ~1 px wide: the centroid of a narrower one's pixel values carries the binning
    # ("pixel-locking") error of any pixelated camera, which is the detector's problem, not the truth's.
    t = scene.render(s, CAM, LASER, replace(CLEAN, beam_sigma=0.006)).truth
    ok = np.isfinite(t.row)
    # Away from the cylinder's silhouette (where a profile is cut by the edge) the two agree to 0.01 px.
    same = t.surface == np.r_[t.surface[0], t.surface[:-1]]
    interior = ok & same & np.r_[same[1:], True]
    interior &= np.convolve(interior, np.ones(5), "same") == 5
    assert interior.sum() > 100
    assert np.max(np.abs(t.profile_row[interior] - t.row[interior])) < 0.01


def test_camera_occlusion_removes_truth_and_light() -> None:
    # A box hanging above the laser plane (never lit) hides the line on the wall behind it from the camera.
    shelf = scene.Box(scene.Pose.at((0.0, -0.05, 0.4)), WALL, half=(0.05, 0.1, 0.02))
    r = scene.render(scene.Scene((wall_at(1.0), shelf)), CAM, LASER, CLEAN)
    u_edge = 150.0 * 0.05 / 0.38  # half-width of the shelf's front face, px
    hidden = np.abs(np.arange(160) - 79.5) < u_edge - 2
    assert hidden.sum() > 20
    assert np.all(np.isnan(r.truth.row[hidden]))
    assert np.all(np.isfinite(r.truth.row[np.abs(np.arange(160) - 79.5) > u_edge + 12]))
    pos = model.process(r.frame, model.Config(threshold=40))
    assert np.all(np.isnan(pos.column_rows()[hidden]))


def test_laser_shadow_is_dark_and_has_no_truth() -> None:
    # Laser to the side of the camera: a post in front casts a shadow on the wall that the camera sees.
    laser = LaserPlane.through((0.2, 0.1, 0.0), (0.0, 1.0, 0.0))
    post = scene.Cylinder(scene.Pose.at((0.1, 0.1, 0.5)), WALL, radius=0.02, half_height=0.3)
    r = scene.render(scene.Scene((wall_at(1.0), post)), CAM, laser, CLEAN)
    t = r.truth
    on_wall_unlit = (t.surface != 1) & np.isnan(t.row)
    # The camera sees the wall in these columns (centre ray hits the wall) but the laser does not reach it.
    assert on_wall_unlit.sum() >= 3
    assert np.all(t.laser[:, on_wall_unlit].max(axis=0) < 1.0)
    assert np.all(np.isfinite(t.row[:40]))


def test_mirror_throws_a_weaker_second_line() -> None:
    glossy = scene.Material(albedo=(0.2, 0.2, 0.2), laser_albedo=0.2, texture="plain", mirror=0.6)
    mirror = scene.Rectangle(scene.Pose.at((0.45, 0.1, 0.6), yaw_deg=80, pitch_deg=-12), glossy, half=(0.1, 0.05))
    r = scene.render(scene.Scene((wall_at(1.0), mirror)), CAM, LASER, CLEAN)
    t = r.truth
    both = np.isfinite(t.reflection_row) & np.isfinite(t.row)
    assert both.sum() >= 10
    assert np.all(np.abs(t.reflection_row[both] - t.row[both]) > 3)
    # The second line is really in the frame, and dimmer than the real one in the same column.
    dark = scene.render(scene.Scene((wall_at(1.0), mirror)), CAM, LASER, replace(CLEAN, laser_power=0.0)).frame
    lit = r.frame[..., 0].astype(int) - dark[..., 0].astype(int)
    for c in np.nonzero(both)[0]:
        rr, dr = int(round(t.reflection_row[c])), int(round(t.row[c]))
        refl_peak, direct_peak = lit[rr - 2: rr + 3, c].max(), lit[dr - 2: dr + 3, c].max()
        assert 10 < refl_peak < direct_peak


def test_saturation_noise_and_determinism() -> None:
    s = scene.Scene((wall_at(0.35),))
    noisy = scene.RenderSettings(laser_power=2000.0, seed=3)
    a = scene.render(s, CAM, LASER, noisy)
    b = scene.render(s, CAM, LASER, noisy)
    c = scene.render(s, CAM, LASER, replace(noisy, seed=4))
    assert np.array_equal(a.frame, b.frame)
    assert not np.array_equal(a.frame, c.frame)
    assert a.frame.dtype == np.uint8 and a.frame.shape == (120, 160, 3)
    assert (a.frame[..., 0] == 255).sum() > 160  # the near line saturates
    # Sensor noise: away from the line the frame scatters around the ambient with sigma ~2 DN.
    quiet = np.asarray(a.frame[:30, :, 1], dtype=np.float64)
    clean = scene.render(s, CAM, LASER, replace(noisy, noise_sigma=0.0, speckle_contrast=0.0)).frame[:30, :, 1]
    assert 1.5 < np.std(quiet - clean) < 2.5


def test_distorted_camera_truth_projects_back() -> None:
    cam = Camera(160, 120, 150.0, 150.0, 80.0, 60.0, (-0.2, 0.05, 0.001, -0.001, 0.0))
    t = scene.render(scene.Scene((scene.Rectangle(scene.Pose.at((0, 0, 0.8), yaw_deg=-20), WALL),)), cam, LASER,
                     CLEAN).truth
    ok = np.isfinite(t.row)
    assert ok.sum() > 140
    px = cam.project(t.point[ok])
    np.testing.assert_allclose(px[:, 0], np.nonzero(ok)[0], atol=1e-6)
    np.testing.assert_allclose(px[:, 1], t.row[ok], atol=1e-6)


def test_render_target_chessboard_and_laser() -> None:
    cam = Camera(320, 240, 300.0, 300.0, 159.5, 119.5)
    laser = LaserPlane.through((0.0, 0.08, 0.0), (0.0, 1.0, 0.05))
    pose = scene.Pose.at((-0.1, -0.05, 0.6), yaw_deg=15, pitch_deg=-10)
    img, truth = scene.render_target(cam, laser, pose, (7, 5, 0.025))
    assert img.shape == (240, 320, 3)
    grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    ok, corners = cv2.findChessboardCorners(grey, (7, 5))
    assert ok
    corners = cv2.cornerSubPix(grey, corners, (5, 5), (-1, -1),
                               (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)).reshape(-1, 2)
    err = corners - truth.corners
    if np.abs(err).max() > 5:  # OpenCV may list the corners from the other end
        err = corners[::-1] - truth.corners
    assert np.abs(err.mean(axis=0)).max() < 0.1 and np.linalg.norm(err, axis=1).max() < 0.7
    assert truth.object_points.shape == (35, 3)
    lit = np.isfinite(truth.laser.row)
    assert lit.sum() > 100
    n, off = truth.target_plane
    np.testing.assert_allclose(truth.laser.point[lit] @ n, off, atol=1e-9)
    np.testing.assert_allclose(truth.laser.point[lit] @ laser.n, laser.offset, atol=1e-9)
    dark, _ = scene.render_target(cam, laser, pose, (7, 5, 0.025), laser_on=False)
    assert int(img[..., 0].astype(int).sum()) > int(dark[..., 0].astype(int).sum())


def test_ambient_image_replaces_the_procedural_ambient() -> None:
    amb = np.zeros((120, 160, 3))
    amb[:, :80] = 50.0
    r = scene.render(scene.Scene((wall_at(1.0),)), CAM, LASER, replace(CLEAN, laser_power=0.0), ambient_image=amb)
    assert np.all(r.frame[:, :80] == 50) and np.all(r.frame[:, 80:] == 0)
    with pytest.raises(FrameError):
        scene.render(scene.Scene(()), CAM, LASER, ambient_image=np.zeros((10, 10, 3)))


def test_demo_scene_has_required_features() -> None:
    s = scene.demo_scene()
    assert any(x.material.mirror > 0 for x in s.surfaces)
    st = scene.demo_settings()
    assert st.noise_sigma == 2.0 and st.ambient_max == 80.0 and st.speckle_contrast > 0


@pytest.mark.parametrize(
    "make",
    [
        lambda: scene.Pose(np.ones((3, 3)), np.zeros(3)),
        lambda: scene.Pose(np.eye(3), np.zeros(2)),
        lambda: scene.Material(albedo=(1.2, 0, 0)),
        lambda: scene.Material(texture="marble"),
        lambda: scene.Box(scene.Pose(), WALL, half=(0.1, -1, 0.1)),
        lambda: scene.Cylinder(scene.Pose(), WALL, radius=0.0),
        lambda: scene.Rectangle(scene.Pose(), WALL, half=(1.0,)),
        lambda: scene.Scene((scene.Box(scene.Pose(), scene.Material(mirror=0.5)),)),
        lambda: scene.Scene(("not a surface",)),
        lambda: scene.RenderSettings(noise_sigma=-1),
        lambda: scene.RenderSettings(supersample=(0, 4)),
        lambda: scene.RenderSettings(speckle_contrast=1.5),
        lambda: scene.render(scene.Scene(()), "camera", LASER),
        lambda: scene.render_target(CAM, LASER, scene.Pose.at((0, 0, 1)), (7, 5)),
        lambda: scene.render_target(CAM, LASER, scene.Pose.at((0, 0, 1)), (1, 5, 0.02)),
        lambda: scene.render_target(CAM, LASER, "pose", (7, 5, 0.02)),
    ],
)
def test_bad_input_is_config_error(make: object) -> None:
    with pytest.raises(ConfigError):
        make()  # type: ignore[operator]
