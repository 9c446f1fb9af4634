"""The server end to end on a real uvicorn: WebSocket, sessions, durable landings, exports,
a failing source, bad frames, slow clients. The contact stream is synthetic (see conftest)."""

from __future__ import annotations

import asyncio
import base64
import csv
import io
import json
import os
import socket
import threading
import time

import httpx
import pytest
import websockets

from analytics.synthetic import Noise, StreamBuilder
from tests.server.conftest import (
    ContactStreamSource,
    StreamEstimator,
    make_settings,
    recv_json,
    recv_until,
    wait_for,
)


def jump_stream(n_jumps: int, seed: int = 0):
    stream = StreamBuilder(fps=90.0, seed=seed).stand(0.6).jumps(n_jumps).stand(0.5).build(Noise.none())
    return stream, list(stream.frames), {i: c for i, _, c in stream.frames}


def test_hello_first_then_contacts_and_status(serve):
    stream, frames, by_frame = jump_stream(3)
    server = serve(source=ContactStreamSource(frames, rate_hz=300), estimator=StreamEstimator(by_frame))

    async def client():
        async with websockets.connect(server.ws) as ws:
            hello = await recv_json(ws)
            assert hello["type"] == "hello" and hello["protocol"] == 1
            assert hello["device_id"] == "sim-1" and hello["session"] is None
            contacts = await recv_until(ws, lambda m: m["type"] == "contacts" and m["feet"])
            foot = contacts["feet"][0]
            assert set(foot) == {"id", "side", "x_mm", "y_mm", "z_mm", "in_contact"}
            status = await recv_until(ws, lambda m: m["type"] == "status")
            assert status["source"]["kind"] == "synthetic" and status["clients"] == 1

    asyncio.run(client())


def test_session_landings_streamed_equal_stored_and_exported(serve, tmp_path):
    stream, frames, by_frame = jump_stream(8)
    gate = threading.Event()
    estimator = StreamEstimator(by_frame)
    server = serve(source=ContactStreamSource(frames, rate_hz=400, gate=gate, live=False), estimator=estimator)
    streamed: list[dict] = []

    async def client():
        async with websockets.connect(server.ws) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "subscribe", "types": ["landing", "session"]}))
            async with httpx.AsyncClient(base_url=server.http) as http:
                r = await http.post("/api/sessions", json={"user": "Ada", "weight_kg": 70, "foot_size_mm": 250})
                assert r.status_code == 201, r.text
                session = r.json()
                assert session["state"] == "open" and session["foot_size_mm"] == 250.0
                opened = await recv_until(ws, lambda m: m["type"] == "session")
                assert opened["session_id"] == session["id"] and opened["state"] == "open"
                gate.set()
                await asyncio.to_thread(
                    wait_for, lambda: server.runtime.live.runner.state == "ended", 30, "source end"
                )
                # Every landing the stream carries arrives before the final session message.
                await asyncio.sleep(0.3)
                r = await http.post(f"/api/sessions/{session['id']}/stop")
                assert r.status_code == 200 and r.json()["state"] == "stopped"
                while True:
                    m = await recv_json(ws)
                    if m["type"] == "landing":
                        streamed.append(m)
                    elif m["type"] == "session" and m["state"] == "stopped":
                        final = m
                        break
                assert final["figures"]["jump_count"] == len(streamed)
                stored = (await http.get(f"/api/sessions/{session['id']}/landings.json")).json()
                text = (await http.get(f"/api/sessions/{session['id']}/landings.csv")).text
                summary = (await http.get(f"/api/sessions/{session['id']}/summary.json")).json()
                contacts = (await http.get(f"/api/sessions/{session['id']}/contacts.csv")).text
        return session, stored, text, summary, contacts

    session, stored, text, summary, contacts = asyncio.run(client())
    # The raw contact stream was recorded: every processed frame of the session, analyze --contacts layout.
    contact_rows = list(csv.DictReader(io.StringIO(contacts)))
    assert contacts.splitlines()[0] == "frame,foot,x_mm,y_mm,z_mm,in_contact,t_s,foot_id"
    recorded_frames = sorted({int(r["frame"]) for r in contact_rows})
    status = httpx.get(server.http + "/api/status").json()
    assert len(recorded_frames) == status["processed_frames"]  # frames flowed only once the session was open
    assert {r["foot"] for r in contact_rows if r["foot"]} <= {"left", "right", "unknown"}
    assert len(streamed) == len(stream.landings) == 8
    assert [m["index"] for m in streamed] == list(range(1, 9))
    assert stored["landings"] == streamed
    rows = list(csv.DictReader(io.StringIO(text)))
    assert text.splitlines()[0].startswith("frame,t_s,x_mm,y_mm,depth_mm,feet,")
    assert [int(r["frame"]) for r in rows] == [m["frame"] for m in streamed]
    assert [float(r["x_mm"]) for r in rows] == [round(m["x_mm"], 1) for m in streamed]
    assert [int(r["index"]) for r in rows] == [m["index"] for m in streamed]
    assert summary["figures"]["jump_count"] == 8 and summary["session"]["landing_count"] == 8
    # The contact size follows the session's foot size.
    assert 250.0 in estimator.contact_sizes
    # Truth landing frames are found within the analytics' stated delay.
    truth = [t.frame for t in stream.landings]
    assert all(abs(m["frame"] - f) <= 2 for m, f in zip(streamed, truth, strict=True))


