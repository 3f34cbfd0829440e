"""Calibration inputs are checked: refinement parameters, degenerate laser planes, YAML numbers in every form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from plazer import cli
from plazer.calibrate import calfile
from plazer.camera import DEMO_CAMERA, DEMO_LASER, LaserPlane
from plazer.errors import ConfigError


@pytest.mark.parametrize("eps", ["nan", "-1", "0", "inf", "-inf", "1e400", "x"])
def test_calibrate_camera_refuses_bad_subpix_eps(eps: str, tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    img = tmp_path / "board.png"
    img.write_bytes(b"")  # never read: the option is refused first
    rc = cli.main(["calibrate", "camera", str(img), "--pattern", "9x6", "--square", "25", "--subpix-eps", eps,
                   "--out", str(tmp_path / "cal.yml")])
    out, err = capfd.readouterr()
    assert rc == 2 and out == "" and err.count("\n") == 1 and "--subpix-eps" in err
    assert not (tmp_path / "cal.yml").exists()


@pytest.mark.parametrize("argv", [
    ["--subpix-window", "0"], ["--subpix-window", "nan"], ["--min-views", "0"], ["--square", "nan"],
    ["--square", "-25"], ["--square", "0"],
])
def test_calibrate_camera_refuses_other_refinement_values(argv: list[str], tmp_path: Path,
                                                          capfd: pytest.CaptureFixture) -> None:
    base = ["calibrate", "camera", str(tmp_path / "b.png"), "--pattern", "9x6", "--square", "25"]
    assert cli.main([*base, *argv]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and argv[0] in err


def _doc(laser: LaserPlane | None = None, **camera: object) -> dict:
    cam = {"fx": 600.0, "fy": 600.0, "cx": 319.5, "cy": 239.5, "dist": [0.0, 0.0, 0.0, 0.0, 0.0], **camera}
    laser = laser or DEMO_LASER
    return {"format": "plazer-calibration", "version": 1, "image_size": {"width": 640, "height": 480},
            "camera": cam, "laser": {"normal": list(laser.normal), "offset_m": laser.offset}}


def test_plane_through_the_camera_centre_is_refused() -> None:
    with pytest.raises(ConfigError, match="camera centre"):
        calfile.from_dict(_doc(LaserPlane(normal=(0.0, 0.0, 1.0), offset=0.0)), "cal.yml")
    with pytest.raises(ConfigError, match="camera centre"):
        calfile.from_dict(_doc(LaserPlane(normal=(0.0, 1.0, 0.0), offset=2e-4)), "cal.yml")


def test_plane_parallel_to_every_ray_is_refused() -> None:
    # A sheet 5 m to the side of a narrow camera (0.04 degrees across) whose rays meet it only 15 km away.
    plane = LaserPlane(normal=(1.0, 0.0, 0.0), offset=-5.0)
    with pytest.raises(ConfigError, match="nearly parallel"):
        calfile.from_dict(_doc(plane, fx=1e6, fy=1e6), "cal.yml")
    # The same sheet is fine for the demo camera, which sees it 9 m away at its left edge.
    calfile.from_dict(_doc(plane), "cal.yml")
    # A sheet behind the camera.
    with pytest.raises(ConfigError, match="behind the camera"):
        calfile.from_dict(_doc(LaserPlane(normal=(0.0, 0.0, 1.0), offset=-1.0)), "cal.yml")


def test_the_demo_rig_passes_the_geometry_check() -> None:
    calfile.check_geometry(DEMO_CAMERA, DEMO_LASER, "demo")
    cal = calfile.from_dict(_doc(), "cal.yml")
    assert cal.laser.offset == pytest.approx(DEMO_LASER.offset)


@pytest.mark.parametrize("text, value", [
    ("1e3", 1000.0), ("1E3", 1000.0), ("+1e3", 1000.0), ("-1e-3", -0.001), ("6.0e+2", 600.0), ("1.e3", 1000.0),
    (".5e3", 500.0), ("1_000.0", 1000.0), ("600", 600), ("6.0E2", 600.0),
])
def test_yaml_numbers_in_every_form(text: str, value: float, tmp_path: Path) -> None:
    p = tmp_path / "cal.yml"
    p.write_text("format: plazer-calibration\nversion: 1\nimage_size: {width: 640, height: 480}\n"
                 f"camera: {{fx: 600, fy: 600, cx: 319.5, cy: 239.5, dist: [{text}, 0, 0, 0, 0]}}\n")
    cal = calfile.load(p)
    assert cal.camera.dist[0] == value


def test_yaml_strings_stay_strings(tmp_path: Path) -> None:
    p = tmp_path / "cal.yml"
    p.write_text("format: plazer-calibration\nversion: 1\nimage_size: {width: 640, height: 480}\n"
                 "camera: {fx: '1e3', fy: 600, cx: 319.5, cy: 239.5, dist: [0, 0, 0, 0, 0]}\n")
    with pytest.raises(ConfigError, match="must be a number"):
        calfile.load(p)
    assert yaml.safe_load("x: 1e3")["x"] == "1e3"  # PyYAML's own loader is left as it was


def test_image_size_written_as_a_float_is_accepted(tmp_path: Path) -> None:
    p = tmp_path / "cal.yml"
    p.write_text("format: plazer-calibration\nversion: 1\nimage_size: {width: 6.4e2, height: 480.0}\n"
                 "camera: {fx: 600, fy: 600, cx: 319.5, cy: 239.5, dist: [0, 0, 0, 0, 0]}\n")
    assert calfile.load(p).image_size == (640, 480)


def test_calibration_file_is_replaced_whole(tmp_path: Path) -> None:
    p = tmp_path / "cal.yml"
    calfile.update(p, (640, 480), camera=DEMO_CAMERA, laser=DEMO_LASER)
    calfile.update(p, (640, 480), camera=DEMO_CAMERA)
    assert calfile.load(p).laser is not None
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cal.yml"]


def test_nan_laser_origin_refused(tmp_path: Path, capfd: pytest.CaptureFixture) -> None:
    cal = tmp_path / "cal.yml"
    calfile.update(cal, (640, 480), camera=DEMO_CAMERA)
    img = tmp_path / "l.npy"
    np.save(img, np.zeros((480, 640, 3), np.uint8))
    rc = cli.main(["calibrate", "laser", str(img), "--calibration", str(cal), "--wall-distance", "500",
                   "--laser-origin", "nan,0,0"])
    err = capfd.readouterr().err
    assert rc == 2 and "--laser-origin" in err and err.count("\n") == 1


def test_concurrent_updates_keep_every_section(tmp_path: Path) -> None:
    """Two calibrations writing different sections of one file at once: neither loses the other's section."""
    import threading

    from plazer.calibrate.wall import WallModel

    p = tmp_path / "cal.yml"
    calfile.update(p, (640, 480), camera=DEMO_CAMERA)
    errors: list[BaseException] = []

    def writer(**section: object) -> None:
        try:
            for _ in range(15):
                calfile.update(p, (640, 480), **section)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=writer, kwargs={"laser": DEMO_LASER}),
               threading.Thread(target=writer, kwargs={"wall": WallModel(rpc=0.001, ro=0.01, h_m=0.1,
                                                                         centre_row=240.0)})]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    cal = calfile.load(p)
    assert cal.camera is not None and cal.laser is not None and cal.wall is not None
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cal.yml"]
