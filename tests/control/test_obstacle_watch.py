"""Run-time obstacles in the controller: new motions are checked against them, running ones braked before contact."""

from __future__ import annotations

import numpy as np
import pytest

from armd import load_arm
from armd.collision.model import CollisionModel
from armd.control.controller import Controller
from armd.control.obstacle_watch import ObstacleWatch
from armd.errors import CollisionError
from armd.motion.profile import full_acceleration
from armd.spec import BoxSpec, ObstacleSpec, Origin, SphereSpec
from tests.support.fake_bus import FakeBus, FakeClock
from tests.support.stepped import stepped_controller

ARM = load_arm("wx250s")
REST = np.array(ARM.rest)
PERIOD = 1.0 / ARM.spec.controller.rate_hz
SWING = np.array([1.0, 0, 0, 0, 0, 0])  # the waist turns the tool through a quarter circle
MAX_CYCLES = 2000  # far more periods than any motion here lasts


def make() -> tuple[Controller, FakeBus, FakeClock]:
    return stepped_controller(ARM, REST)


def cycle(controller: Controller, clock: FakeClock, count: int = 1) -> None:
    for _ in range(count):
        clock.advance(PERIOD)
        controller.step()


def box_at(q: np.ndarray, name: str = "crate", edge: float = 0.06) -> ObstacleSpec:
    """A cube centred on the tool position at joint angles q."""
    return ObstacleSpec(name, BoxSpec(size=(edge,) * 3, origin=Origin(xyz=tuple(ARM.fk(q)[:3, 3]))))


def bag_beside(q: np.ndarray) -> ObstacleSpec:
    """A ball 3 cm to the +y side of the tool at q, as big as that: the tool is inside its margin."""
    centre = ARM.fk(q)[:3, 3] + np.array([0.0, 0.03, 0.0])
    return ObstacleSpec("bag", SphereSpec(center=tuple(centre), radius=0.03))


def clearance_to(obstacle: ObstacleSpec, poses: list[np.ndarray]) -> np.ndarray:
    """Each pose's clearance [m] (distance − margin) between the moving bodies and this obstacle alone."""
    return ObstacleWatch(ARM, (obstacle,), 0).model.clearance(np.array(poses)).value


def run_until_holding(controller: Controller, clock: FakeClock) -> None:
    for _ in range(MAX_CYCLES):
        cycle(controller, clock)
        if controller.state().mode == "holding":
            return
    raise AssertionError("the arm did not come to hold")


def test_a_box_set_in_the_way_of_a_running_move_brakes_it_before_contact() -> None:
    controller, bus, clock = make()
    crate = box_at(REST + 0.5 * SWING)
    assert clearance_to(crate, [REST])[0] > 0.0  # it does not touch the arm where it starts
    motion = controller.move_joints(REST + SWING, speed=0.5)
    cycle(controller, clock, 5)
    assert controller.state().mode == "moving"
    written = len(bus.writes)
    changed = controller.set_obstacles((crate,))
    run_until_holding(controller, clock)
    with pytest.raises(CollisionError) as stopped:
        motion.wait(0)
    assert stopped.value.code == -32004
    data = stopped.value.data
    assert data["pair"][1] == "crate" and data["time"] > 0.0 and data["clearance"] < 0.0
    assert len(data["q"]) == ARM.dof and len(data["stopped_at"]) == ARM.dof
    after = bus.writes[written:]
    assert min(clearance_to(crate, after)) >= 0.0  # braked before coming within the margin
    assert abs(after[-1][0] - (REST + SWING)[0]) > 0.1  # well short of the goal
    assert changed.version == 1 and controller.state().obstacles_version == 1


def test_the_brake_is_the_stops_own_within_the_acceleration_limits() -> None:
    controller, bus, clock = make()
    controller.move_joints(REST + SWING, speed=1.0)
    cycle(controller, clock, 10)
    controller.set_obstacles((box_at(REST + 0.6 * SWING),))
    start = len(bus.writes) - 2
    run_until_holding(controller, clock)
    velocity = np.diff(np.array(bus.writes[start:]), axis=0) / PERIOD
    acceleration = np.abs(np.diff(velocity, axis=0)) / PERIOD
    assert np.all(acceleration <= full_acceleration(ARM) * (1 + 1e-6))
    speed = np.abs(velocity[:, 0])
    assert np.all(np.diff(speed[int(np.argmax(speed)) :]) <= 1e-9)  # once braking, it only slows down
    assert speed[-1] == 0.0


