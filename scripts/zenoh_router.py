#!/usr/bin/env python3
"""Run the gym's Zenoh router: `scripts/zenoh_router.py [--listen tcp/0.0.0.0:7447] [--config FILE]`."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from server.zenoh_router import main  # noqa: E402

raise SystemExit(main())
