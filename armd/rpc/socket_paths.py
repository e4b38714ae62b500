"""Where the service's socket is, resolved as the contract says, for the service and for clients (stdlib only)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

SOCKET_NAME = "armd.sock"
SYSTEM_SOCKET = Path("/run/armd") / SOCKET_NAME
SOCKET_ENV = "ARMD_SOCKET"


class SocketPathError(ValueError):
    """No socket path could be resolved (no option, no environment variable, no runtime directory)."""


def service_socket(option: str | None, configured: str | None = None, environ: Mapping[str, str] | None = None) -> Path:
    """The path the service binds: --socket, $ARMD_SOCKET, the config's service.socket,
    $RUNTIME_DIRECTORY/armd.sock (systemd sets it), $XDG_RUNTIME_DIR/armd.sock."""
    env = os.environ if environ is None else environ
    for explicit in (option, env.get(SOCKET_ENV), configured):
        if explicit:
            return Path(explicit)
    for variable in ("RUNTIME_DIRECTORY", "XDG_RUNTIME_DIR"):
        directory = env.get(variable)
        if directory:
            # RuntimeDirectory= may list several directories, separated by colons: the first is ours.
            return Path(directory.split(":")[0]) / SOCKET_NAME
    raise SocketPathError(
        "no socket path: pass --socket PATH, set $ARMD_SOCKET, or set service.socket in the config "
        "($RUNTIME_DIRECTORY and $XDG_RUNTIME_DIR are both unset)"
    )


def client_candidates(option: str | None, environ: Mapping[str, str] | None = None) -> list[Path]:
    """The paths a client tries, in order: --socket or $ARMD_SOCKET alone, else the system and user sockets."""
    env = os.environ if environ is None else environ
    explicit = option or env.get(SOCKET_ENV)
    if explicit:
        return [Path(explicit)]
    candidates = [SYSTEM_SOCKET]
    if env.get("XDG_RUNTIME_DIR"):
        candidates.append(Path(env["XDG_RUNTIME_DIR"]) / SOCKET_NAME)
    return candidates


def client_socket(option: str | None, environ: Mapping[str, str] | None = None) -> tuple[Path | None, list[Path]]:
    """(the first candidate that exists or None, all candidates tried) for a client."""
    env = os.environ if environ is None else environ
    candidates = client_candidates(option, env)
    if option or env.get(SOCKET_ENV):
        return candidates[0], candidates
    return next((path for path in candidates if path.exists()), None), candidates
