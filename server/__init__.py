"""The live server: sources, the estimator loop, WebSocket, Zenoh, storage and REST around the pure core."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("smart-trampoline")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0"
