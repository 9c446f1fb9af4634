"""config/trampoline.toml is the one documented home of every tunable: its [estimator] and
[analytics] values are the code's dataclass defaults, every field is there, and bad values or
unknown keys are refused with a message naming them (server and `trampoline analyze` alike)."""

from __future__ import annotations

import tomllib
from dataclasses import MISSING, fields
from pathlib import Path

import pytest

from analytics.settings import AnalyticsSettings
from estimator.pipeline import EstimatorSettings
from estimator.shadow import ShadowParams
from server.settings import DEFAULT_CONFIG_FILE, SettingsError, load_settings, settings_from_mapping
from trampoline.cli import main
from trampoline.config_file import load_estimator_settings

REPO = Path(__file__).resolve().parents[2]
# Keys of [estimator] that are not per-frame tunables: which method and calibration files.
ESTIMATOR_FILE_KEYS = {"method", "camera_file", "correction_file"}


def _file() -> dict:
    return tomllib.loads(DEFAULT_CONFIG_FILE.read_text(encoding="utf-8"))


def _defaults(cls) -> dict:
    out = {}
    for f in fields(cls):
        out[f.name] = f.default if f.default is not MISSING else f.default_factory()
    return out


def _assert_same(section: str, written: dict, defaults: dict) -> None:
    missing = sorted(set(defaults) - set(written))
    extra = sorted(set(written) - set(defaults))
    assert not missing, f"[{section}] lacks {missing}"
    assert not extra, f"[{section}] has keys the code does not know: {extra}"
    for key, default in defaults.items():
        value = written[key]
        # Same type too: an int field written as 4.0, or a float as 4, would read differently.
        assert type(value) is type(default) and value == default, (
            f"[{section}] {key} = {value!r}, the code's default is {default!r}")


def test_default_file_is_the_repositorys():
    assert DEFAULT_CONFIG_FILE == REPO / "config" / "trampoline.toml"


def test_analytics_section_is_every_default():
    _assert_same("analytics", _file()["analytics"], _defaults(AnalyticsSettings))


def test_estimator_section_is_every_default():
    section = dict(_file()["estimator"])
    shadow = section.pop("shadow")
    for key in ESTIMATOR_FILE_KEYS:
        section.pop(key)
    pipeline = _defaults(EstimatorSettings)
    assert pipeline.pop("shadow") == ShadowParams()
    _assert_same("estimator", section, pipeline)
    _assert_same("estimator.shadow", shadow, _defaults(ShadowParams))


def test_server_models_default_to_the_code():
    # The server's typed models repeat the names; their defaults must be the code's as well.
    from server.settings import EstimatorSettings as ServerEstimator

    assert ServerEstimator().to_estimator() == EstimatorSettings()
    loaded = load_settings()
    assert loaded.estimator.to_estimator() == EstimatorSettings()
    assert loaded.analytics.to_analytics() == AnalyticsSettings()


def test_server_builds_its_estimator_with_the_configured_tunables(tmp_path):
    from server.estimation import build_estimator

    settings = settings_from_mapping(
        {
            "server": {"data_dir": str(tmp_path / "data")},
            "estimator": {
                "camera_file": str(REPO / "config" / "sim" / "camera.json"),
                "correction_file": str(REPO / "config" / "sim" / "correction.json"),
                "mat_refresh_frames": 12,
                "shadow": {"contact_ratio": 0.5, "max_contacts": 2},
            },
        },
        base_dir=tmp_path,
    )
    build = build_estimator(settings)
    assert build.error is None, build.error
    used = build.estimator.settings
    assert used.mat_refresh_frames == 12
    assert used.shadow.contact_ratio == 0.5 and used.shadow.max_contacts == 2
    assert used.shadow.min_area_px == ShadowParams().min_area_px
    # A user's foot size keeps the tunables (the live loop resizes per session).
    assert build.estimator.with_contact_size(240.0).settings == used


@pytest.mark.parametrize(
    ("estimator", "needles"),
    [
        ({"shadow": {"contact_ratio": 2}}, ["estimator.shadow.contact_ratio", "less than 1"]),
        ({"shadow": {"contact_ratio": 0.5, "max_core_ratio": 0.6}}, ["estimator.shadow", "max_core_ratio <= contact_ratio"]),
        ({"shadow": {"contrast": 1.0}}, ["estimator.shadow.contrast", "Extra inputs"]),
        ({"refresh": 10}, ["estimator.refresh", "Extra inputs"]),
        ({"mat_refresh_frames": 1.5}, ["estimator.mat_refresh_frames", "integer"]),
        ({"paper_undistort": "mesh"}, ["estimator.paper_undistort", "'points' or 'image'"]),
        ({"shadow": {"downscale": 0}}, ["estimator.shadow.downscale"]),
    ],
)
def test_bad_estimator_values_are_refused_by_name(estimator, needles):
    with pytest.raises(SettingsError) as info:
        settings_from_mapping({"estimator": estimator}, base_dir=REPO)
    for needle in needles:
        assert needle in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("analytics", "needle"),
    [({"position_alpha": 2.0}, "analytics.position_alpha"), ({"gate": 80.0}, "unknown setting(s) gate")],
)
def test_bad_analytics_values_are_refused_by_name(analytics, needle):
    with pytest.raises(SettingsError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        settings_from_mapping({"analytics": analytics}, base_dir=REPO)


def test_analyze_reads_the_estimator_section(tmp_path):
    config = tmp_path / "t.toml"
    config.write_text('[estimator]\nmethod = "paper"\npaper_gain = 3.0\n[estimator.shadow]\nmin_area_px = 60.0\n')
    got = load_estimator_settings(config)
    assert got.paper_gain == 3.0 and got.shadow.min_area_px == 60.0
    assert got.shadow.contact_ratio == ShadowParams().contact_ratio
    assert load_estimator_settings(None) == EstimatorSettings()
    assert load_estimator_settings(DEFAULT_CONFIG_FILE) == EstimatorSettings()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[estimator.shadow]\ncontact_ratio = 2\n", "estimator.shadow.contact_ratio"),
        ("[estimator]\nframes = 3\n", "estimator.frames"),
        ("estimator = 3\n", "[estimator] is not a table"),
    ],
)
def test_analyze_refuses_a_bad_estimator_section(tmp_path, capsys, text, needle):
    config = tmp_path / "bad.toml"
    config.write_text(text)
    code = main(["analyze", str(tmp_path / "v.avi"), "--camera", str(tmp_path / "c.json"),
                 "--correction", str(tmp_path / "k.json"), "-o", str(tmp_path / "l.csv"),
                 "--config", str(config)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert needle in err and "bad.toml" in err, err
