"""Building a Zenoh configuration from our few settings, the same way for every Zenoh user here.

The trampoline's link, the class view, the router runner and the benchmark all open sessions;
they take their mode, endpoints and scouting from one function so that a test that turns
multicast scouting off and gives explicit loopback endpoints gets exactly that everywhere.
"""

from __future__ import annotations

import asyncio
import json
import re
from collections.abc import Awaitable, Callable, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import zenoh

MODES = ("peer", "client", "router")

# A key expression chunk that names one device: no separators, wildcards or verbatim markers.
_CHUNK = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
# "proto/address", e.g. tcp/192.168.1.10:7447, udp/[::1]:7447, tcp/gym-router.local:7447.
_ENDPOINT = re.compile(r"^[a-z][a-z0-9]*/\S+$")


def check_key_chunk(name: str, what: str = "device id") -> str:
    """Return ``name`` if it can be one chunk of a key expression, else raise ValueError naming it."""
    if not _CHUNK.match(name):
        raise ValueError(
            f"{what} {name!r} cannot be a Zenoh key chunk: use 1-64 of A-Z a-z 0-9 _ . -"
        )
    return name


def check_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it has the ``proto/address`` shape Zenoh locators have."""
    if not _ENDPOINT.match(endpoint):
        raise ValueError(
            f"Zenoh endpoint {endpoint!r} is not of the form proto/address, e.g. tcp/192.168.1.10:7447"
        )
    return endpoint


def build_config(
    *,
    mode: str = "peer",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    multicast_scouting: bool = True,
    config_file: str | None = None,
) -> zenoh.Config:
    """A ``zenoh.Config``: Zenoh's defaults, with only what is given set over them.

    Parameters
    ----------
    mode
        "peer", "client" or "router".
    connect, listen
        Endpoints ("tcp/HOST:PORT"); empty keeps Zenoh's default (peers and routers listen on
        every interface on a port of their own, clients listen nowhere).
    multicast_scouting
        Zenoh's default (on) finds peers and routers on the LAN by UDP multicast; off, only the
        explicit ``connect`` endpoints are used (what tests and locked-down networks want).
    config_file
        A Zenoh JSON5 configuration to start from (TLS, access control, ...), before the above.
    """
    import zenoh

    if mode not in MODES:
        raise ValueError(f"Zenoh mode {mode!r} is not one of {', '.join(MODES)}")
    for endpoint in (*connect, *listen):
        check_endpoint(endpoint)
    config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if not multicast_scouting:
        config.insert_json5("scouting/multicast/enabled", "false")
    return config


async def open_session(
    config: zenoh.Config,
    on_failure: Callable[[Exception, float], None],
    *,
    run: Callable[..., Awaitable[Any]] = asyncio.to_thread,
    initial_s: float = 0.5,
    max_s: float = 30.0,
) -> zenoh.Session:
    """Open a Zenoh session off the event loop, retrying with backoff until it opens.

    ``on_failure(exc, retry_in_s)`` hears of each failure (a port in use, no router yet for a
    client); ``run(fn, *args)`` runs the blocking ``zenoh.open`` (default: a worker thread).
    Cancel the awaiting task to give up.
    """
    import zenoh

    delay = initial_s
    while True:
        try:
            return await run(zenoh.open, config)
        except Exception as exc:
            on_failure(exc, delay)
            await asyncio.sleep(delay)
            delay = min(delay * 2, max_s)
