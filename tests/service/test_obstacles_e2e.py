"""End to end through `armd serve --sim`: a box set at run time stops a running move before contact.

Also: `obstacles` lists the set, a malformed `set_obstacles` is refused naming where and changes
nothing, the CLI verb lists, adds, sets from a file and clears, and the service logs who set them.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armd import load_arm
from armd.client import ArmClient
from armd.control.obstacle_watch import ObstacleWatch
from armd.errors import CollisionError
from armd.spec import BoxSpec, ObstacleSpec, Origin
from tests.support.line_client import LineClient
from tests.support.service_process import REPO, START_TIMEOUT_S, Service, environment, running_service, wait_for

ARM = load_arm("wx250s")
SWING = np.array([1.0, 0, 0, 0, 0, 0])  # the waist turns the tool through a quarter circle
SLOW = 0.15  # the move lasts seconds: the box is set long before the tool gets there
EDGE = 0.06  # [m]


@pytest.fixture(scope="module")
def service() -> Iterator[Service]:
    with running_service("--sim", "--config", "wx250s") as running:
        yield running


@pytest.fixture(autouse=True)
def no_obstacles(service: Service) -> Iterator[None]:
    """Each test starts at rest without run-time obstacles."""
    with service.client() as client:
        client.set_obstacles([])
        client.home(speed=1.0)
    yield


def crate_at(q: np.ndarray) -> dict[str, Any]:
    """A box named crate centred on the tool position at joint angles q, as the socket takes it."""
    return {"name": "crate", "type": "box", "center": [float(x) for x in ARM.fk(q)[:3, 3]], "size": [EDGE] * 3}


def clearance_to(box: dict[str, Any], poses: list[list[float]]) -> np.ndarray:
    """Clearance [m] of each pose's moving bodies to the box alone."""
    spec = ObstacleSpec(box["name"], BoxSpec(size=tuple(box["size"]), origin=Origin(xyz=tuple(box["center"]))))
    return ObstacleWatch(ARM, (spec,), 0).model.clearance(np.array(poses)).value


def test_a_box_set_in_the_path_of_a_running_move_stops_it_before_contact(service: Service) -> None:
    rest = np.array(ARM.rest)
    crate = crate_at(rest + 0.7 * SWING)
    outcome: list[BaseException] = []
    samples: list[list[float]] = []
    enough = threading.Event()
    with service.client() as mover, service.client() as watcher, service.client() as setter:
        watcher.subscribe(50)

        def watch() -> None:
            for state in watcher.states(timeout=START_TIMEOUT_S):
                samples.append(state["q"])
                if enough.is_set():
                    return

        def move() -> None:
            try:
                mover.move_joints(list(rest + SWING), speed=SLOW)
            except CollisionError as error:
                outcome.append(error)

        watching = threading.Thread(target=watch)
        watching.start()
        thread = threading.Thread(target=move)
        thread.start()
        wait_for(lambda: setter.state()["moving"], what="the move to start")
        assert clearance_to(crate, [setter.state()["q"]])[0] > 0.0
        setter.set_obstacles([crate])
        thread.join(START_TIMEOUT_S)
        wait_for(lambda: setter.state()["state"] == "holding", what="the arm to hold")
        stopped = len(samples)
        wait_for(lambda: len(samples) >= stopped + 10, what="more states")  # also the ones after it settled
        enough.set()
        watching.join(START_TIMEOUT_S)
        listed = setter.obstacles()
    assert len(outcome) == 1 and outcome[0].code == -32004
    data = outcome[0].data
    assert data["pair"][1] == "crate" and data["time"] > 0.0 and len(data["q"]) == ARM.dof
    known = [q for q in samples if q is not None and None not in q]
    # The setpoints keep the margin (tests/control/test_obstacle_watch.py); the measured poses, a tick or
    # so off them, never touch the box.
    assert known and min(clearance_to(crate, known)) + ARM.spec.collision.margin > 0.0
    assert abs(known[-1][0] - (rest + SWING)[0]) > 0.1  # it stopped well short of the goal
    assert [o["name"] for o in listed["obstacles"]] == ["crate"] and listed["obstacles"][0]["center"] == crate["center"]
    assert "set_obstacles from" in service.log() and "run-time obstacles set by" in service.log()


