"""Round trips and strictness of the file formats (capture sets, board sets, calibration files, estimates)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.camera import CameraModel
from estimator.contact import Contact, Ellipse
from estimator.correction import Correction
from formats.board_set import open_board_set, write_board_meta
from formats.camera_file import camera_from_dict, camera_to_dict, load_camera, save_camera
from formats.capture_set import open_capture_set, write_capture_set
from formats.correction_file import correction_from_dict, correction_to_dict, load_correction, save_correction
from formats.errors import InputError
from formats.estimates_csv import EstimatesWriter, read_estimates_csv
from formats.image_file import check_png_structure, read_png, write_png


def test_camera_round_trip_is_exact(tmp_path):
    cam = CameraModel(124.1, 124.3, 322.6, 241.3, 0.021, -0.0062, 0.0011, -0.0001)
    save_camera(tmp_path / "c.json", cam)
    data = json.loads((tmp_path / "c.json").read_text())
    assert data["format"] == "trampoline.camera" and data["version"] == 1
    assert list(data)[:2] == ["format", "version"]
    assert load_camera(tmp_path / "c.json") == cam


@pytest.mark.parametrize("method", ["paper", "default"])
def test_correction_round_trip_is_exact(tmp_path, method):
    corr = Correction.nominal(method, 255.0, 100.0)
    save_correction(tmp_path / "k.json", corr)
    assert json.loads((tmp_path / "k.json").read_text())["format"] == "trampoline.correction"
    back = load_correction(tmp_path / "k.json")
    assert back.method == method and dict(back.coefficients) == dict(corr.coefficients)


def test_the_repositorys_calibration_files_keep_loading():
    # Files written before the formats moved here (config/sim/*.json until 2026-12-18, kept in
    # tests/trampoline/old_files/) read as they did; so do today's config/sim files.
    from pathlib import Path

    old = Path(__file__).resolve().parent / "old_files"
    sim = Path(__file__).resolve().parents[2] / "config" / "sim"
    camera = load_camera(old / "camera.json")
    assert camera.image_size == (640, 480) and camera.max_angle_deg == 110.0
    for folder in (old, sim):
        raw = json.loads((folder / "camera.json").read_text())
        assert camera_to_dict(load_camera(folder / "camera.json")) == {k: v for k, v in raw.items() if k != "calibration"}
        correction = load_correction(folder / "correction.json")
        assert correction_to_dict(correction) == json.loads((folder / "correction.json").read_text())
    # The shipped camera is valid as far as its calibration found (the image circle's edge), not a claimed 110.
    raw = json.loads((sim / "camera.json").read_text())
    assert load_camera(sim / "camera.json").max_angle_deg == raw["calibration"]["max_angle_deg"] < 110.0


CAM = CameraModel(124.1, 124.3, 322.6, 241.3, 0.021, -0.0062, 0.0011, -0.0001)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"version": 2}, "version 2 is not supported"),
        ({"fx": None}, "fx: Input should be a valid number"),
        ("fx", "fx: Field required"),
        ({"k2": math.nan}, "k2: Input should be a finite number"),
        ({"k2": True}, "k2: Input should be a valid number"),
        ({"image_size": [640]}, "image_size"),
        ({"image_size": [640.0, 480]}, "image_size.0"),
        ({"fx": 1e300}, "fx: Input should be less than or equal to 100000"),
        ({"cx": 9000.0}, "principal point"),
        ({"model": "pinhole"}, "model"),
        ({"max_angle_deg": 200.0}, "max_angle_deg"),
    ],
)
def test_bad_camera_fields_are_named(change, needle):
    d = camera_to_dict(CAM)
    d = {k: v for k, v in d.items() if k != change} if isinstance(change, str) else {**d, **change}
    with pytest.raises(InputError, match=f"^cam.json: .*{needle}"):
        camera_from_dict(d, "cam.json")


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"version": 7}, "version 7 is not supported"),
        ({"method": "magic"}, "method"),
        ({"mat_distance_mm": -3}, "mat_distance_mm: Input should be greater than 0"),
        ({"contact_size_mm": 1e9}, "contact_size_mm"),
        ({"coefficients": {"wz": 1.0}}, "coefficients missing"),
        ("coefficients", "coefficients: Field required"),
    ],
)
def test_bad_correction_fields_are_named(change, needle):
    d = correction_to_dict(Correction.nominal("paper", 250.0, 100.0))
    d = {k: v for k, v in d.items() if k != change} if isinstance(change, str) else {**d, **change}
    with pytest.raises(InputError, match=f"^k.json: .*{needle}"):
        correction_from_dict(d, "k.json")


def test_correction_keeps_its_contact_size_and_ignores_unknown_stats():
    d = correction_to_dict(Correction.nominal("default", 250.0, 100.0).with_contact_size(270.0))
    d["fit_stats"] = {"frames": 3, "tool": "other"}
    back = correction_from_dict(d)
    assert back.contact_size_mm == 270.0 and dict(back.fit_stats) == {"frames": 3.0}


def test_camera_file_is_not_a_correction_file(tmp_path):
    save_camera(tmp_path / "c.json", CameraModel.equidistant())
    with pytest.raises(InputError, match="is a 'trampoline.camera' file, expected 'trampoline.correction'"):
        load_correction(tmp_path / "c.json")


def test_correction_with_other_version_or_bad_coefficient(tmp_path):
    save_correction(tmp_path / "k.json", Correction.nominal("paper", 255.0, 100.0))
    data = json.loads((tmp_path / "k.json").read_text())
    (tmp_path / "k.json").write_text(json.dumps({**data, "version": 3}))
    with pytest.raises(InputError, match="k.json: trampoline.correction version 3 is not supported"):
        load_correction(tmp_path / "k.json")
    data["coefficients"]["wz"] = "one"
    (tmp_path / "k.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="k.json: coefficients.wz: Input should be a valid number"):
        load_correction(tmp_path / "k.json")
    (tmp_path / "k.json").write_text(json.dumps(data).replace('"one"', "Infinity"))
    with pytest.raises(InputError, match="Infinity"):
        load_correction(tmp_path / "k.json")


def test_saving_non_finite_is_refused(tmp_path):
    cam = CameraModel.equidistant()
    with pytest.raises(ValueError, match="non-finite"):
        from formats.json_file import write_json_atomic

        write_json_atomic(tmp_path / "x.json", {"a": [1.0, math.nan]})
    assert not (tmp_path / "x.json").exists()
    save_camera(tmp_path / "ok.json", cam)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.lists(st.tuples(st.floats(-400, 400), st.floats(-400, 400), st.floats(0, 150)), max_size=2),
                min_size=1, max_size=6))
def test_capture_set_truth_round_trip(tmp_path_factory, truths):
    root = tmp_path_factory.mktemp("cs")
    frame = np.zeros((480, 640, 3), np.uint8)
    write_capture_set(root, ((i, frame, t) for i, t in enumerate(truths)), scene={"mat_distance_mm": 255},
                      compression=0)
    cs = open_capture_set(root)
    assert cs.frame_ids == tuple(range(len(truths)))
    assert cs.scene.mat_distance_mm == 255.0 and cs.scene.contact_size_mm is None
    expected = [(i, p) for i, t in enumerate(truths) for p in (t or [None])]
    assert len(cs.truth_frames) == len(expected)
    for (i, p), f, xyz in zip(expected, cs.truth_frames, cs.truth_xyz):
        assert f == i
        if p is None:
            assert np.isnan(xyz).all()
        else:
            np.testing.assert_allclose(xyz, p, atol=5e-4)
    ids, single = cs.single_contact_frames()
    assert ids == tuple(i for i, t in enumerate(truths) if len(t) == 1)
    assert single.shape == (len(ids), 3)


def test_frames_are_read_lazily_and_checked(tmp_path, red_frame):
    root = tmp_path / "s"
    write_capture_set(root, [(5, red_frame(1), [(0, 0, 0)]), (9, red_frame(2), [])], compression=1)
    cs = open_capture_set(root)
    seq = cs.frames()
    assert len(seq) == 2 and np.array_equal(seq[0], red_frame(1)) and np.array_equal(list(seq)[1], red_frame(2))
    assert len(seq[1:]) == 1
    write_png(root / "frames" / "000009.png", red_frame(2)[:, :, 0])
    with pytest.raises(InputError, match="000009.png: grey image"):
        seq[1]
    write_png(root / "frames" / "000009.png", red_frame(2)[:240])
    with pytest.raises(InputError, match="image is 640x240, expected 640x480"):
        cs.read_frame(9)
    with pytest.raises(InputError, match="no such frame"):
        cs.read_frame(7)


def test_png_structure_check_catches_damage(tmp_path, red_frame):
    write_png(tmp_path / "a.png", red_frame())
    data = (tmp_path / "a.png").read_bytes()
    check_png_structure(data, "a.png")
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    for bad, problem in [(data[:-20], "truncated"), (bytes(flipped), "CRC mismatch"), (b"GIF89a" + data, "signature")]:
        with pytest.raises(InputError, match=problem):
            check_png_structure(bad, "a.png")
    bgra = np.dstack([red_frame(), np.full((480, 640), 255, np.uint8)])
    write_png(tmp_path / "b.png", bgra)
    with pytest.raises(InputError, match="4 channels"):
        read_png(tmp_path / "b.png", colour=True)
    assert read_png(tmp_path / "b.png", colour=False).shape == (480, 640)


def test_board_set_reads_grey_and_colour(tmp_path, red_frame):
    write_png(tmp_path / "01.png", red_frame())
    write_png(tmp_path / "02.png", red_frame()[:, :, 1])
    write_board_meta(tmp_path, (9, 6), 25.0)
    bs = open_board_set(tmp_path)
    assert bs.inner_corners == (9, 6) and bs.square_mm == 25.0 and bs.image_size == (640, 480)
    assert [im.ndim for im in bs.images] == [2, 2]


def test_estimates_round_trip(tmp_path):
    e = Ellipse(320.0, 240.0, 60.0, 50.0, 10.0)
    path = tmp_path / "e.csv"
    with path.open("w", newline="") as h:
        w = EstimatesWriter(h)
        w.write_frame(0, [Contact(1.0, 2.0, 3.0, 100.0, 0.9, e), Contact(-5.0, 6.0, 0.0, 50.0, 0.5, e)])
        w.write_frame(1, [])
    text = path.read_text().splitlines()
    assert text[0].startswith("frame,x_mm,y_mm,z_mm,")
    assert text[3].startswith("1,,,,")
    frames, xyz = read_estimates_csv(path)
    assert frames.tolist() == [0, 0, 1]
    np.testing.assert_allclose(xyz[:2], [[1, 2, 3], [-5, 6, 0]])
    assert np.isnan(xyz[2]).all()
