"""The class roster on hand-made message sequences with exact answers."""

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from server.class_view.roster import ClassRoster


def session(sid, user="Ada", jumps=0, rate=None, state="open"):
    return {"type": "session", "session_id": sid, "state": state, "user": user, "landing_count": jumps,
            "started_at": "2026-12-13T18:00:00Z", "figures": {"jump_count": jumps, "jumps_per_min_rolling": rate}}


def landing(sid, index):
    return {"type": "landing", "session_id": sid, "index": index, "t_s": 1.0 * index, "frame": 90 * index}


def test_online_follows_status_heartbeats_with_a_timeout():
    roster = ClassRoster(offline_after_s=3.0)
    roster.apply("b", {"type": "status", "fps": 90.0}, now_s=10.0)
    roster.apply("a", {"type": "contacts", "t_s": 0.0, "frame": 0, "feet": []}, now_s=10.0)
    tiles = roster.snapshot(now_s=12.0)
    assert [t["device_id"] for t in tiles] == ["a", "b"]
    assert tiles[0]["online"] is False  # no heartbeat yet: not known to be running
    assert tiles[1]["online"] is True and tiles[1]["status"] == {"fps": 90.0}
    assert tiles[1]["last_seen_s"] == 2.0
    assert roster.snapshot(now_s=13.0)[1]["online"] is True
    assert roster.snapshot(now_s=13.01)[1]["online"] is False
    roster.apply("b", {"type": "status", "fps": 89.0}, now_s=20.0)
    assert roster.online("b", 20.5)


def test_vanished_is_offline_at_once_until_the_next_message():
    roster = ClassRoster()
    roster.apply("a", {"type": "status"}, now_s=1.0)
    roster.vanished("a", now_s=1.1)
    roster.vanished("never-seen", now_s=1.1)
    assert roster.snapshot(1.2)[0]["online"] is False and len(roster) == 1
    roster.apply("a", {"type": "status"}, now_s=2.0)
    assert roster.online("a", 2.1)


def test_session_and_jump_count_live_between_session_messages():
    roster = ClassRoster()
    roster.apply("a", {"type": "status"}, 0.0)
    assert roster.snapshot(0.0)[0]["session"] is None
    roster.apply("a", session(3, jumps=5, rate=40.0), 1.0)
    roster.apply("a", landing(3, 6), 1.2)
    roster.apply("a", landing(3, 7), 1.6)
    roster.apply("a", landing(2, 99), 1.7)  # another session's landing does not count
    tile = roster.snapshot(1.8)[0]["session"]
    assert tile["user"] == "Ada" and tile["session_id"] == 3
    assert tile["jump_count"] == 7 and tile["jumps_per_minute"] == 40.0
    roster.apply("a", session(3, jumps=7, rate=41.0), 2.0)
    assert roster.snapshot(2.0)[0]["session"]["jump_count"] == 7
    roster.apply("a", session(3, jumps=7, state="stopped"), 3.0)
    assert roster.snapshot(3.0)[0]["session"] is None
    roster.apply("a", {"type": "session", "session_id": None, "state": "none", "figures": None}, 3.5)
    assert roster.snapshot(3.5)[0]["session"] is None


def test_a_heartbeat_naming_no_session_ends_the_shown_one():
    roster = ClassRoster()
    roster.apply("a", session(3, jumps=5), 1.0)
    roster.apply("a", {"type": "status", "session_id": 3}, 1.5)
    assert roster.snapshot(1.5)[0]["session"]["jump_count"] == 5
    roster.apply("a", {"type": "status"}, 1.6)  # a heartbeat that does not say keeps it
    assert roster.snapshot(1.6)[0]["session"] is not None
    roster.apply("a", {"type": "status", "session_id": None}, 2.0)  # restarted: the session was closed
    assert roster.snapshot(2.0)[0]["session"] is None


def test_raw_samples_bad_payloads_are_counted_not_raised():
    roster = ClassRoster()
    roster.apply_raw("a", "status", b"{not json", 0.0)
    roster.apply_raw("a", "status", json.dumps({"type": "session"}).encode(), 0.0)  # key and type disagree
    roster.apply_raw("a", "status", b"\xff\xfe", 0.0)
    roster.apply_raw("a", "status", json.dumps({"type": "status", "junk": "x" * 70_000}).encode(), 0.0)
    assert roster.snapshot(0.0)[0]["online"] is False
    feet = [{"id": 1, "side": "left", "x_mm": 1.0, "y_mm": 2.0, "z_mm": 30.0, "in_contact": True},
            {"id": 2, "side": "right", "x_mm": 5.0, "y_mm": 2.0, "z_mm": 0.0, "in_contact": False}]
    roster.apply_raw("a", "contacts", json.dumps({"type": "contacts", "t_s": 1.5, "frame": 9, "feet": feet}).encode(), 1.0)
    live = roster.snapshot(1.0)[0]["live"]
    assert live == {"frame": 9, "t_s": 1.5, "feet": feet, "feet_in_contact": 1}
    roster.apply_raw("a", "contacts", b"garbage", 2.0)
    assert roster.snapshot(2.0)[0]["live"] is None


def test_bad_timeout_is_refused():
    with pytest.raises(ValueError, match="offline_after_s"):
        ClassRoster(offline_after_s=0)
    with pytest.raises(ValueError, match="max_devices"):
        ClassRoster(max_devices=0)


def test_the_roster_is_bounded_a_newcomer_replaces_the_longest_offline():
    roster = ClassRoster(offline_after_s=1.0, max_devices=2)
    roster.apply("a", {"type": "status"}, 0.0)
    roster.apply("b", {"type": "status"}, 0.5)
    roster.apply("c", {"type": "status"}, 0.9)  # both online: ignored
    assert [t["device_id"] for t in roster.snapshot(0.9)] == ["a", "b"] and roster.ignored == 1
    roster.apply("c", {"type": "status"}, 1.2)  # a is offline now: c takes its place
    assert [t["device_id"] for t in roster.snapshot(1.2)] == ["b", "c"]


events = st.lists(
    st.tuples(
        st.sampled_from(["a", "b", "c"]),
        st.sampled_from(["status", "session", "landing", "contacts", "vanished", "garbage"]),
        st.floats(min_value=0.0, max_value=5.0),
        st.integers(min_value=0, max_value=50),
    ),
    max_size=60,
)


@given(events)
def test_any_sequence_gives_a_json_snapshot_and_online_means_a_recent_heartbeat(seq):
    roster = ClassRoster(offline_after_s=2.0)
    now = 0.0
    last_status: dict[str, float] = {}
    vanished: set[str] = set()
    for device, kind, dt, n in seq:
        now += dt
        if kind == "vanished":
            roster.vanished(device, now)
            vanished.add(device)
            continue
        if kind == "garbage":
            payload = b"\x00" * n
        elif kind == "session":
            payload = json.dumps(session(n % 3, jumps=n)).encode()
        elif kind == "landing":
            payload = json.dumps(landing(n % 3, n)).encode()
        else:
            payload = json.dumps({"type": kind, "n": n, "feet": []}).encode()
        roster.apply_raw(device, "status" if kind == "garbage" else kind, payload, now)
        if kind != "garbage":
            vanished.discard(device)  # only a valid message brings a vanished device back
        if kind == "status":
            last_status[device] = now
    for tile in roster.snapshot(now):
        json.dumps(tile, allow_nan=False)
        d = tile["device_id"]
        expected = d in last_status and d not in vanished and now - last_status[d] <= 2.0
        assert tile["online"] is expected
        if tile["session"] is not None:
            assert tile["session"]["jump_count"] >= 0