def test_a_motion_into_a_set_box_is_refused_before_it_starts(service: Service) -> None:
    rest = np.array(ARM.rest)
    with service.client() as client:
        client.set_obstacles([crate_at(rest + 0.5 * SWING)])
        with pytest.raises(CollisionError) as refused:
            client.move_joints(list(rest + SWING))
        assert client.state()["state"] == "holding"
    assert refused.value.data["pair"][1] == "crate"


MALFORMED = {
    "nan": (b'{"obstacles": [{"type": "sphere", "center": [NaN, 0, 0], "radius": 0.1}]}', -32700, None),
    "overflow": (b'{"obstacles": [{"type": "sphere", "center": [1e400, 0, 0], "radius": 0.1}]}', -32602,
                 "obstacles[0].center[0]"),
    "unknown-type": (b'{"obstacles": [{"type": "cone", "radius": 0.1}]}', -32602, "obstacles[0].type"),
    "negative-radius": (b'{"obstacles": [{"type": "box", "size": [1, 1, 1]}, {"type": "sphere", "center": [0, 0, 0],'
                        b' "radius": -0.2}]}', -32602, "obstacles[1].radius"),
    "10000-shapes": (b'{"obstacles": [' + b",".join([b'{"type": "sphere", "center": [0, 0, 0], "radius": 1}'] * 10_000)
                     + b"]}", -32602, "obstacles"),
}  # fmt: skip


@pytest.mark.parametrize("name", list(MALFORMED))
def test_a_malformed_set_is_refused_naming_where_and_changes_nothing(service: Service, name: str) -> None:
    params, code, param = MALFORMED[name]
    rest = np.array(ARM.rest)
    with service.client() as client:
        before = client.set_obstacles([crate_at(rest - 0.5 * SWING)])
    line = LineClient(Path(service.socket))
    try:
        line.send_raw(b'{"jsonrpc": "2.0", "method": "set_obstacles", "id": 7, "params": ' + params + b"}\n")
        error = line.reply()["error"]
    finally:
        line.close()
    assert error["code"] == code
    if param is not None:
        assert error["data"]["param"] == param and error["message"].startswith(f"{param}: ")
    with service.client() as client:
        assert client.obstacles() == before


def cli(service: Service, *argv: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    """`armd obstacles ARGV --socket` against the service."""
    return subprocess.run(
        [sys.executable, "-m", "armd", "obstacles", *argv, "--socket", service.socket],
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=START_TIMEOUT_S, input=stdin,
    )  # fmt: skip


def test_the_cli_adds_lists_sets_and_clears(service: Service, tmp_path: Path) -> None:
    added = cli(service, "add", "box", "--name", "crate", "--center", "0.3", "-0.2", "0.05", "--size", ".1", ".1", ".1")
    assert added.returncode == 0, added.stderr
    assert "crate: box" in added.stdout and "center 0.3 -0.2 0.05" in added.stdout
    cli(service, "add", "sphere", "--center", "0", "0.3", "0.1", "--radius", "0.05")
    listed = json.loads(cli(service, "--json").stdout)
    assert [o["name"] for o in listed["obstacles"]] == ["crate", "obstacle[1]"] and listed["keep_out"] == []
    file = tmp_path / "table.yaml"
    file.write_text("- {name: bin, type: capsule, from: [0.2, 0.2, 0], to: [0.2, 0.2, 0.1], radius: 0.03}\n")
    assert cli(service, "set", str(file)).returncode == 0
    with ArmClient(service.socket) as client:
        assert [o["name"] for o in client.obstacles()["obstacles"]] == ["bin"]
    again = cli(service, "set", "-", stdin=json.dumps(listed))  # what --json printed goes back in
    assert again.returncode == 0 and "obstacle[1]: sphere" in again.stdout
    bad = cli(service, "add", "sphere", "--center", "0", "0", "0", "--radius", "-1")
    assert bad.returncode == 2 and "obstacles[2].radius: must be positive" in bad.stderr
    not_finite = cli(service, "set", "-", stdin="- {type: sphere, center: [.nan, 0, 0], radius: 0.1}\n")
    assert not_finite.returncode == 2 and "not a shape the service can be sent" in not_finite.stderr
    cleared = cli(service, "clear")
    assert cleared.returncode == 0 and "run-time obstacles (version" in cleared.stdout
    with ArmClient(service.socket) as client:
        assert client.obstacles()["obstacles"] == []