def test_failing_source_is_retried_and_recovers(serve):
    stream, frames, by_frame = jump_stream(2)
    source = ContactStreamSource(frames, rate_hz=300, fail_first=2, fail_after=60)
    server = serve(source=source, estimator=StreamEstimator(by_frame))
    status = wait_for(lambda: (s := httpx.get(server.http + "/api/status").json())["source"]["state"] == "ended" and s,
                      20, "the source to end")
    assert source.opens == 4  # two failed opens, one that failed mid-stream, one that finished
    assert status["source"]["retries"] == 3 and status["source"]["error"] is None
    # Every frame is either processed or counted as dropped (a live source never waits).
    wait_for(lambda: (s := httpx.get(server.http + "/api/status").json())["processed_frames"] + s["dropped_frames"]
             == len(frames), 5, "the last frame")
    assert httpx.get(server.http + "/api/health").status_code == 200


def test_a_source_that_restarts_its_frame_count_keeps_the_session_going(serve):
    stream, frames, by_frame = jump_stream(4)
    gate = threading.Event()
    source = ContactStreamSource(frames, rate_hz=400, gate=gate, fail_after=150, restart_on_open=True, live=False)
    server = serve(source=source, estimator=StreamEstimator(by_frame))
    session = httpx.post(server.http + "/api/sessions", json={"user": "Ada"}).json()
    gate.set()
    status = wait_for(lambda: (s := httpx.get(server.http + "/api/status").json())["source"]["state"] == "ended" and s,
                      20, "the source to end")
    assert status["failed_frames"] == 0 and status["source"]["retries"] == 1
    stopped = httpx.post(f"{server.http}/api/sessions/{session['id']}/stop").json()
    landings = httpx.get(f"{server.http}/api/sessions/{session['id']}/landings.json").json()["landings"]
    times = [m["t_s"] for m in landings]
    assert [m["index"] for m in landings] == list(range(1, len(landings) + 1)) and len(landings) >= 4
    assert times == sorted(times) and stopped["duration_s"] > times[-1]  # one clock across the restart


def test_failing_source_state_is_reported_while_retrying(serve):
    source = ContactStreamSource([], fail_first=10_000)
    server = serve(source=source, estimator=StreamEstimator({}))
    status = wait_for(lambda: (s := httpx.get(server.http + "/api/status").json())["source"]["retries"] >= 2 and s,
                      10, "retries")
    assert status["source"]["state"] in ("retrying", "reconnecting", "starting")
    assert "not plugged in" in status["source"]["error"]


