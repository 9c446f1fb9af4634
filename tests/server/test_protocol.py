"""The protocol models and their JSON Schema: the committed file is what the models say, and
every message a real server sends over /ws validates against the schema it serves."""

from __future__ import annotations

import asyncio
import json
import subprocess
from pathlib import Path

import httpx
import jsonschema
import pytest
import websockets

from analytics.synthetic import Noise, StreamBuilder
from server import messages
from server.bus import MessageBus
from server.estimation import build_estimator
from tests.server.conftest import ContactStreamSource, StreamEstimator, make_settings, recv_json, recv_until
from tests.server.test_security_and_files import _calibration_files

REPO = Path(__file__).resolve().parents[2]
SCHEMA_FILE = REPO / "docs" / "protocol.schema.json"


def server_validator(schema: dict) -> jsonschema.Draft202012Validator:
    """Validates one server -> client message (the schema's ServerMessage union)."""
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator({**schema, "oneOf": [{"$ref": "#/$defs/ServerMessage"}]})


def test_the_committed_schema_is_what_the_models_say():
    assert SCHEMA_FILE.read_text(encoding="utf-8") == messages.protocol_schema_text(), (
        "docs/protocol.schema.json is stale: run scripts/protocol_schema.sh"
    )
    check = subprocess.run([str(REPO / "scripts" / "protocol_schema.sh"), "--check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_the_schema_is_draft_2020_12_and_names_every_type():
    schema = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    server = schema["$defs"]["ServerMessage"]["discriminator"]["mapping"]
    client = schema["$defs"]["ClientMessage"]["discriminator"]["mapping"]
    assert set(server) == set(messages.SERVER_TYPES)
    assert set(client) == set(messages.CLIENT_TYPES)
    # What a client may subscribe to is exactly the stream types.
    subscribable = schema["$defs"]["Subscribe"]["properties"]["types"]["items"]["enum"]
    assert tuple(subscribable) == messages.STREAM_TYPES == ("contacts", "landing", "session", "status", "calibration")


def test_every_example_validates_and_each_message_is_encoded_once():
    validator = server_validator(messages.protocol_schema())
    for model in messages.SERVER_MESSAGES:
        example = model.example()
        validator.validate(json.loads(example.text()))
        assert example.text() is example.text()  # one encoding, however many consumers
        assert example.ws_frame() is example.ws_frame() and example.ws_frame().endswith(example.text().encode())
        copy = example.model_copy(update={})
        assert copy._text is None and copy._frame is None  # a copy (maybe changed) is encoded anew
        assert copy.ws_frame() == example.ws_frame()
    with pytest.raises(jsonschema.ValidationError):
        validator.validate({**json.loads(messages.PongMessage.example().text()), "surprise": 1})


def test_droppability_and_types_come_from_the_models():
    assert messages.DROPPABLE_TYPES == {"contacts", "status"}
    assert {m.type_name() for m in messages.SERVER_MESSAGES if m.stream} == set(messages.STREAM_TYPES)
    # The bus asks the message itself: a full queue of events does not drop an event.
    bus = MessageBus(clock=lambda: 0.0)
    sub = bus.subscribe(maxsize=2, stall_s=1e9)
    landing = messages.LandingMessage.example()
    bus.publish(landing)
    bus.publish(landing.model_copy(update={"index": 13}))
    bus.publish(messages.ContactsMessage.example())
    assert not sub.stalled and sub.dropped == 1


def test_a_nan_becomes_null_not_invalid_json():
    m = messages.landing_message(
        messages.LandingMessage.example().model_dump(exclude={"type", "session_id", "index", "frame_t_s"})
        | {"rsi": float("nan")},
        session_id=1, index=1, frame_t_s=1.0,
    )  # fmt: skip
    assert json.loads(m.text())["rsi"] is None


@pytest.mark.parametrize("source", ["synthetic", pytest.param("sim", marks=pytest.mark.slow)])
def test_every_message_a_real_server_sends_validates_against_the_served_schema(serve, tmp_path, source):
    if source == "sim":
        # The real simulator and estimator (hello then names real calibration files), as fast
        # as the machine goes (simulated time runs ahead).
        settings = make_settings(tmp_path, source={"kind": "sim", "realtime": False, "seed": 3},
                                 server={"status_interval_s": 0.1})  # fmt: skip
        if build_estimator(settings).estimator is None:
            pytest.skip("no simulator calibration")
        server = serve(settings)
    else:  # the server's own path on a synthetic contact stream: fast
        stream = StreamBuilder(fps=90.0, seed=0).stand(0.6).jumps(30).stand(0.5).build(Noise.none())
        by_frame = {i: c for i, _, c in stream.frames}
        server = serve(make_settings(tmp_path, server={"status_interval_s": 0.1}),
                       source=ContactStreamSource(list(stream.frames), rate_hz=400), estimator=StreamEstimator(by_frame))
    got: list[dict] = []

    async def client() -> dict:
        async with httpx.AsyncClient(base_url=server.http, timeout=30) as http:
            r = await http.get("/api/protocol.schema.json")
            assert r.status_code == 200 and r.headers["content-type"].startswith("application/schema+json")
            schema = r.json()
            async with websockets.connect(server.ws, max_queue=None) as ws:
                got.append(await recv_json(ws))
                await ws.send(json.dumps({"type": "ping", "id": "p1"}))
                await ws.send("not json")
                await ws.send(json.dumps({"type": "subscribe", "types": ["nope"]}))
                session = (await http.post("/api/sessions", json={"user": "Ada", "weight_kg": 70})).json()
                async with websockets.connect(server.ws) as second:  # hello with an open session
                    got.append(await recv_json(second))
                landings = 0
                while landings < 2:
                    got.append(m := await recv_json(ws, 30))
                    landings += m["type"] == "landing"
                await http.post(f"/api/sessions/{session['id']}/stop")
                while not ((m := await recv_json(ws, 30))["type"] == "session" and m["state"] == "stopped"):
                    got.append(m)
                got.append(m)
            got.append((await http.get("/api/status")).json())
        return schema

    schema = asyncio.run(client())
    assert schema == json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))
    validator = server_validator(schema)
    for message in got:
        errors = [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in validator.iter_errors(message)]
        assert not errors, (message.get("type"), errors[:5])
    types = {m["type"] for m in got}
    assert types >= {"hello", "contacts", "landing", "session", "status", "error", "pong"}, types
    hellos = [m for m in got if m["type"] == "hello"]
    assert hellos[0]["session"] is None and hellos[1]["session"]["user"] == "Ada"
    assert {m["code"] for m in got if m["type"] == "error"} == {"bad_json", "bad_message"}


def test_an_applied_calibration_upload_is_streamed_as_a_calibration_message(serve, tmp_path):
    # The worked example of docs/server.md ("Adding a message type").
    camera, correction = _calibration_files(tmp_path)
    settings = make_settings(tmp_path, estimator={"camera_file": str(tmp_path / "camera.json"),
                                                  "correction_file": str(tmp_path / "correction.json")})  # fmt: skip
    server = serve(settings, source=ContactStreamSource([]))
    validator = server_validator(messages.protocol_schema())

    async def client() -> tuple[dict, dict]:
        async with websockets.connect(server.ws) as ws:
            hello = await recv_json(ws)
            async with httpx.AsyncClient(base_url=server.http, timeout=30) as http:
                r = await http.put("/api/calibration/correction", content=json.dumps(correction))
                assert r.status_code == 200 and r.json()["applied"] is True, r.text
            return hello, await recv_until(ws, lambda m: m["type"] == "calibration")

    hello, message = asyncio.run(client())
    validator.validate(message)
    assert "calibration" in hello["types"]  # subscribable, as every stream type
    assert message["estimator_ready"] is True and message["calibration"]["method"] == correction["method"]
