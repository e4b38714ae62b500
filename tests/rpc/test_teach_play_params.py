"""The params of teach, set_pose, delete_pose, play, servo and a relative reach: each refusal names its param."""

from __future__ import annotations

import pytest

from armd.rpc import params as P

NAMES = ("a", "b")
REVOLUTE = (True, True)
GOOD = "# armd recording 1\nt [s],a [rad],b [rad]\n0,0,0\n1,0.1,0.2\n"

CASES = {
    "teach joints not a list": (lambda: P.teach_params({"joints": "a"}), "joints"),
    "teach joints empty": (lambda: P.teach_params({"joints": []}), "joints"),
    "set_pose without a name": (lambda: P.set_pose_params({"q": [0, 0]}, 2), "name"),
    "set_pose q too short": (lambda: P.set_pose_params({"name": "x", "q": [0]}, 2), "q"),
    "delete_pose unknown param": (lambda: P.pose_name_params("delete_pose", {"name": "x", "y": 1}), "y"),
    "play no recording": (lambda: P.play_params({}, NAMES, REVOLUTE), "recording"),
    "play other joints": (lambda: P.play_params({"recording": GOOD.replace("b [rad]", "c [rad]")}, NAMES, REVOLUTE),
                          "recording"),
    "play too fast": (lambda: P.play_params({"recording": GOOD, "speed": 11}, NAMES, REVOLUTE), "speed"),
    "play half a loop": (lambda: P.play_params({"recording": GOOD, "loop": 1.5}, NAMES, REVOLUTE), "loop"),
    "servo with q and position": (lambda: P.servo_params({"q": [0, 0], "position": [0, 0, 0]}, 2), "q"),
    "servo with neither": (lambda: P.servo_params({}, 2), "q"),
    "servo rpy with q": (lambda: P.servo_params({"q": [0, 0], "rpy": [0, 0, 0]}, 2), "rpy"),
    "reach relative to the world": (lambda: P.reach_params({"position": [0, 0, 0], "relative": "world"}), "relative"),
}


@pytest.mark.parametrize("case", list(CASES.values()), ids=list(CASES))
def test_bad_params_are_refused_naming_the_param(case) -> None:
    call, param = case
    with pytest.raises(P.ParamError) as error:
        call()
    assert error.value.param == param


def test_good_params_are_read_as_typed_values() -> None:
    played = P.play_params({"recording": GOOD, "speed": 0.5, "loop": 3}, NAMES, REVOLUTE)
    assert (played.speed, played.loops, played.wait) == (0.5, 3, True)
    assert played.recording.q.shape == (2, 2)
    assert P.teach_params({"joints": ["b"]}) == ("b",)
    assert P.teach_params(None) is None
    assert P.reach_params({"position": [0, 0, 0.01], "relative": "tool"}).relative == "tool"
    assert P.servo_params({"position": [0.1, 0, 0.2], "rpy": [0, 0, 0]}, 2).target.rotation.shape == (3, 3)
