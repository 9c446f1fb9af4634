"""The stream protocol (docs/protocol.md), version 1: message builders and client-message parsing.

One schema for WebSocket and Zenoh. Server messages are plain dicts built here and nowhere else;
client messages are parsed by strict pydantic models so that bad input becomes an ``error`` reply.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

PROTOCOL_VERSION = 1
SERVER_TYPES = ("hello", "contacts", "landing", "session", "status", "error", "pong")
# What a client may subscribe to (hello and error/pong replies always come).
STREAM_TYPES = ("contacts", "landing", "session", "status")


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


def contacts_message(frame: int, t_s: float, feet: Iterable[Any], capture_ns: int) -> dict[str, Any]:
    """``feet``: analytics FootState objects (id, side, x_mm, y_mm, z_mm, in_contact)."""
    return {
        "type": "contacts",
        "t_s": round(t_s, 4),
        "frame": frame,
        "feet": [
            {
                "id": int(f.id),
                "side": f.side,
                "x_mm": _rounded(float(f.x_mm), 2),
                "y_mm": _rounded(float(f.y_mm), 2),
                "z_mm": _rounded(float(f.z_mm), 2),
                "in_contact": bool(f.in_contact),
            }
            for f in feet
        ],
        "capture_ns": capture_ns,
    }


def landing_message(
    landing: Mapping[str, Any], *, session_id: int | None, index: int | None
) -> dict[str, Any]:
    """``landing``: analytics Landing.to_dict(); every field kept, plus session_id and index."""
    message: dict[str, Any] = {"type": "landing", "session_id": session_id, "index": index}
    for key, value in landing.items():
        if key not in message:
            message[key] = _rounded(value, 4) if key.endswith("t_s") else _rounded(value)
    return message


def session_message(record: Mapping[str, Any] | None, figures: Mapping[str, Any] | None) -> dict[str, Any]:
    if record is None:
        return {"type": "session", "session_id": None, "state": "none", "figures": None}
    return {
        "type": "session",
        "session_id": record["id"],
        "state": record["state"],
        "user": record["user"],
        "weight_kg": record["weight_kg"],
        "foot_size_mm": record["foot_size_mm"],
        "target_bpm": record["target_bpm"],
        "started_at": record["started_at"],
        "stopped_at": record["stopped_at"],
        "landing_count": record.get("landing_count"),
        "figures": None if figures is None else {k: _json_safe(v) for k, v in figures.items()},
    }


def _json_safe(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return _rounded(value, 4)


def error_message(code: str, message: str) -> dict[str, Any]:
    return {"type": "error", "code": code, "message": message}


def dumps(message: Mapping[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


# -- client -> server ----------------------------------------------------------------------

StreamType = Literal["contacts", "landing", "session", "status"]


class _ClientMessage(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class Subscribe(_ClientMessage):
    type: Literal["subscribe"]
    types: list[StreamType] = Field(max_length=16)


class Unsubscribe(_ClientMessage):
    type: Literal["unsubscribe"]
    types: list[StreamType] = Field(max_length=16)


class SetRate(_ClientMessage):
    type: Literal["set_rate"]
    # None: every processed frame. Zero is refused: unsubscribe from contacts instead.
    contacts_hz: float | None = Field(gt=0.0, le=1000.0)


class Ping(_ClientMessage):
    type: Literal["ping"]
    id: int | str | None = None


ClientMessage = Annotated[Subscribe | Unsubscribe | SetRate | Ping, Field(discriminator="type")]
_client_adapter: TypeAdapter[Any] = TypeAdapter(ClientMessage)


class BadClientMessage(ValueError):
    def __init__(self, code: str, message: str) -> None:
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
    if mtype not in ("subscribe", "unsubscribe", "set_rate", "ping"):
        raise BadClientMessage("unknown_type", f"unknown message type {mtype!r}")
    try:
        return _client_adapter.validate_python(data)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc'][1:]) or 'message'}: {e['msg']}" for e in exc.errors()
        )
        raise BadClientMessage("bad_message", f"{mtype}: {problems}") from None
