"""End to end in a real browser: `armd serve --sim --http` and the page in headless Chromium.

The page must draw the pose the daemon's FK computes and the run-time obstacles, move the arm
from its reach form, stop a running move with STOP, latch an emergency stop on a long press, and
show a servo's fault in the fault panel and clear it from there.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from armd.arm import load_arm
from armd.description.yaml_reader import bundled_dir
from tests.support.browser import chromium, page_url
from tests.support.service_process import (
    REPO,
    START_TIMEOUT_S,
    Service,
    SimBus,
    environment,
    running_service,
    sim_bus,
    wait_for,
)

CONFIG = "wx250s"
CONFIG_PATH = bundled_dir() / f"{CONFIG}.yaml"
FK_TOLERANCE = 1e-9
MAX_MEASURED_ERROR_M = 0.002
SLOW = 0.15  # a speed fraction that makes a long move last long enough to interrupt
WAIT_MS = START_TIMEOUT_S * 1000
SCREENSHOT_ENV = "ARMD_SCREENSHOT"  # where to keep the screenshot (the README's), besides the test's own
CRATE = {"name": "crate", "type": "box", "center": [0.2, -0.25, 0.05], "size": [0.08, 0.08, 0.1], "rpy": [0, 0, 0.4]}


@pytest.fixture(scope="module")
def bus() -> Iterator[SimBus]:
    """The simulated bus in a process of its own, so that a test can inject a servo fault."""
    with sim_bus(CONFIG_PATH) as simulated:
        yield simulated


@pytest.fixture(scope="module")
def service(bus: SimBus) -> Iterator[Service]:
    with running_service("--config", str(CONFIG_PATH), "--port", bus.device, "--http", "127.0.0.1:0") as running:
        yield running


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with chromium() as launched:
        yield launched


@pytest.fixture(scope="module")
def page(browser: Any, service: Service) -> Iterator[Any]:
    """The page, loaded once, subscribed and drawing (one page for the module keeps the tests quick);
    fails the module's last test on any script error."""
    errors: list[str] = []
    sent: list[str] = []
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.on("websocket", lambda ws: ws.on("framesent", lambda payload: sent.append(payload)))
    page.sent_frames = sent
    page.goto(page_url(service))
    wait_in_page(page, "window.armd && window.armd.ready && window.armd.view.drawnTool !== null")
    yield page
    page.close()
    assert errors == []


@pytest.fixture(autouse=True)
def no_fault_left(request: pytest.FixtureRequest) -> None:
    """Each test that uses the shared service starts with no fault latched (one test's fault is not the next's)."""
    if "service" not in request.fixturenames:
        return
    service = request.getfixturevalue("service")
    with service.client() as client:
        if client.state()["faults"]:
            client.clear_faults()


