"""The stream protocol (docs/protocol.md), version 1: one pydantic model per message type.

One schema for WebSocket and Zenoh. Every message the server sends is an instance of a
``ServerMessage`` subclass, built by the functions here (or by the model's constructor at its one
producer) and nowhere else as a dict; its JSON is encoded once (``ServerMessage.text``) however
many clients, Zenoh publishers or database rows it goes to. What the bus, the WebSocket hub, Zenoh
and the class view need to know about the types (which exist, which a client subscribes to, which
a slow client may lose) is read from the models: ``SERVER_TYPES``, ``STREAM_TYPES``,
``DROPPABLE_TYPES``. ``protocol_schema()`` is the JSON Schema (draft 2020-12) of all of them,
served at ``GET /api/protocol.schema.json`` and committed as docs/protocol.schema.json.

Adding a message type: a subclass below with its ``type`` Literal, an ``example`` and its
``stream``/``droppable`` flags, listed in ``SERVER_MESSAGES``; then its producer and its page
(docs/server.md, "Adding a message type"). Adding a field: a field on the model (with a default
if older stored data may lack it), then ``scripts/protocol_schema.sh`` to rewrite the schema.

Client messages are parsed by strict models so that bad input becomes an ``error`` reply.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Iterable, Mapping
from typing import Annotated, Any, ClassVar, Literal, Union, get_type_hints

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    create_model,
    model_validator,
)

from analytics.events import FootState, Landing
from analytics.session import SessionFigures

PROTOCOL_VERSION = 1
SCHEMA_ID = "https://smart-trampoline.invalid/protocol.schema.json"


def _finite(value: Any) -> Any:
    # JSON has no NaN/inf: a value that is not finite (e.g. no flight before the first landing) is null.
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, tuple):
        return [_finite(v) for v in value]
    return value


def _rounded(value: Any, digits: int = 3) -> Any:
    value = _finite(value)
    if isinstance(value, float):
        return round(value, digits)
    return value


def _json_safe(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return _rounded(value, 4)


# -- parts ---------------------------------------------------------------------------------


class _Part(BaseModel):
    """A structure inside a message: every key documented, none other sent."""

    model_config = ConfigDict(extra="forbid", frozen=True, json_schema_serialization_defaults_required=True)


class ServerMessage(_Part):
    """Base of every server -> client message.

    ``stream``: fanned out from the bus to every client that subscribed to the type (and published
    on Zenoh under ``<prefix>/<device>/<type>``); the other types are answers to one client.
    ``droppable``: a snapshot that a newer one of its type supersedes, so a slow client may lose
    it; every other type carries an event and is never dropped (a client that cannot take it is
    closed instead).
    """

    stream: ClassVar[bool] = False
    droppable: ClassVar[bool] = False
    type: str
    _text: str | None = PrivateAttr(None)
    _frame: bytes | None = PrivateAttr(None)

    def text(self) -> str:
        """The message's JSON, encoded on first use and then reused by every consumer."""
        # The caches are read from pydantic's private-attribute dict (a slot) directly:
        # ``self._text`` goes through BaseModel.__getattr__ in Python, which cost more than the
        # encoding itself (5.7 us against 4.7 for a contacts message), per client per frame.
        private: dict[str, Any] = self.__pydantic_private__  # type: ignore[assignment]
        text = private["_text"]
        if text is None:
            text = private["_text"] = self.model_dump_json()
        return text

    def ws_frame(self) -> bytes:
        """The message as one WebSocket text frame from a server (RFC 6455 5.2: final, unmasked,
        no extension), built on first use and written as it is to every client."""
        private: dict[str, Any] = self.__pydantic_private__  # type: ignore[assignment]
        frame = private["_frame"]
        if frame is None:
            payload = self.text().encode()
            n = len(payload)
            if n < 126:
                head = bytes((0x81, n))
            elif n < 65536:
                head = bytes((0x81, 126)) + n.to_bytes(2, "big")
            else:
                head = bytes((0x81, 127)) + n.to_bytes(8, "big")
            frame = private["_frame"] = head + payload
        return frame

    def model_copy(self, *, update: Mapping[str, Any] | None = None, deep: bool = False) -> Any:
        copy = super().model_copy(update=update, deep=deep)
        copy._text = copy._frame = None  # a changed copy must not reuse the original's JSON
        return copy

    @classmethod
    def type_name(cls) -> str:
        return cls.model_fields["type"].default

    @classmethod
    def example(cls, **changes: Any) -> Any:
        """The documented example (the schema's ``examples``), with ``changes``, validated."""
        return cls.model_validate({**cls.model_config["json_schema_extra"]["examples"][0], **changes})