def test_bad_frame_is_reported_not_fatal(serve):
    stream, frames, by_frame = jump_stream(1)
    server = serve(source=ContactStreamSource(frames, rate_hz=500, bad_frame_at=30), estimator=StreamEstimator(by_frame))
    status = wait_for(lambda: (s := httpx.get(server.http + "/api/status").json())["source"]["state"] == "ended" and s,
                      20, "the source to end")
    assert status["source"]["bad_frames"] == 1
    assert "frame 30" in status["source"]["last_bad_frame"] and "shape" in status["source"]["last_bad_frame"]
    assert status["failed_frames"] == 0


def test_bad_client_messages_get_errors_and_the_connection_stays(serve):
    server = serve(source=ContactStreamSource([]), estimator=StreamEstimator({}))

    async def client():
        async with websockets.connect(server.ws) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "subscribe", "types": ["landing"]}))
            replies = {}
            for name, text in {
                "bad_json": "{not json",
                "unknown_type": '{"type": "launch"}',
                "bad_message": '{"type": "set_rate", "contacts_hz": -3}',
                "too_big": json.dumps({"type": "ping", "id": "x" * 10_000}),
            }.items():
                await ws.send(text)
                replies[name] = await recv_until(ws, lambda m: m["type"] == "error")
            await ws.send(b"\x00\x01")
            replies["binary_not_supported"] = await recv_until(ws, lambda m: m["type"] == "error")
            await ws.send('{"type": "ping", "id": 7}')
            pong = await recv_until(ws, lambda m: m["type"] == "pong")
        return replies, pong

    replies, pong = asyncio.run(client())
    assert {k: v["code"] for k, v in replies.items()} == {k: k for k in replies}
    assert "contacts_hz" in replies["bad_message"]["message"]
    assert pong == {"type": "pong", "id": 7}