def drawn(page: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """The joint angles the view last drew, the tool position it drew, and how many frames it has drawn."""
    q, tool, frames = page.evaluate("[armd.view.drawnQ, armd.view.drawnTool, armd.view.frames]")
    return np.array(q), np.array(tool), frames


def wait_in_page(page: Any, expression: str) -> None:
    """Poll an expression in the page until it is true (from outside: the page's CSP forbids eval in it)."""
    wait_for(lambda: page.evaluate(expression), what=expression)


def test_the_page_draws_the_pose_of_the_daemons_fk(page: Any, service: Service) -> None:
    arm = load_arm(CONFIG)
    q, tool, _ = drawn(page)
    assert np.allclose(tool, arm.fk(q)[:3, 3], atol=FK_TOLERANCE, rtol=0)
    shapes = sum(len(body) for body in arm.spec.collision.shapes.values()) + len(arm.spec.workspace.keep_out)
    assert shapes > 0 and page.evaluate("armd.view.draw(), armd.view.shapesDrawn") == shapes
    subscriptions = [json.loads(frame) for frame in page.sent_frames if '"subscribe"' in frame]
    assert subscriptions and subscriptions[0]["params"]["rate_hz"] >= 30


def test_obstacles_set_over_the_socket_appear_in_the_scene(page: Any, service: Service, tmp_path: Path) -> None:
    """Also takes the README's screenshot (with ARMD_SCREENSHOT=docs/web-page.png), a box on the table in it."""
    config_shapes = page.evaluate("armd.view.shapesDrawn")
    with service.client() as client:
        listed = client.set_obstacles([CRATE])
    try:
        wait_in_page(page, "armd.view.obstaclesDrawn.includes('crate')")
        assert page.evaluate("armd.view.obstacles") == listed["obstacles"]  # as the service lists it
        assert page.evaluate("armd.view.draw(), armd.view.shapesDrawn") == config_shapes  # drawn apart from those
        for path in filter(None, [tmp_path / "page.png", os.environ.get(SCREENSHOT_ENV)]):
            page.screenshot(path=str(path))
            assert Path(path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        with service.client() as client:
            client.set_obstacles([])
    wait_in_page(page, "armd.view.obstaclesDrawn.length === 0")  # a change is picked up from the state stream


def test_a_state_with_an_unread_joint_keeps_the_last_drawn_pose(page: Any) -> None:
    # One turn of the page's script, so that no notification comes in between.
    before, after, text = page.evaluate(
        """() => {
            armd.view.draw();
            const before = [armd.view.drawnQ, armd.view.drawnTool];
            armd.showState({...armd.state, q: armd.state.q.map((v, i) => (i ? v : null)), tool_position: null});
            armd.view.draw();
            return [before, [armd.view.drawnQ, armd.view.drawnTool], document.getElementById("tool").textContent];
        }"""
    )
    assert after == before
    assert "unknown" in text


def test_a_joint_slider_previews_the_pose_without_moving_the_arm(page: Any, service: Service) -> None:
    arm = load_arm(CONFIG)
    with service.client() as client:
        q_before = client.state()["q"]
    preview = page.evaluate(
        """() => {
            const slider = document.getElementById("joint-0");
            slider.value = Number(slider.value) + 0.5;
            slider.dispatchEvent(new Event("input"));
            return armd.view.previewQ;
        }"""
    )
    assert preview[0] == pytest.approx(q_before[0] + 0.5, abs=1e-6)
    page.click("#joints-reset")
    assert page.evaluate("armd.view.previewQ") is None
    with service.client() as client:
        assert np.allclose(client.state()["q"], q_before, atol=0.01)  # nothing moved
    assert np.all(np.array(preview) <= arm.upper) and np.all(np.array(preview) >= arm.lower)


def test_a_reach_from_the_form_moves_the_arm_and_the_view(page: Any, service: Service) -> None:
    arm = load_arm(CONFIG)
    rest = np.array(arm.rest)
    target = arm.fk(rest + np.array([0.3, 0.2, -0.2, 0.0, 0.1, 0.0]))[:3, 3]
    _, _, frames_before = drawn(page)
    for name, value in zip("xyz", target, strict=True):
        page.fill(f"#reach-form [name={name}]", repr(float(value)))
    page.fill("#reach-form [name=speed]", "1")
    page.click("#reach-form button[type=submit]")
    wait_in_page(page, "document.getElementById('message').textContent.startsWith('reach: ')")
    assert page.text_content("#message") == "reach: done"
    with service.client() as client:
        state = client.state()
    assert np.allclose(state["tool_position"], target, atol=MAX_MEASURED_ERROR_M)
    wait_in_page(page, f"armd.view.drawnQ.every((v, i) => v === {json.dumps(state['q'])}[i])")
    q, tool, frames_after = drawn(page)
    assert frames_after > frames_before
    assert np.allclose(tool, arm.fk(q)[:3, 3], atol=FK_TOLERANCE, rtol=0)
    assert np.allclose(tool, state["tool_position"], atol=FK_TOLERANCE, rtol=0)  # the daemon's own FK of that q
    assert np.allclose(tool, target, atol=MAX_MEASURED_ERROR_M)


def test_a_pose_saved_on_the_page_is_named_in_the_service_and_gone_back_to(page: Any, service: Service) -> None:
    arm = load_arm(CONFIG)
    with service.client() as client:
        client.move_joints(list(np.array(arm.rest) + np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])))
        saved_at = np.array(client.state()["q"])
    page.fill("#pose-name", "by_the_page")
    page.click("#pose-save")
    wait_in_page(page, "[...document.getElementById('poses').options].some((o) => o.value === 'by_the_page')")
    with service.client() as client:
        assert np.allclose(client.poses()["poses"]["by_the_page"], saved_at, atol=0.002)  # measured again: a tick or so
        client.home()
    page.select_option("#poses", "by_the_page")
    page.click("#pose-go")
    wait_in_page(page, "document.getElementById('message').textContent === 'go to by_the_page: done'")
    with service.client() as client:
        assert np.allclose(client.state()["q"], saved_at, atol=0.01)


