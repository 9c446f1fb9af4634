"""The bearer token that guards state-changing endpoints when the server is reachable off-host."""

from __future__ import annotations

import hmac
import os
import secrets
from pathlib import Path

TOKEN_FILE_NAME = "token"


def load_or_create_token(data_dir: Path) -> tuple[str, bool]:
    """The token stored in ``data_dir/token`` (mode 0600), created on first use.

    Returns (token, created): ``created`` tells the caller to show it, once.
    """
    path = data_dir / TOKEN_FILE_NAME
    try:
        token = path.read_text(encoding="ascii").strip()
        if len(token) >= 32:
            return token, False
    except FileNotFoundError:
        pass
    data_dir.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="ascii") as f:
        f.write(token + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return token, True


def token_matches(expected: str, authorization: str | None) -> bool:
    """Whether an ``Authorization: Bearer ...`` header carries ``expected`` (constant time)."""
    if not authorization:
        return False
    scheme, _, presented = authorization.partition(" ")
    if scheme.lower() != "bearer":
        return False
    return hmac.compare_digest(presented.strip().encode(), expected.encode())