def test_an_obstacle_off_the_path_lets_the_move_finish() -> None:
    controller, _bus, clock = make()
    motion = controller.move_joints(REST + SWING, speed=1.0)
    cycle(controller, clock, 3)
    controller.set_obstacles((box_at(REST - SWING, "behind"),))
    run_until_holding(controller, clock)
    assert motion.wait(0).q == pytest.approx(REST + SWING)


def test_a_motion_planned_after_the_set_is_refused_before_it_starts() -> None:
    controller, bus, clock = make()
    controller.set_obstacles((box_at(REST + 0.5 * SWING),))
    written = len(bus.writes)
    with pytest.raises(CollisionError) as refused:
        controller.move_joints(REST + SWING)
    assert refused.value.data["pair"][1] == "crate" and "nothing moved" in str(refused.value)
    cycle(controller, clock, 5)
    assert all(np.allclose(w, REST) for w in bus.writes[written:])


def test_an_arm_inside_a_new_obstacle_may_move_out_but_not_further_in() -> None:
    controller, _bus, clock = make()
    around = bag_beside(REST)
    assert clearance_to(around, [REST])[0] < 0.0
    controller.set_obstacles((around,))
    with pytest.raises(CollisionError):
        controller.move_joints(REST + 0.3 * SWING)  # towards +y: deeper into it
    away = controller.move_joints(REST - 0.5 * SWING)
    run_until_holding(controller, clock)
    assert away.wait(0).q == pytest.approx(REST - 0.5 * SWING)


def test_a_move_out_of_an_obstacle_set_around_the_running_arm_is_not_stopped() -> None:
    controller, bus, clock = make()
    motion = controller.move_joints(REST - 0.5 * SWING, speed=0.5)
    cycle(controller, clock, 3)
    controller.set_obstacles((bag_beside(bus.writes[-1]),))
    run_until_holding(controller, clock)
    assert motion.wait(0).q == pytest.approx(REST - 0.5 * SWING)


def test_clearing_the_obstacles_lets_the_move_through() -> None:
    controller, _bus, clock = make()
    controller.set_obstacles((box_at(REST + 0.5 * SWING),))
    cleared = controller.set_obstacles(())
    assert cleared.version == 2 and cleared.obstacles == () and cleared.watch is None
    motion = controller.move_joints(REST + SWING, speed=1.0)
    run_until_holding(controller, clock)
    assert motion.wait(0).q == pytest.approx(REST + SWING)


def test_the_watch_checks_only_the_moving_bodies_against_the_run_time_obstacles() -> None:
    crate = box_at(REST + 0.5 * SWING)
    watch = ObstacleWatch(ARM, (crate,), 3)
    configured = CollisionModel(ARM.spec)
    assert {b for _, b in watch.model.pairs} == {"crate"}
    assert {a for a, _ in watch.model.pairs} <= set(configured.body_names) - {ARM.spec.base}
    assert watch.version == 3


def test_the_broad_phase_never_passes_over_a_pose_within_the_margin() -> None:
    rng = np.random.default_rng(12)
    poses = rng.uniform(ARM.lower, ARM.upper, size=(400, ARM.dof))
    for centre in rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.5], size=(6, 3)):
        ball = ObstacleSpec("ball", SphereSpec(center=tuple(centre), radius=0.05))
        box = ObstacleSpec("box", BoxSpec(size=(0.1, 0.05, 0.2), origin=Origin(xyz=tuple(centre), rpy=(0.3, 0, 1))))
        watch = ObstacleWatch(ARM, (ball, box), 1)
        inside = watch.model.clearance(poses).value < 0.0
        assert inside.any() and not inside.all()  # the case is a real test of both answers
        assert np.all(watch._near(poses)[inside])