class RawStuckClient:
    """A WebSocket client that completes the handshake on a socket with a tiny receive buffer,
    then never reads (no library buffering in between)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        self.sock.settimeout(5)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            f"GET /ws HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)  # byte by byte: nothing after the headers is read
        assert head.startswith(b"HTTP/1.1 101"), head

    def drain(self, limit_s: float = 10.0) -> bytes:
        """Everything the server sent, until it closed the connection."""
        data = bytearray()
        deadline = time.monotonic() + limit_s
        self.sock.settimeout(1)
        while time.monotonic() < deadline:
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                continue
            if not chunk:
                break
            data += chunk
        self.sock.close()
        return bytes(data)


def test_stuck_client_is_closed_and_a_fast_one_misses_nothing(serve, tmp_path):
    stream, frames, by_frame = jump_stream(20)
    gate = threading.Event()
    settings = make_settings(tmp_path, server={"client_queue": 16, "client_stall_s": 0.3})
    server = serve(settings, source=ContactStreamSource(frames, rate_hz=400, gate=gate, live=False),
                   estimator=StreamEstimator(by_frame), send_buffer=4096)

    async def clients():
        async with httpx.AsyncClient(base_url=server.http) as http:
            session = (await http.post("/api/sessions", json={"user": "Bo"})).json()
        stuck = RawStuckClient(server.port)  # never reads: its buffers fill, then its queue
        async with websockets.connect(server.ws) as fast:
            await recv_json(fast)
            gate.set()
            landings, contacts, closed_too_slow = [], 0, 0
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 30
            while loop.time() < deadline:
                m = await recv_json(fast)
                if m["type"] == "landing":
                    landings.append(m["index"])
                elif m["type"] == "contacts":
                    contacts += 1
                elif m["type"] == "status" and m["source"]["state"] == "ended":
                    closed_too_slow = m["clients_closed_too_slow"]
                    if len(landings) >= 20:
                        break
        # The stuck client now reads what was buffered for it: the server has closed it.
        data = await asyncio.to_thread(stuck.drain)
        code = 4008 if b"\x88\x0a\x0f\xa8too slow" in data else "no close frame"
        received = data.count(b'{"type":')
        return session, landings, contacts, closed_too_slow, code, received

    session, landings, contacts, closed_too_slow, code, received = asyncio.run(clients())
    assert landings == list(range(1, 21))
    processed = httpx.get(server.http + "/api/status").json()["processed_frames"]
    assert contacts > 0.5 * processed  # the fast client is not held back by the stuck one (queue of 16 here)
    assert closed_too_slow == 1, (code, received, processed)
    # 4008 when the close frame got through, else the socket was closed under it.
    assert code in (4008, "no close frame"), code
    assert received < len(frames)
    stored = httpx.get(f"{server.http}/api/sessions/{session['id']}/landings.json").json()["landings"]
    assert [m["index"] for m in stored] == landings


def test_set_rate_limits_contacts(serve):
    # 20 jumps: 6.8 s of frames at 200 Hz, well past the 2.5 s the client counts (6 jumps were
    # 2.6 s, and the stream could end inside the window, the read then timing out).
    stream, frames, by_frame = jump_stream(20)
    server = serve(source=ContactStreamSource(frames, rate_hz=200), estimator=StreamEstimator(by_frame))

    async def client():
        async with websockets.connect(server.ws) as ws:
            await recv_json(ws)
            await ws.send(json.dumps({"type": "set_rate", "contacts_hz": 10}))
            await ws.send(json.dumps({"type": "unsubscribe", "types": ["status", "session"]}))
            await recv_until(ws, lambda m: m["type"] == "contacts")
            loop = asyncio.get_running_loop()
            t0, n = loop.time(), 0
            others = set()
            while loop.time() - t0 < 2.5:
                m = await recv_json(ws)
                if loop.time() - t0 > 0.5:  # what was queued before set_rate/unsubscribe has gone by
                    n += m["type"] == "contacts"  # (a loaded machine may have queued up to 32 contacts)
                    others |= {m["type"]} - {"contacts", "landing"}
            assert not others, others
            return n

    n = asyncio.run(client())
    # About 10 Hz, not the source's 200 Hz (the exact rate is tested on the bus; here the
    # machine's load may bunch arrivals).
    assert 5 <= n <= 40, n


@pytest.mark.parametrize(
    ("body", "where"),
    [
        ({}, "body.user"),
        ({"user": ""}, "body.user"),
        ({"user": "Ada", "weight_kg": "70"}, "body.weight_kg"),
        ({"user": "Ada", "weight_kg": True}, "body.weight_kg"),
        ({"user": "Ada", "foot_size_mm": 9000}, "body.foot_size_mm"),
        ({"user": "Ada", "target_bpm": 120, "extra": 1}, "body.extra"),
    ],
)
def test_session_start_is_validated(serve, body, where):
    server = serve(source=ContactStreamSource([]), estimator=StreamEstimator({}))
    r = httpx.post(server.http + "/api/sessions", json=body)
    assert r.status_code == 422
    assert r.json()["error"] == "invalid_request" and r.json()["detail"][0]["where"] == where


def test_rest_errors_are_json(serve):
    server = serve(source=ContactStreamSource([]), estimator=StreamEstimator({}))
    assert httpx.get(server.http + "/api/sessions/99").json() == {"error": "not_found", "detail": "no session 99"}
    r1 = httpx.post(server.http + "/api/sessions", json={"user": "A"})
    r2 = httpx.post(server.http + "/api/sessions", json={"user": "B"})
    assert r1.status_code == 201 and r2.status_code == 409 and r2.json()["error"] == "conflict"
    assert httpx.get(server.http + "/api/nope").status_code == 404
    assert httpx.get(server.http + "/docs").status_code == 200
    assert "/api/sessions" in httpx.get(server.http + "/openapi.json").json()["paths"]


def test_hello_carries_the_open_session_with_live_figures(serve):
    stream, frames, by_frame = jump_stream(3)
    gate = threading.Event()
    server = serve(source=ContactStreamSource(frames, rate_hz=300, gate=gate, live=False),
                   estimator=StreamEstimator(by_frame))
    session = httpx.post(server.http + "/api/sessions", json={"user": "Cy", "target_bpm": 100}).json()
    gate.set()
    wait_for(lambda: httpx.get(server.http + "/api/status").json()["source"]["state"] == "ended", 20, "the end")

    async def hello():
        async with websockets.connect(server.ws) as ws:
            return await recv_json(ws)

    h = asyncio.run(hello())
    assert h["session"]["id"] == session["id"] and h["session"]["state"] == "open"
    assert h["session"]["figures"]["jump_count"] == 3 and h["session"]["target_bpm"] == 100.0
    # A page opened mid-session shows the last jump at once, not "-" until the next landing.
    landings = httpx.get(server.http + f"/api/sessions/{session['id']}/landings.json").json()["landings"]
    assert h["last_landing"]["session_id"] == session["id"] and h["last_landing"]["index"] == 3
    assert h["last_landing"] == landings[-1]


def test_the_stream_is_not_deflated_and_opencv_runs_in_the_calling_thread(serve):
    # Per-client compression cost the event loop a deflate of every message for every client,
    # and OpenCV's default pool spun between frames (bench/pi_budget.py): both are off.
    import cv2

    stream, frames, by_frame = jump_stream(1)
    server = serve(source=ContactStreamSource(frames, rate_hz=300), estimator=StreamEstimator(by_frame))

    async def client():
        # The client offers permessage-deflate (websockets does by default); the server declines.
        async with websockets.connect(server.ws) as ws:
            assert (await recv_json(ws))["type"] == "hello"
            assert ws.response.headers.get("Sec-WebSocket-Extensions") is None
            assert ws.protocol.extensions == []

    asyncio.run(client())
    assert cv2.getNumThreads() == server.runtime.settings.server.opencv_threads == 1


def test_a_reader_that_keeps_up_gets_ready_made_frames_in_order_without_the_asgi_send(serve, monkeypatch):
    # Each message is framed once and written straight to every client that keeps up
    # (server.http_server.FramedWebSocketProtocol); the ASGI send chain only for the rest.
    from starlette.websockets import WebSocket

    asgi_sends = []
    send_text = WebSocket.send_text

    async def counted(self, data):
        asgi_sends.append(json.loads(data)["type"])
        await send_text(self, data)

    monkeypatch.setattr(WebSocket, "send_text", counted)
    stream, frames, by_frame = jump_stream(3)
    gate = threading.Event()  # the stream starts once the client is there
    server = serve(source=ContactStreamSource(frames, rate_hz=200, gate=gate), estimator=StreamEstimator(by_frame))

    async def client():
        async with websockets.connect(server.ws) as ws:
            assert (await recv_json(ws))["type"] == "hello"
            gate.set()
            seen = []
            while len(seen) < 150:
                m = await recv_json(ws)
                if m["type"] == "contacts":
                    seen.append(m["frame"])
            return seen

    seen = asyncio.run(client())
    assert seen == sorted(set(seen)), "contacts out of order or repeated"
    assert len(asgi_sends) < 30, asgi_sends  # hello and a few caught in the queue at most


def test_a_message_frame_is_what_websockets_would_send():
    from websockets.frames import Frame, Opcode

    from server import messages

    for n in (10, 125, 126, 5000, 65535, 65536, 70000):
        m = messages.ErrorMessage(code="bad_json", message="x" * n)
        payload = m.text().encode()
        assert m.ws_frame() == Frame(Opcode.TEXT, payload).serialize(mask=False)
        assert m.model_copy(update={"message": "y"}).ws_frame() != m.ws_frame()
