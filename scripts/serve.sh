#!/usr/bin/env bash
# Installs the project into a venv and starts the server with the simulated trampoline and jumper.
# Dashboard: http://127.0.0.1:8000. Extra arguments go to `trampoline serve`.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check -e .
exec .venv/bin/trampoline serve "$@"