def _examples(*examples: dict[str, Any]) -> ConfigDict:
    return ConfigDict(json_schema_extra={"examples": list(examples)})


class CameraInfo(_Part):
    file: str | None = Field(None, description="the camera file in use (null: an estimator given in code)")
    model: str | None = Field(None, description="null until the file could be loaded")
    image_size: tuple[int, int] | None = None
    max_angle_deg: float | None = None
    rms_px: float | None = Field(None, description="calibration RMS, when the file has a report")
    max_off_axis_deg: float | None = None


class CalibrationInfo(_Part):
    file: str | None = Field(None, description="the correction file in use (null: an estimator given in code)")
    method: str | None = None
    mat_distance_mm: float | None = None
    fitted_contact_size_mm: float | None = Field(None, description="the size the correction was fitted with")
    contact_size_mm: float | None = Field(None, description="the size the estimator uses now (the session's foot)")


class _SessionFields(BaseModel):
    """The fields of a session, defined once: the store's record, the REST answers, the messages."""

    model_config = ConfigDict(frozen=True, json_schema_serialization_defaults_required=True)

    state: Literal["open", "stopped"]
    user: str
    weight_kg: float
    foot_size_mm: float
    target_bpm: float | None
    started_at: str = Field(description="UTC wall clock, ISO 8601")
    stopped_at: str | None = Field(description="UTC wall clock, ISO 8601; null while open")
    landing_count: int


class SessionRecord(_SessionFields):
    """One stored session (a row of the sessions table with its landing count)."""

    model_config = ConfigDict(extra="forbid")

    id: int
    device_id: str
    stop_reason: str | None
    duration_s: float | None = Field(None, description="on the session's own clock, once stopped")

    def to_dict(self) -> dict[str, Any]:
        return self.model_dump()


class SessionOut(SessionRecord):
    """A session with its figures (REST, and ``hello.session``)."""

    figures: SessionFigures | None = None


class Foot(_Part):
    id: int = Field(description="stable while the foot is tracked (through flights and drop-outs)")
    side: Literal["left", "right"] | None = Field(description="null: not known yet")
    x_mm: float
    y_mm: float
    z_mm: float = Field(description="mat deflection, >= 0")
    in_contact: bool = Field(description="false: lost for a frame or two, shown at its last position")


class SourceStatus(_Part):
    kind: str
    state: Literal["starting", "running", "retrying", "reconnecting", "ended", "unavailable", "stopped"]
    error: str | None
    retries: int
    frames: int
    bad_frames: int
    last_bad_frame: str | None
    fps: float | None


class FrameRateStatus(_Part):
    """Whether the server keeps up with its source, and what that does to session time (server/frame_rate.py)."""

    source_fps: float | None = Field(description="the frame rate the source is meant to deliver")
    delivered_fps: float = Field(description="frames read from the source a second (last 2 s)")
    processed_fps: float = Field(description="frames processed a second (last 2 s)")
    clock: Literal["frames", "fast", "capture"] = Field(
        description="frames: the source's clock is its frame count at its rate (simulator, video, replay); "
        "fast: the same, read as fast as it goes; capture: a camera's capture times"
    )
    below_source: bool | None = Field(description="below 90 % of source_fps; null for the first seconds and for fast")
    clock_ratio: float | None = Field(description="session time per wall-clock second (below 1: a slow source's clock runs slow)")
    note: str | None = Field(description="the above in words, shown by the dashboard's banner")