def test_stop_stops_a_running_move(page: Any, service: Service) -> None:
    arm = load_arm(CONFIG)
    far = [*(np.array(arm.rest[:1]) + 1.0), *arm.rest[1:]]
    with service.client() as client:
        client.home(speed=1.0)
        assert client.move_joints(far, speed=SLOW, wait=False) == {"started": True}
        wait_for(lambda: client.state()["moving"], what="the move to start")
        page.click("#stop")
        wait_for(lambda: client.state()["state"] == "holding", what="the arm to hold")
        state = client.state()
    assert abs(state["q"][0] - far[0]) > 0.05  # it stopped short of the goal
    assert state["faults"] == []  # a short press is a plain stop


def test_a_long_press_latches_an_estop_that_the_fault_panel_shows_and_clears(page: Any, service: Service) -> None:
    page.hover("#stop")
    page.mouse.down()
    page.wait_for_selector("#faults li.fault", timeout=WAIT_MS)
    page.mouse.up()
    assert "estop" in page.text_content("#faults")
    with service.client() as client:
        assert [fault["reason"] for fault in client.state()["faults"]] == ["estop"]
        page.click("#clear-faults")
        page.wait_for_selector("#faults li.none", timeout=WAIT_MS)
        assert client.state()["faults"] == []


def test_a_servo_fault_appears_in_the_fault_panel_and_clears(page: Any, service: Service, bus: SimBus) -> None:
    servo_id = load_arm(CONFIG).spec.joints[0].servos[0].id
    assert bus.command(f"fault {servo_id} hardware_error 0x20").startswith("ok")
    page.wait_for_selector("#faults li.fault", timeout=WAIT_MS)
    shown = page.text_content("#faults")
    assert "hardware_error" in shown and f"(servo {servo_id})" in shown
    assert page.eval_on_selector("#faults-panel", "panel => panel.classList.contains('latched')")
    assert bus.command(f"clear {servo_id}").startswith("ok")
    page.click("#clear-faults")
    page.wait_for_selector("#faults li.none", timeout=WAIT_MS)
    with service.client() as client:
        assert client.state()["faults"] == []


def test_serve_refuses_a_non_loopback_bind_until_a_token_exists(tmp_path: Path) -> None:
    env = {"STATE_DIRECTORY": str(tmp_path / "state")}
    refused = subprocess.run(
        [sys.executable, "-m", "armd", "serve", "--sim", "--http", "0.0.0.0:0", "--socket", str(tmp_path / "s.sock")],
        cwd=REPO, env=environment(env), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip
    assert refused.returncode == 2 and "armd http-token" in refused.stderr
    assert not (tmp_path / "state").exists()  # serve never makes a token
    made = subprocess.run(
        [sys.executable, "-m", "armd", "http-token"],
        cwd=REPO, env=environment(env), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip
    token = made.stdout.strip()
    assert made.returncode == 0 and token
    with running_service("--sim", "--http", "0.0.0.0:0", env=env) as service:
        url = page_url(service).replace("0.0.0.0", "127.0.0.1").replace("http://", "ws://") + "rpc"
        with pytest.raises(InvalidStatus):
            connect(url, additional_headers={"Authorization": "Bearer wrong"}, open_timeout=START_TIMEOUT_S)
        with connect(url, additional_headers={"Authorization": f"Bearer {token}"}, open_timeout=START_TIMEOUT_S) as ws:
            ws.send(json.dumps({"jsonrpc": "2.0", "method": "state", "id": 1}))
            assert "result" in json.loads(ws.recv(timeout=START_TIMEOUT_S))
