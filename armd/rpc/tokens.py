"""The web API's token: one secret in the state directory, made only by ``armd http-token`` (stdlib only)."""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Mapping
from pathlib import Path

TOKEN_NAME = "http-token"
TOKEN_BYTES = 32
TOKEN_MODE = 0o600


def state_directory(environ: Mapping[str, str] | None = None) -> Path:
    """Where the service keeps its state: $STATE_DIRECTORY (systemd sets it), else $XDG_STATE_HOME/armd,
    else ~/.local/state/armd."""
    env = os.environ if environ is None else environ
    if env.get("STATE_DIRECTORY"):
        # StateDirectory= may list several directories, separated by colons: the first is ours.
        return Path(env["STATE_DIRECTORY"].split(":")[0])
    if env.get("XDG_STATE_HOME"):
        return Path(env["XDG_STATE_HOME"]) / "armd"
    return Path.home() / ".local" / "state" / "armd"


def token_path(environ: Mapping[str, str] | None = None) -> Path:
    """The token file."""
    return state_directory(environ) / TOKEN_NAME


def read_token(environ: Mapping[str, str] | None = None) -> str | None:
    """The existing token, or None when there is none (an empty file counts as none)."""
    try:
        token = token_path(environ).read_text(encoding="ascii").strip()
    except FileNotFoundError:
        return None
    return token or None


def ensure_token(environ: Mapping[str, str] | None = None) -> tuple[str, bool]:
    """(the token, whether it was created now): an existing token is kept, else a new one is written, mode 0600."""
    existing = read_token(environ)
    if existing is not None:
        return existing, False
    path = token_path(environ)
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(TOKEN_BYTES)
    with contextlib.suppress(FileNotFoundError):
        path.unlink()  # an empty file left behind: replace it
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, TOKEN_MODE)
    with os.fdopen(descriptor, "w", encoding="ascii") as file:
        file.write(token + "\n")
    return token, True