class EstimatorStatus(_Part):
    ready: bool
    error: str | None


class StorageStatus(_Part):
    error: str | None
    unstored_landings: int


class RollingSummary(_Part):
    mean: float
    p50: float
    p99: float
    max: float


class ZenohStatus(_Part):
    enabled: bool
    state: Literal["disabled", "idle", "connecting", "running", "error", "closed"]
    error: str | None
    mode: str
    listen: list[str] = Field(description="the endpoints the session listens on (after any fallback)")
    connect: list[str] = Field(description="the endpoints it connects to")
    note: str | None = Field(description="e.g. why it listens on another port than configured")
    key_prefix: str
    retries: int
    published: int
    dropped: int
    queries: int


# -- server -> client ------------------------------------------------------------------------


class ContactsMessage(ServerMessage):
    """Every processed frame (or at the client's requested rate): the feet on the mat."""

    stream = True
    droppable = True
    model_config = _examples({
        "type": "contacts", "t_s": 12.3456, "frame": 1111, "capture_ns": 81234567890123,
        "feet": [{"id": 1, "side": "left", "x_mm": -82.1, "y_mm": 10.4, "z_mm": 41.7, "in_contact": True},
                 {"id": 2, "side": "right", "x_mm": 79.5, "y_mm": 12.0, "z_mm": 39.9, "in_contact": True}],
    })  # fmt: skip
    type: Literal["contacts"] = "contacts"
    t_s: float
    frame: int
    feet: list[Foot] = Field(description="empty when nothing touches the mat")
    capture_ns: int = Field(description="the server's monotonic clock at capture (same machine only)")


class _LandingHead(ServerMessage):
    """One per landing, never dropped: every field of the analytics ``Landing`` (docs/analytics.md),
    plus ``session_id``, ``index`` (1, 2, ... within the session) and ``frame_t_s``."""

    stream = True
    model_config = _examples({
        "type": "landing", "session_id": 3, "index": 12, "t_s": 14.0211, "frame": 1262,
        "x_mm": -1.3, "y_mm": 11.2, "depth_mm": 96.4, "feet": 2, "foot_ids": [1, 2],
        "contact_time_s": 0.233, "flight_time_s": 0.412, "jump_height_mm": 208.1, "rsi": 0.89,
        "jump_index": 12, "sides": ["left", "right"], "left_depth_mm": 97.0, "right_depth_mm": 95.8,
        "touchdown_t_s": 13.9012, "emitted_frame": 1265, "peak_measured": True,
        "flight_measured": True, "intensity_met": 12.189, "frame_t_s": 14.0222,
    })  # fmt: skip
    type: Literal["landing"] = "landing"
    session_id: int | None = Field(description="null while no session is open (then not stored)")
    index: int | None = Field(description="1, 2, ... within the session; null while no session is open")
    frame_t_s: float = Field(description="the time of frame `frame` (landings.csv's t_s)")

    @model_validator(mode="before")
    @classmethod
    def _stored_before_frame_t_s(cls, data: Any) -> Any:
        # Landings stored by servers older than frame_t_s: their frame's time is the peak's.
        if isinstance(data, dict) and "frame_t_s" not in data and "t_s" in data:
            data = {**data, "frame_t_s": data["t_s"]}
        return data


def _landing_fields() -> dict[str, Any]:
    # The analytics Landing is the one definition of a landing's fields; the message adds its head.
    hints = get_type_hints(Landing)
    out: dict[str, Any] = {}
    for f in dataclasses.fields(Landing):
        default = ... if f.default is dataclasses.MISSING else f.default
        out[f.name] = (hints[f.name], default)
    return out


