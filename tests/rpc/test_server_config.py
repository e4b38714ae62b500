"""The config's ``service:`` section (socket, exit_policy, stop_timeout, http) and the socket path resolution."""

from __future__ import annotations

from pathlib import Path

import pytest

from armd.description.yaml_reader import load_spec
from armd.errors import ConfigError
from armd.rpc.socket_paths import SYSTEM_SOCKET, SocketPathError, client_socket, service_socket
from armd.spec import ServiceSpec
from tests.support.configs import VALID, write


def test_service_defaults_and_values(tmp_path: Path) -> None:
    assert load_spec(write(tmp_path, VALID)).service == ServiceSpec()
    text = VALID + "service: {socket: /tmp/arm.sock, exit_policy: park, stop_timeout: 12}\n"
    assert load_spec(write(tmp_path, text)).service == ServiceSpec("/tmp/arm.sock", "park", 12.0)
    assert load_spec(write(tmp_path, VALID + "service: {http: 8080}\n")).service.http == "8080"
    assert load_spec(write(tmp_path, VALID + "service: {http: '0.0.0.0:80'}\n")).service.http == "0.0.0.0:80"


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ("{exit_policy: drop}", "service.exit_policy: unknown value 'drop'"),
        ("{stop_timeout: 0}", "service.stop_timeout: must be positive"),
        ("{stop_timeout: soon}", "service.stop_timeout: must be a number"),
        ("{idle: 3}", "service.idle: unknown key"),
        ("{http: true}", "service.http: must be a text"),
    ],
)
def test_service_errors_name_the_line_and_field(tmp_path: Path, section: str, message: str) -> None:
    path = write(tmp_path, VALID + f"service: {section}\n")
    with pytest.raises(ConfigError) as info:
        load_spec(path)
    line = VALID.count("\n") + 1
    assert any(p.startswith(f"{path}:{line}:") and message in p for p in info.value.problems), info.value.problems


def test_service_socket_resolution_order() -> None:
    env = {"ARMD_SOCKET": "/e.sock", "RUNTIME_DIRECTORY": "/run/armd", "XDG_RUNTIME_DIR": "/run/user/7"}
    assert service_socket("/o.sock", "/c.sock", env) == Path("/o.sock")
    assert service_socket(None, "/c.sock", env) == Path("/e.sock")
    del env["ARMD_SOCKET"]
    assert service_socket(None, "/c.sock", env) == Path("/c.sock")
    assert service_socket(None, None, env) == Path("/run/armd/armd.sock")
    assert service_socket(None, None, {"RUNTIME_DIRECTORY": "/run/a:/run/b"}) == Path("/run/a/armd.sock")
    assert service_socket(None, None, {"XDG_RUNTIME_DIR": "/run/user/7"}) == Path("/run/user/7/armd.sock")
    with pytest.raises(SocketPathError, match="--socket"):
        service_socket(None, None, {})


def test_client_socket_resolution_order(tmp_path: Path) -> None:
    assert client_socket("/o.sock", {"ARMD_SOCKET": "/e.sock"}) == (Path("/o.sock"), [Path("/o.sock")])
    assert client_socket(None, {"ARMD_SOCKET": "/e.sock"})[0] == Path("/e.sock")
    user = tmp_path / "armd.sock"
    found, tried = client_socket(None, {"XDG_RUNTIME_DIR": str(tmp_path)})
    assert tried == [SYSTEM_SOCKET, user]
    assert found == (SYSTEM_SOCKET if SYSTEM_SOCKET.exists() else None)
    user.touch()
    assert client_socket(None, {"XDG_RUNTIME_DIR": str(tmp_path)})[0] == (
        SYSTEM_SOCKET if SYSTEM_SOCKET.exists() else user
    )
