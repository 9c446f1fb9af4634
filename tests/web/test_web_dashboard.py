"""The dashboard against a real `trampoline serve` with the simulated jumper, in headless Chromium.

Each test opens pages in fresh contexts; any console error or uncaught exception fails it
(the `pages` fixture). Screenshots of every page at tablet and phone size are kept in
artifacts/screenshots/.
"""

from __future__ import annotations

import csv
import io
import re
import urllib.error
from pathlib import Path

import pytest
from playwright.sync_api import expect
from web_browser import (
    EXPECTED_WHILE_SERVER_DOWN,
    Pages,
    Server,
    free_port,
    http_json,
    http_text,
    number_of,
    screenshot,
    serve_args,
    by_testid,
    wait_for,
)

pytestmark = pytest.mark.browser

CONNECT_MS = 30_000
# The simulated jumper starts standing and pauses between sets; on a loaded 2-core machine the
# server may render and estimate well below 90 fps (simulated time then runs slower than the
# clock), so waits for a landing are generous. They end as soon as the landing comes.
LANDING_MS = 120_000


def count_above(page, name: str, value: int, timeout_ms: int = LANDING_MS) -> int:
    page.wait_for_function(
        "([name, value]) => Number(document.querySelector(`[data-testid=\"${name}\"]`).textContent) > value",
        arg=[name, value],
        timeout=timeout_ms,
    )
    return number_of(page, name)


