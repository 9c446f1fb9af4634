import pytest

from analytics import AnalyticsSettings


def test_defaults_are_valid_and_round_trip():
    s = AnalyticsSettings()
    assert AnalyticsSettings.from_mapping(s.to_dict()) == s
    assert s.max_delay_frames <= 5


def test_from_mapping_takes_toml_numbers():
    s = AnalyticsSettings.from_mapping({"max_delay_frames": 3.0, "min_flight_s": 1})
    assert s.max_delay_frames == 3 and isinstance(s.max_delay_frames, int) and s.min_flight_s == 1


@pytest.mark.parametrize(
    "values,match",
    [
        ({"nope": 1}, "unknown setting.*nope"),
        ({"max_delay_frames": 6}, "max_delay_frames"),
        ({"max_delay_frames": 2.5}, "max_delay_frames"),
        ({"min_flight_s": -1}, "min_flight_s"),
        ({"min_flight_s": 2.0}, "max_flight_s"),
        ({"facing": "north"}, "facing"),
        ({"turn_mm": "3"}, "turn_mm"),
        ({"turn_mm": True}, "turn_mm"),
        ({"muscle_efficiency": 0}, "muscle_efficiency"),
        ({"confirm_frames": 5, "max_delay_frames": 4}, "confirm_frames"),
    ],
)
def test_bad_values_are_named(values, match):
    with pytest.raises(ValueError, match=match):
        AnalyticsSettings.from_mapping(values)