LandingMessage = create_model(  # noqa: N816 - a model class, named as one
    "LandingMessage", __base__=_LandingHead, __doc__=_LandingHead.__doc__, **_landing_fields()
)


class HelloMessage(ServerMessage):
    """The first message on every connection (and the answer to the Zenoh query ``<prefix>/<id>/hello``)."""

    model_config = _examples({
        "type": "hello", "protocol": 1, "device_id": "sim-1", "server_version": "0.1.0", "fps": 90.0,
        "camera": {"file": "config/sim/camera.json", "model": "kannala-brandt", "image_size": [640, 480],
                   "max_angle_deg": 110.0, "rms_px": 0.11, "max_off_axis_deg": 84.3},
        "calibration": {"file": "config/sim/correction.json", "method": "default", "mat_distance_mm": 255.0,
                        "fitted_contact_size_mm": 100.0, "contact_size_mm": 260.0},
        "estimator_ready": True, "types": ["contacts", "landing", "session", "status"], "session": None,
        "last_landing": None,
    })  # fmt: skip
    type: Literal["hello"] = "hello"
    protocol: int = Field(description="changes only when a field changes meaning or disappears")
    device_id: str
    server_version: str
    fps: float | None = Field(description="the source's frame rate")
    camera: CameraInfo | None
    calibration: CalibrationInfo | None
    estimator_ready: bool = Field(description="false: no contacts will come; status.estimator.error says why")
    types: list[str] = Field(description="the types a client may subscribe to")
    session: SessionOut | None = Field(description="the open session with its figures, or null")
    last_landing: LandingMessage | None = Field(  # type: ignore[valid-type]
        None, description="the open session's latest landing (a page opened mid-session shows it), or null"
    )


class SessionMessage(_SessionFields, ServerMessage):
    """On start and stop, after each landing, and about once a second while open."""

    stream = True
    model_config = _examples({
        "type": "session", "session_id": 3, "state": "open", "user": "Ada", "weight_kg": 70.0,
        "foot_size_mm": 260.0, "target_bpm": 120.0, "started_at": "2026-12-13T18:00:00.000000Z",
        "stopped_at": None, "landing_count": 12,
        "figures": {
            "start_t_s": 0.0, "duration_s": 14.2, "jump_count": 12, "jumps_per_min": 50.7,
            "jumps_per_min_rolling": 52.0, "mean_jump_height_mm": 201.3, "best_jump_height_mm": 230.4,
            "mean_peak_depth_mm": 95.2, "mean_flight_time_s": 0.405, "mean_contact_time_s": 0.231,
            "mean_rsi": 0.87, "intensity_met": 7.9, "intensity_zone": "vigorous", "mean_intensity_met": 7.5,
            "energy_kcal": 2.1, "mean_x_mm": -3.2, "mean_y_mm": 8.1, "centre_offset_mm": 8.7,
            "ellipse95_major_mm": 61.0, "ellipse95_minor_mm": 38.2, "ellipse95_angle_deg": 12.5,
            "ellipse95_area_cm2": 18.3, "two_foot_landings": 12, "left_landings": 0, "right_landings": 0,
            "depth_symmetry_pct": 98.4, "interval_mean_s": 1.18, "interval_sd_s": 0.04, "interval_cv_pct": 3.4,
            "bpm": 50.8, "target_bpm": 120.0, "bpm_error": -69.2, "on_beat_pct": 8.3,
            "flight_time_slope_s_per_min": None, "depth_slope_mm_per_min": None,
            "jump_height_slope_mm_per_min": None,
        },
    })  # fmt: skip
    type: Literal["session"] = "session"
    session_id: int
    figures: SessionFigures | None = Field(description="null just after the start; final figures when stopped")


