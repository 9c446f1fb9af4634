"""Everything the running server holds, built and closed by the app's lifespan (in reverse order).

The REST routes and the WebSocket hub reach the parts through ``Runtime``; nothing is global.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import sys
import time
from collections.abc import Callable
from datetime import datetime
from typing import Any

from analytics import JumpAnalyzer
from server import __version__
from server.bus import MessageBus
from server.estimation import EstimatorBuild, build_estimator, replay_figures
from server.live_loop import FrameProcessor, LatestFrameSlot, LiveLoop, SourceRunner
from server.messages import (
    PROTOCOL_VERSION,
    STREAM_TYPES,
    CalibrationMessage,
    HelloMessage,
    LandingMessage,
    ServerMessage,
    SessionMessage,
    SessionOut,
    SessionRecord,
    StatusMessage,
    session_message,
    session_out,
)
from server.metrics import StageTimings
from server.security import load_or_create_token
from server.settings import Settings
from server.sources import Source, open_source
from server.storage import SessionStore, StoreError
from server.ws import WebSocketHub
from session import SessionPipeline

log = logging.getLogger("trampoline.server")

DB_FILE_NAME = "trampoline.db"


class SessionConflict(Exception):
    """A session is already open (or none is)."""


def _elapsed_s(started_at: str, stopped_at: str | None) -> float:
    start = datetime.fromisoformat(started_at.replace("Z", "+00:00"))
    end = datetime.fromisoformat(stopped_at.replace("Z", "+00:00")) if stopped_at else None
    if end is None:
        return max(0.0, time.time() - start.timestamp())
    return max(0.0, (end - start).total_seconds())


class Runtime:
    """The server's resources. ``start()`` opens them in order; ``close()`` in reverse."""

    def __init__(
        self,
        settings: Settings,
        *,
        source_factory: Callable[[Settings], Source] | None = None,
        estimator: Any = None,
        announce: Callable[[str], None] = print,
        show_secret: bool | None = None,
    ) -> None:
        self.settings = settings
        # The new token goes to the console only when it is a terminal (None: ask stdout).
        self._show_secret = sys.stdout.isatty() if show_secret is None else show_secret
        self._estimator_override = estimator
        self._source_factory = source_factory or (lambda s: open_source(s.source))
        self._announce = announce
        self.bus = MessageBus()
        self.store: SessionStore | None = None
        self.live: LiveLoop | None = None
        self.hub = WebSocketHub(self.bus, settings.server, self.hello)
        self.token: str | None = None
        self.estimator_build: EstimatorBuild | None = None
        self.zenoh: Any = None  # server.zenoh_link.ZenohLink, when enabled
        self.recovered_sessions: list[SessionRecord] = []
        self.retention: dict[str, int] = {}  # what the start-up retention deleted
        self.last_session_message: SessionMessage | None = None
        self.last_landing: LandingMessage | None = None  # type: ignore[valid-type]  # a session's latest (hello)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self.started_ns = time.monotonic_ns()

    # -- lifespan --------------------------------------------------------------------------

    async def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        settings = self.settings
        data_dir = settings.data_dir
        data_dir.mkdir(parents=True, exist_ok=True)
        if not settings.server.is_loopback:
            self.token, created = load_or_create_token(data_dir)
            path = data_dir / "token"
            if created and self._show_secret:
                self._announce(
                    f"API token (shown once; stored in {path}): {self.token}\n"
                    "Send it as 'Authorization: Bearer <token>' to start/stop sessions or change files."
                )
            elif created:
                # Not a terminal (systemd's journal, a log file): a secret printed here would be
                # kept, and readable by whoever reads the logs.
                self._announce(
                    f"API token created in {path} (mode 0600), not printed since this output may be "
                    f"logged; read it with: sudo cat {path}"
                )
            else:
                self._announce(f"API token required off-host; it is in {data_dir / 'token'}")
        self.store = SessionStore(data_dir / DB_FILE_NAME)
        self.recovered_sessions = self.store.close_abandoned_sessions()
        self.retention = await asyncio.to_thread(self.apply_retention)
        for rec in self.recovered_sessions:
            log.warning("session %d was left open (crash?); closed with %d landings", rec.id, rec.landing_count)

        import cv2

        cv2.setNumThreads(settings.server.opencv_threads)  # process-wide: before the first frame
        source = self._source_factory(settings)
        if self._estimator_override is not None:
            self.estimator_build = EstimatorBuild(self._estimator_override, None, {}, {})
        else:
            self.estimator_build = build_estimator(settings)
        if self.estimator_build.error:
            log.error("estimator not ready: %s", self.estimator_build.error)
        timings = StageTimings()
        slot = LatestFrameSlot()
        runner = SourceRunner(
            source, slot, timings,
            retry_initial_s=settings.source.retry_initial_s, retry_max_s=settings.source.retry_max_s,
        )  # fmt: skip
        analytics = settings.analytics
        try:
            JumpAnalyzer(settings.source.fps, analytics)  # the settings work with this source
        except Exception as exc:
            analytics = None
            log.error("analytics not ready: %s", exc)
        pipeline = SessionPipeline(
            self.estimator_build.estimator, fps=settings.source.fps, analytics=analytics,
            default_foot_size_mm=settings.session.default_foot_size_mm,
            figures_interval_s=settings.session.figures_interval_s,
        )  # fmt: skip
        processor = FrameProcessor(
            slot, timings, self.store, self._deliver, pipeline,
            estimator_error=self.estimator_build.error,
            source_fps=lambda: source.fps or settings.source.fps,
            record_contacts=settings.session.record_contacts,
        )  # fmt: skip
        self.live = LiveLoop(runner, processor, timings)
        self.live.start()
        self._tasks.append(asyncio.create_task(self._publish_status(), name="status"))
        self._tasks.append(asyncio.create_task(self._retention_hourly(), name="retention"))

        # --- Zenoh (engineer ZENOH): construct and start the link here; close() stops it first.
        if settings.zenoh.enabled:
            from server.zenoh_link import ZenohLink

            self.zenoh = ZenohLink(
                settings.zenoh, settings.device.id, self.bus, self.store, hello=self.hello, announce=self._announce
            )
            await self.zenoh.start()

    async def close(self) -> None:
        if self.zenoh is not None:
            with contextlib.suppress(Exception):
                await self.zenoh.close()
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self.live is not None:
            await asyncio.to_thread(self.live.stop)
        if self.store is not None:
            record = self.store.open_session_record()
            if record is not None:
                self.store.stop_session(record.id, reason="shutdown")
            self.store.close()

    # -- the loop's side of the live loop ------------------------------------------------------

    def _deliver(self, messages: list[ServerMessage], capture_ns: int, handoff_ns: int) -> None:
        """Called in the processing thread: hands the frame's messages to the event loop."""
        loop = self._loop
        if loop is None or loop.is_closed():
            return
        with contextlib.suppress(RuntimeError):  # the loop is closing
            loop.call_soon_threadsafe(self._publish_frame, messages, capture_ns, handoff_ns)

    def _publish_from_any_thread(self, message: ServerMessage) -> None:
        # REST handlers run in a thread pool; the bus belongs to the event loop. Going through
        # call_soon_threadsafe also keeps the order with the frames' messages.
        assert self._loop is not None
        self._loop.call_soon_threadsafe(self._publish, message)

    def _publish(self, message: ServerMessage) -> None:
        if isinstance(message, SessionMessage):
            self.last_session_message = message  # what a client connecting now is told (hello)
        elif isinstance(message, LandingMessage) and message.session_id is not None:
            self.last_landing = message
        self.bus.publish(message)

    def _publish_frame(self, messages: list[ServerMessage], capture_ns: int, handoff_ns: int) -> None:
        for message in messages:
            self._publish(message)
        now = time.monotonic_ns()
        assert self.live is not None
        self.live.timings.add_ns("publish", now - handoff_ns)
        self.live.latency.add((now - capture_ns) / 1e6)

    async def _publish_status(self) -> None:
        while True:
            await asyncio.sleep(self.settings.server.status_interval_s)
            try:
                # Off the loop: status reads the store (and a disk may be slow).
                self.bus.publish(await asyncio.to_thread(self.status))
            except Exception:  # a status snapshot must never end the status task
                log.exception("status message failed")

    def apply_retention(self) -> dict[str, int]:
        """The storage settings' retention policy, now (a thread: it may delete for a while)."""
        assert self.store is not None
        policy = self.settings.storage
        try:
            done = self.store.apply_retention(
                max_age_s=policy.retention_days * 86400.0 or None, max_bytes=int(policy.max_database_mb * 2**20)
            )
        except Exception as exc:  # retention must never stop the server; it is tried again later
            log.error("retention failed: %s", exc)
            return {}
        if any(done.values()):
            log.info("retention: %s", done)
        return done

    async def _retention_hourly(self) -> None:
        while True:
            await asyncio.sleep(3600.0)
            await asyncio.to_thread(self.apply_retention)

    # -- what the routes and the hub ask for ------------------------------------------------

    def status(self) -> StatusMessage:
        assert self.live is not None
        record = self.store.open_session_record() if self.store is not None else None
        status = {
            **self.live.status(),
            "device_id": self.settings.device.id,
            "uptime_s": round((time.monotonic_ns() - self.started_ns) / 1e9, 1),
            "clients": self.hub.clients,
            "clients_closed_too_slow": self.hub.closed_too_slow,
            "session_id": record.id if record else None,
        }
        if self.zenoh is not None:
            status["zenoh"] = self.zenoh.status()
        return StatusMessage.model_validate(status)

    def calibration_view(self) -> dict[str, Any]:
        """The calibration in use as the messages tell it: camera, calibration, estimator_ready."""
        build = self.estimator_build
        return {
            "camera": build.camera if build else None,
            "calibration": None if build is None else {
                **build.calibration,
                "fitted_contact_size_mm": build.calibration.get("contact_size_mm"),
                "contact_size_mm": self.live.processor.contact_size_mm if self.live else None,
            },
            "estimator_ready": bool(build and build.estimator is not None),
        }

    def hello(self) -> HelloMessage:
        record = self.store.open_session_record() if self.store is not None else None
        live_fps = self.live.runner.source.fps if self.live is not None else self.settings.source.fps
        return HelloMessage.model_validate({
            "protocol": PROTOCOL_VERSION,
            "device_id": self.settings.device.id,
            "server_version": __version__,
            "fps": live_fps,
            **self.calibration_view(),
            "types": list(STREAM_TYPES),
            "session": None if record is None else self._hello_session(record),
            "last_landing": self._hello_last_landing(record),
        })

    def use_estimator(self, build: EstimatorBuild) -> None:
        """Use a newly built estimator (calibration files uploaded through the API) from the next frame."""
        assert self.live is not None and build.estimator is not None
        self.estimator_build = build
        self.live.processor.set_estimator(build.estimator)
        self._publish_from_any_thread(CalibrationMessage.model_validate(self.calibration_view()))

    def _hello_last_landing(self, record: SessionRecord | None) -> LandingMessage | None:  # type: ignore[valid-type]
        # Only the open session's: a page opened mid-session shows its last jump at once.
        last = self.last_landing
        return last if record is not None and last is not None and last.session_id == record.id else None

    def _hello_session(self, record: SessionRecord) -> SessionOut:
        # The latest session message has the live figures: no need to replay every landing for
        # each client that connects.
        last = self.last_session_message
        if last is not None and last.session_id == record.id and last.figures is not None:
            return SessionOut(**{**dict(record), "landing_count": last.landing_count}, figures=last.figures)
        return self.session_view(record)[0]

    def session_time_s(self, record: SessionRecord, landings: list[dict[str, Any]]) -> float:
        """How long the session has lasted on its own clock (the frames' time)."""
        if record.state == "stopped" and record.duration_s is not None:
            return record.duration_s
        live = self.live.processor.session_clock(record.id) if self.live is not None else None
        if live is not None:
            return live
        return max([m["t_s"] for m in landings], default=_elapsed_s(record.started_at, record.stopped_at))

    def figures(self, record: SessionRecord) -> dict[str, Any] | None:
        assert self.store is not None
        try:
            landings = self.store.landings(record.id)
            figures = replay_figures(
                self.settings, record.weight_kg, record.target_bpm, landings, self.session_time_s(record, landings)
            )
            # The feet's lengths live in the session's stream, not in its landings: the latest
            # session message of this session has them (a stopped session keeps its last).
            last = self.last_session_message
            if last is not None and last.session_id == record.id and last.figures is not None:
                figures["foot_lengths"] = [dataclasses.asdict(f) if dataclasses.is_dataclass(f) else f
                                           for f in last.figures.foot_lengths]
            return figures
        except Exception as exc:  # figures are a view: a failure must not hide the session
            log.warning("figures of session %d: %s", record.id, exc)
            return None

    def session_view(self, record: SessionRecord) -> tuple[SessionOut, SessionMessage]:
        """The session with its figures, as REST answers it and as the stream tells it."""
        figures = self.figures(record)
        return session_out(record, figures), session_message(record, figures)

    # -- sessions ------------------------------------------------------------------------

    def start_session(
        self, user: str, weight_kg: float | None, foot_size_mm: float | None, target_bpm: float | None
    ) -> SessionRecord:
        assert self.store is not None and self.live is not None
        try:
            record = self.store.open_session(
                device_id=self.settings.device.id,
                user=user,
                weight_kg=weight_kg if weight_kg is not None else self.settings.session.default_weight_kg,
                foot_size_mm=foot_size_mm if foot_size_mm is not None else self.settings.session.default_foot_size_mm,
                target_bpm=target_bpm,
            )
        except StoreError as exc:
            raise SessionConflict(str(exc)) from None
        self.live.processor.set_session(record)
        self._publish_from_any_thread(session_message(record, None))
        return record

    def stop_session(self, session_id: int) -> SessionRecord | None:
        assert self.store is not None and self.live is not None
        before = self.store.get_session(session_id)
        if before is None:
            return None
        if before.state != "open":
            return before
        duration = self.live.processor.session_clock(session_id)
        # Landings of the frame being processed belong to the session: let it finish first.
        self.live.processor.set_session(None).applied.wait(2.0)
        record = self.store.stop_session(session_id, reason="stopped", duration_s=duration)
        assert record is not None
        self._publish_from_any_thread(self.session_view(record)[1])
        self.apply_retention()  # the session just stored may take the database over its size
        return record