def test_live_page_connects_and_the_jump_counter_rises(estimating_server: Server, pages: Pages) -> None:
    server = estimating_server
    page = pages.open(server.url + "/")
    expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    before = number_of(page, "jump-count")
    after = count_above(page, "jump-count", before)
    assert after > before
    # The mat shows feet: the page received contacts with feet in them.
    page.wait_for_function("() => window.trampoline.stream.rates.contacts > 0", timeout=CONNECT_MS)
    screenshot(page, "live-tablet")
    phone = pages.open(server.url + "/", viewport="phone")
    expect(by_testid(phone, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    screenshot(phone, "live-phone")


def _half_last_digit(text: str) -> float:
    """Half a unit of the last digit written: the rounding a CSV value may carry."""
    decimals = len(text.split(".", 1)[1]) if "." in text else 0
    return 0.5 * 10.0**-decimals + 1e-9


def _landing_rows_equal(csv_rows: list[dict[str, str]], json_rows: list[dict]) -> None:
    """Row by row, as written. The CSV's t_s is the landing frame's time, as in `trampoline
    analyze`'s landings.csv; the JSON keeps it as `frame_t_s` beside the sub-frame peak `t_s`."""
    assert len(csv_rows) == len(json_rows)
    for got, want in zip(csv_rows, json_rows, strict=True):
        want = {**want, "t_s": want.get("frame_t_s", want["t_s"])}
        for column in ("frame", "t_s", "x_mm", "y_mm", "depth_mm", "feet"):
            text = got[column]
            assert abs(float(text) - float(want[column])) <= _half_last_digit(text), (column, got, want)


def test_session_started_and_stopped_from_the_page_then_exported(estimating_server: Server, pages: Pages) -> None:
    server = estimating_server
    page = pages.open(server.url + "/")
    expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    expect(by_testid(page, "session-stop")).to_be_disabled()

    page.fill("#user", "Ada Browser")
    page.fill("#weight", "61.5")
    page.fill("#target-bpm", "110")
    by_testid(page, "session-start").click()
    expect(by_testid(page, "session-stop")).to_be_enabled(timeout=10_000)
    expect(by_testid(page, "session-start")).to_be_disabled()

    sessions = http_json(server.url + "/api/sessions")
    sessions = sessions["sessions"] if isinstance(sessions, dict) else sessions
    mine = [s for s in sessions if s["user"] == "Ada Browser"]
    assert len(mine) == 1 and mine[0]["state"] == "open", mine
    session_id = mine[0]["id"]
    assert mine[0]["weight_kg"] == 61.5 and mine[0]["target_bpm"] == 110

    # The counter restarts at the session and counts its landings (four or more: the history
    # page then has a rhythm to show).
    counted = count_above(page, "jump-count", 3)
    # A page opened mid-session starts from the session's count (hello carries the open session).
    late = pages.open(server.url + "/")
    expect(by_testid(late, "count-label")).to_contain_text("Ada Browser", timeout=CONNECT_MS)
    # The label and the count are set together from hello: no landing counted by the late page yet.
    assert number_of(late, "jump-count") >= counted - 1  # one landing may be in flight
    # ... and shows the session's last jump and its depth at once (hello.last_landing), not "-".
    # Read at once: they are set with the label, and a later landing would set them anyway.
    assert re.fullmatch(r"\d+", late.locator("#last-height").text_content()), late.locator("#last-height").text_content()
    assert re.fullmatch(r"\d+ mm", late.locator("#peak-depth").text_content())
    by_testid(page, "session-stop").click()
    expect(by_testid(page, "session-start")).to_be_enabled(timeout=10_000)
    expect(by_testid(page, "session-stop")).to_be_disabled()
    stopped = http_json(f"{server.url}/api/sessions/{session_id}")
    assert stopped["state"] == "stopped"
    landings = http_json(f"{server.url}/api/sessions/{session_id}/landings.json")
    landings = landings["landings"] if isinstance(landings, dict) else landings
    assert len(landings) >= counted >= 4

    history = pages.open(f"{server.url}/history.html?id={session_id}")
    expect(by_testid(history, "summary-title")).to_contain_text(f"Session {session_id}", timeout=10_000)
    expect(by_testid(history, "figures")).to_contain_text("jumps")
    with history.expect_download(timeout=10_000) as info:
        by_testid(history, "export-csv").click()
    download = info.value
    assert download.suggested_filename == f"session-{session_id}-landings.csv"
    text = Path(download.path()).read_text()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert list(rows[0])[:6] == ["frame", "t_s", "x_mm", "y_mm", "depth_mm", "feet"]
    _landing_rows_equal(rows, landings)
    assert text == http_text(f"{server.url}/api/sessions/{session_id}/landings.csv")

    with history.expect_download(timeout=10_000) as info:
        by_testid(history, "export-json").click()
    assert info.value.suggested_filename == f"session-{session_id}-landings.json"

    history.wait_for_function("() => document.querySelectorAll('#chart-height .uplot').length === 1")
    screenshot(history, "history-tablet")
    phone = pages.open(f"{server.url}/history.html?id={session_id}", viewport="phone")
    expect(by_testid(phone, "summary-title")).to_contain_text(f"Session {session_id}", timeout=10_000)
    screenshot(phone, "history-phone")
    # The live page after the stop, for the README.
    screenshot(page, "live-after-session-tablet")


def _close_open_session(server: Server) -> None:
    """A session left open by a failed test would make the next start a 409: stop it."""
    try:
        current = http_json(server.url + "/api/sessions/current")
    except urllib.error.HTTPError as exc:
        assert exc.code == 404, exc
        return
    http_json(f"{server.url}/api/sessions/{current['id']}/stop", method="POST")


def _start_from_page(page, server: Server, user: str, foot: str) -> tuple[dict, dict]:
    """Fill the form, press Start; the JSON the page POSTed and the session as GET returns it."""
    page.fill("#user", user)
    by_testid(page, "session-foot").fill(foot)
    with page.expect_request(lambda r: r.method == "POST" and r.url.endswith("/api/sessions")) as request:
        by_testid(page, "session-start").click()
    expect(by_testid(page, "session-stop")).to_be_enabled(timeout=10_000)
    return request.value.post_data_json, http_json(server.url + "/api/sessions/current")


def test_session_foot_length_is_sent_and_stored(server: Server, pages: Pages) -> None:
    _close_open_session(server)
    default_mm = http_json(server.url + "/api/config")["settings"]["session"]["default_foot_size_mm"]
    page = pages.open(server.url + "/")
    expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    foot = page.get_by_label("Foot length (mm)")
    expect(foot).to_have_attribute("data-testid", "session-foot")
    for name, value in (("type", "number"), ("min", "100"), ("max", "400"), ("step", "1")):
        expect(foot).to_have_attribute(name, value)
    # The placeholder names the foot length the server uses when the field is left empty.
    expect(foot).to_have_attribute("placeholder", f"default {default_mm:g}", timeout=10_000)

    sent, current = _start_from_page(page, server, "Bea Foot", "271")
    assert sent["foot_size_mm"] == 271
    stored = http_json(f"{server.url}/api/sessions/{current['id']}")
    assert stored["user"] == "Bea Foot" and stored["foot_size_mm"] == 271 and stored["state"] == "open", stored
    expect(by_testid(page, "session-info")).to_contain_text("foot 271 mm")
    expect(foot).to_be_disabled()  # no editing the foot of a running session
    screenshot(page, "live-session-foot-tablet")
    phone = pages.open(server.url + "/", viewport="phone")
    expect(by_testid(phone, "session-info")).to_contain_text("foot 271 mm", timeout=CONNECT_MS)  # from hello
    screenshot(phone, "live-session-foot-phone")
    by_testid(page, "session-stop").click()
    expect(by_testid(page, "session-start")).to_be_enabled(timeout=10_000)
    assert http_json(f"{server.url}/api/sessions/{stored['id']}")["state"] == "stopped"
    history = pages.open(f"{server.url}/history.html?id={stored['id']}")
    expect(history.locator("#summary-info")).to_contain_text("foot 271 mm", timeout=10_000)

    # Left empty, the field is not sent and the server's default is stored.
    sent, current = _start_from_page(page, server, "Bea Default", "")
    assert "foot_size_mm" not in sent, sent
    stored = http_json(f"{server.url}/api/sessions/{current['id']}")
    assert stored["user"] == "Bea Default" and stored["foot_size_mm"] == default_mm, stored
    expect(by_testid(page, "session-info")).to_contain_text(f"foot {default_mm:g} mm")
    by_testid(page, "session-stop").click()
    expect(by_testid(page, "session-start")).to_be_enabled(timeout=10_000)


def test_out_of_range_foot_length_shows_a_message_and_starts_no_session(server: Server, pages: Pages) -> None:
    _close_open_session(server)
    pages.allowed = ("status of 422",)  # the browser logs the refused POST of the second half
    before = http_json(server.url + "/api/sessions?limit=1000")["sessions"]
    page = pages.open(server.url + "/")
    expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    posts: list = []
    page.on("request", lambda r: posts.append(r) if r.method == "POST" else None)
    message = page.locator("#session-message")
    foot = by_testid(page, "session-foot")

    # The page's own check, as for the weight and the target BPM: the browser refuses the submit.
    page.fill("#user", "Cy Range")
    for value, bound, flag in (("50", "100", "rangeUnderflow"), ("401", "400", "rangeOverflow")):
        foot.fill(value)
        by_testid(page, "session-start").click()
        expect(message).to_contain_text("Foot length (mm):")
        expect(message).to_contain_text(bound)
        expect(message).to_have_class(re.compile(r"\berror\b"))
        assert foot.evaluate(f"(el) => el.validity.{flag}")
    page.wait_for_timeout(300)
    assert posts == []
    screenshot(page, "live-foot-out-of-range-tablet")

    # The server's own check, for a browser that skips the form's: its 422 message is shown.
    foot.fill("50")
    page.evaluate("() => { document.getElementById('session-form').noValidate = true; }")
    with page.expect_response(lambda r: r.request.method == "POST" and r.url.endswith("/api/sessions")) as answer:
        by_testid(page, "session-start").click()
    assert answer.value.status == 422
    expect(message).to_contain_text("foot_size_mm")
    expect(message).to_contain_text("100")
    expect(by_testid(page, "session-start")).to_be_enabled()
    expect(by_testid(page, "session-stop")).to_be_disabled()
    expect(by_testid(page, "session-info")).to_contain_text("No session open")

    assert http_json(server.url + "/api/sessions?limit=1000")["sessions"] == before
    with pytest.raises(urllib.error.HTTPError) as refused:
        http_json(server.url + "/api/sessions/current")
    assert refused.value.code == 404

    # Nothing is stuck: a valid length starts the session.
    sent, current = _start_from_page(page, server, "Cy Range", "255")
    assert sent["foot_size_mm"] == 255 and current["foot_size_mm"] == 255
    by_testid(page, "session-stop").click()
    expect(by_testid(page, "session-start")).to_be_enabled(timeout=10_000)


def test_game_scores_a_landing(estimating_server: Server, pages: Pages) -> None:
    server = estimating_server
    phone = pages.open(server.url + "/game/", viewport="phone")
    page = pages.open(server.url + "/game/")
    for p in (page, phone):
        expect(by_testid(p, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
        by_testid(p, "game-start").click()
    count_above(page, "game-landings", 0)
    # One evaluate: the simulated jumper keeps landing, and a landing between separate reads
    # could score more than the score read before it.
    score, first, landings = page.evaluate("""() => {
        const text = id => document.querySelector(`[data-testid="${id}"]`).innerText.trim();
        return [Number(text("game-score")), document.querySelector('[data-testid="game-log"] li').innerText,
                Number(text("game-landings"))];
    }""")
    number, entry = first.split(" ", 1)
    assert 1 <= int(number) <= landings, number  # the newest landing first
    assert entry.startswith("+") and "mm off" in entry, entry
    points = int(entry[1:].split(":")[0])
    assert 0 <= points <= 120 and score >= points
    assert by_testid(page, "game-verdict").inner_text().split()[0] in ("Perfect!", "Great", "Good", "Close", "Miss")
    screenshot(page, "game-tablet")
    screenshot(phone, "game-phone")


def test_game_points_rule(server: Server, pages: Pages) -> None:
    """The scoring rule itself, from the page's own module: 50 for accuracy + 50 for timing."""
    page = pages.open(server.url + "/game/")
    points = page.evaluate(
        """async () => {
          const { landingPoints } = await import('/game/game.js');
          return [landingPoints(0, 0, 0.6), landingPoints(110, 0.075, 0.6), landingPoints(300, -0.2, 0.6)];
        }"""
    )
    assert points == [{"accuracy": 50, "timing": 50}, {"accuracy": 25, "timing": 25}, {"accuracy": 0, "timing": 0}]


def test_reconnect_backoff_doubles_and_is_capped(server: Server, pages: Pages) -> None:
    page = pages.open(server.url + "/")
    delays = page.evaluate(
        """async () => {
          const { backoffDelayMs } = await import('/js/stream.js');
          return [0, 1, 2, 3, 4, 5, 10].map((a) => backoffDelayMs(a, 500, 8000, () => 1))
            .concat([backoffDelayMs(3, 500, 8000, () => 0)]);
        }"""
    )
    assert delays == [500, 1000, 2000, 4000, 8000, 8000, 8000, 2000]


@pytest.mark.slow
def test_pages_reconnect_when_the_server_restarts(pages: Pages, tmp_path: Path) -> None:
    pages.allowed = EXPECTED_WHILE_SERVER_DOWN
    port = free_port()
    args = serve_args(port, tmp_path / "data")
    first = Server(args, port, tmp_path / "serve-1.log").start()
    try:
        page = pages.open(first.url + "/")
        expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
    finally:
        first.stop()
    expect(by_testid(page, "connection-state")).to_have_text("reconnecting", timeout=15_000)
    second = Server(args, port, tmp_path / "serve-2.log").start()
    try:
        expect(by_testid(page, "connection-state")).to_have_text("connected", timeout=CONNECT_MS)
        # Data flows again: the new server's status and contacts reach the page.
        page.wait_for_function("() => (window.trampoline.stream.rates.status || 0) > 0", timeout=CONNECT_MS)
    finally:
        second.stop()


def test_every_page_loads_without_errors(server: Server, pages: Pages) -> None:
    """History with its list, and the class page served by a single trampoline (which says where the class view is)."""
    for viewport in ("tablet", "phone"):
        page = pages.open(server.url + "/history.html", viewport=viewport)
        wait_for(lambda: page.locator("#session-rows tr").count() > 0 or page.locator("#no-sessions").is_visible(), 10, "the session list")
    # A single trampoline has no /api/class: the browser logs that 404, the page says what to start
    # (and probes the class view's default port, refused when none runs).
    pages.allowed = ("status of 404", "ERR_CONNECTION_REFUSED")
    page = pages.open(server.url + "/class.html")
    where = by_testid(page, "class-where")
    expect(where).to_contain_text("`trampoline class`", timeout=10_000)
    expect(where).to_contain_text(":8001/")