class StatusMessage(ServerMessage):
    """About once a second: the source, the loop's rates and timings, the clients (also GET /api/status)."""

    stream = True
    droppable = True
    model_config = _examples({
        "type": "status", "device_id": "sim-1", "uptime_s": 73.2,
        "source": {"kind": "sim", "state": "running", "error": None, "retries": 0, "frames": 6540,
                   "bad_frames": 0, "last_bad_frame": None, "fps": 90.0},
        "fps": 89.9, "processed_frames": 6532, "dropped_frames": 8, "failed_frames": 0, "last_failure": None,
        "estimator": {"ready": True, "error": None}, "storage": {"error": None, "unstored_landings": 0},
        "stage_ms": {"capture": {"mean": 4.1, "p50": 4.0, "p99": 6.2, "max": 9.0}},
        "latency_ms": {"mean": 2.4, "p50": 2.1, "p99": 4.0, "max": 7.7},
        "frame_rate": {"source_fps": 90.0, "delivered_fps": 63.0, "processed_fps": 60.1, "clock": "frames",
                       "below_source": True, "clock_ratio": 0.7,
                       "note": "the simulator delivers 63 of its 90 frames a second: session time (durations, "
                               "rates) follows its frames and runs at 70 % of the wall clock"},
        "clients": 2, "clients_closed_too_slow": 0, "session_id": 3, "zenoh": None,
    })  # fmt: skip
    type: Literal["status"] = "status"
    device_id: str
    uptime_s: float
    source: SourceStatus
    fps: float = Field(description="frames processed a second (last 2 s)")
    processed_frames: int
    dropped_frames: int = Field(description="frames the estimator was too busy to take")
    failed_frames: int
    last_failure: str | None
    estimator: EstimatorStatus
    storage: StorageStatus
    stage_ms: dict[str, RollingSummary] = Field(description="per stage, over the last 512 frames")
    latency_ms: RollingSummary | None = Field(description="capture to published on the bus; null before a frame")
    frame_rate: FrameRateStatus
    clients: int
    clients_closed_too_slow: int
    session_id: int | None
    zenoh: ZenohStatus | None = Field(None, description="null when Zenoh is disabled")


class CalibrationMessage(ServerMessage):
    """When calibration files uploaded through the API take effect: what the estimator uses now
    (the same keys as in ``hello``), so that a page showing them need not reconnect."""

    stream = True
    model_config = _examples({
        "type": "calibration",
        "camera": {"file": "data/calibration/camera.json", "model": "kannala-brandt", "image_size": [640, 480],
                   "max_angle_deg": 110.0, "rms_px": 0.12, "max_off_axis_deg": 84.0},
        "calibration": {"file": "data/calibration/correction.json", "method": "default",
                        "mat_distance_mm": 255.0, "fitted_contact_size_mm": 260.0, "contact_size_mm": 260.0},
        "estimator_ready": True,
    })  # fmt: skip
    type: Literal["calibration"] = "calibration"
    camera: CameraInfo | None
    calibration: CalibrationInfo | None
    estimator_ready: bool


ErrorCode = Literal["bad_json", "bad_message", "unknown_type", "binary_not_supported", "too_big", "query_failed"]


class ErrorMessage(ServerMessage):
    """The answer to a bad client message (or a failed Zenoh query); the connection stays open."""

    model_config = _examples(
        {"type": "error", "code": "bad_json", "message": "not JSON: Expecting value: line 1 column 1 (char 0)"}
    )
    type: Literal["error"] = "error"
    code: ErrorCode
    message: str


class PongMessage(ServerMessage):
    """The answer to ``ping``, with its ``id``."""

    model_config = _examples({"type": "pong", "id": 7})
    type: Literal["pong"] = "pong"
    id: int | str | None


class SessionsMessage(ServerMessage):
    """Zenoh query ``<prefix>/<id>/sessions``: the session list, newest first."""

    model_config = _examples({"type": "sessions", "device_id": "sim-1", "sessions": []})
    type: Literal["sessions"] = "sessions"
    device_id: str
    sessions: list[SessionRecord]


class SessionRecordMessage(SessionRecord, ServerMessage):
    """Zenoh query ``<prefix>/<id>/sessions/<n>``: one stored session."""

    model_config = _examples({
        "type": "session_record", "id": 3, "device_id": "sim-1", "user": "Ada", "weight_kg": 70.0,
        "foot_size_mm": 260.0, "target_bpm": None, "started_at": "2026-12-13T18:00:00.000000Z",
        "stopped_at": "2026-12-13T18:10:00.000000Z", "state": "stopped", "stop_reason": "stopped",
        "duration_s": 600.0, "landing_count": 512,
    })  # fmt: skip
    type: Literal["session_record"] = "session_record"


class LandingsMessage(ServerMessage):
    """Zenoh query ``<prefix>/<id>/sessions/<n>/landings``: a session's landings as streamed."""

    model_config = _examples({"type": "landings", "session_id": 3, "landings": []})
    type: Literal["landings"] = "landings"
    session_id: int
    landings: list[LandingMessage]  # type: ignore[valid-type]


# Every server -> client type, in the order the docs list them.
SERVER_MESSAGES: tuple[type[ServerMessage], ...] = (
    HelloMessage, ContactsMessage, LandingMessage, SessionMessage, StatusMessage, CalibrationMessage,
    ErrorMessage, PongMessage, SessionsMessage, SessionRecordMessage, LandingsMessage,
)  # fmt: skip
SERVER_TYPES = tuple(m.type_name() for m in SERVER_MESSAGES)
# What a client may subscribe to and Zenoh publishes (hello and error/pong replies always come).
STREAM_TYPES = tuple(m.type_name() for m in SERVER_MESSAGES if m.stream)
# Snapshots superseded by the next one of their type; everything else is an event.
DROPPABLE_TYPES = frozenset(m.type_name() for m in SERVER_MESSAGES if m.droppable)


# -- builders ---------------------------------------------------------------------------------


def contacts_message(frame: int, t_s: float, feet: Iterable[FootState], capture_ns: int) -> ContactsMessage:
    """``feet``: analytics FootState objects. The per-frame message: validated from one dict in
    pydantic's core, as fast as the plain dict it replaced (bench/protocol.py)."""
    # round() keeps a NaN a NaN, which the JSON encoder writes as null (as _finite would).
    return ContactsMessage.model_validate({
        "t_s": round(t_s, 4),
        "frame": frame,
        "feet": [
            {"id": f.id, "side": f.side, "x_mm": round(float(f.x_mm), 2), "y_mm": round(float(f.y_mm), 2),
             "z_mm": round(float(f.z_mm), 2), "in_contact": bool(f.in_contact)}
            for f in feet
        ],
        "capture_ns": capture_ns,
    })  # fmt: skip


_FEET = TypeAdapter(list[Foot])


def feet_json(message: ContactsMessage) -> str:
    """The ``feet`` of a contacts message as a JSON array (the recorded contact stream's rows)."""
    return _FEET.dump_json(message.feet).decode()


def landing_message(landing: Landing | Mapping[str, Any], *, session_id: int | None, index: int | None,
                    frame_t_s: float) -> Any:
    """A ``landing`` message from an analytics Landing (or its ``to_dict()``)."""
    fields = landing.to_dict() if isinstance(landing, Landing) else dict(landing)
    values: dict[str, Any] = {"session_id": session_id, "index": index}
    for key, value in {**fields, "frame_t_s": frame_t_s}.items():
        if key not in values:
            values[key] = _rounded(value, 4) if key.endswith("t_s") else _rounded(value)
    return LandingMessage.model_validate(values)


def session_message(record: SessionRecord, figures: SessionFigures | Mapping[str, Any] | None) -> SessionMessage:
    fields = record.model_dump(include=set(_SessionFields.model_fields))
    if isinstance(figures, SessionFigures):
        figures = dataclasses.asdict(figures)
    return SessionMessage.model_validate(
        {**fields, "session_id": record.id, "figures": None if figures is None else _json_safe(figures)}
    )


def session_out(record: SessionRecord, figures: SessionFigures | Mapping[str, Any] | None) -> SessionOut:
    if isinstance(figures, SessionFigures):
        figures = dataclasses.asdict(figures)
    return SessionOut.model_validate({**record.model_dump(), "figures": None if figures is None else _json_safe(figures)})


def error_message(code: ErrorCode, message: str) -> ErrorMessage:
    return ErrorMessage(code=code, message=message)


# -- the schema -------------------------------------------------------------------------------


def protocol_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of every message: server -> client and client -> server."""
    server = TypeAdapter(Annotated[Union[SERVER_MESSAGES], Field(discriminator="type")])  # noqa: UP007
    client = TypeAdapter(ClientMessage)
    defs: dict[str, Any] = {}
    for adapter, mode, name in ((server, "serialization", "ServerMessage"), (client, "validation", "ClientMessage")):
        schema = adapter.json_schema(mode=mode, ref_template="#/$defs/{model}")
        defs.update(schema.pop("$defs", {}))
        defs[name] = schema
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": f"smart-trampoline stream protocol, version {PROTOCOL_VERSION}",
        "description": "Every WebSocket (/ws) and Zenoh message of the trampoline server: "
        "a ServerMessage or a ClientMessage, told apart by `type` (docs/protocol.md).",
        "oneOf": [{"$ref": "#/$defs/ServerMessage"}, {"$ref": "#/$defs/ClientMessage"}],
        "$defs": dict(sorted(defs.items())),
    }


@functools.cache
def protocol_schema_text() -> str:
    """docs/protocol.schema.json as committed (scripts/protocol_schema.sh writes it)."""
    return json.dumps(protocol_schema(), indent=2, sort_keys=False) + "\n"


# -- client -> server ----------------------------------------------------------------------

StreamType = Literal[STREAM_TYPES]  # type: ignore[valid-type]


class _ClientMessage(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class Subscribe(_ClientMessage):
    """Only these types from now on (default: every stream type)."""

    type: Literal["subscribe"]
    types: list[StreamType] = Field(max_length=16)


class Unsubscribe(_ClientMessage):
    """Stop these types."""

    type: Literal["unsubscribe"]
    types: list[StreamType] = Field(max_length=16)


class SetRate(_ClientMessage):
    """At most ``contacts_hz`` contacts messages a second (null: every frame)."""

    type: Literal["set_rate"]
    # None: every processed frame. Zero is refused: unsubscribe from contacts instead.
    contacts_hz: float | None = Field(gt=0.0, le=1000.0)


class Ping(_ClientMessage):
    """Answered by ``pong`` with the same ``id``."""

    type: Literal["ping"]
    id: int | str | None = None


CLIENT_MESSAGES = (Subscribe, Unsubscribe, SetRate, Ping)
CLIENT_TYPES = tuple(m.model_fields["type"].annotation.__args__[0] for m in CLIENT_MESSAGES)
ClientMessage = Annotated[Union[CLIENT_MESSAGES], Field(discriminator="type")]  # noqa: UP007
_client_adapter: TypeAdapter[Any] = TypeAdapter(ClientMessage)


class BadClientMessage(ValueError):
    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = code


def parse_client_message(text: str) -> Subscribe | Unsubscribe | SetRate | Ping:
    """Parse one client text frame. Raises BadClientMessage(code, message) naming the problem."""
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise BadClientMessage("bad_json", f"not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise BadClientMessage("bad_message", "a message must be a JSON object")
    mtype = data.get("type")
    if mtype not in CLIENT_TYPES:
        raise BadClientMessage("unknown_type", f"unknown message type {mtype!r}")
    try:
        return _client_adapter.validate_python(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'][1:]) or 'message'}: {e['msg']}" for e in exc.errors()
        )
        raise BadClientMessage("bad_message", f"{mtype}: {problems}") from None
