"""The IK choices of `armd ik`: --plane, --prefer, and the comfortable ranges in its report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from armd import load_arm
from armd.cli.main import main
from armd.cli.offline import PREFER_CHOICES
from armd.spec import PREFER_CHOICES as SPEC_PREFER_CHOICES


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_cli_offers_the_preferences_the_solver_takes() -> None:
    assert PREFER_CHOICES == SPEC_PREFER_CHOICES


def test_ik_plane_arm_puts_the_wrist_in_the_arm_s_plane(capsys: pytest.CaptureFixture[str]) -> None:
    twisted = ["--seed", "0", "0", "0.5", "1.4", "0.7", "0"]
    code, out, _ = run(capsys, "ik", "0", "0.3", "0.1", "--plane", "arm", *twisted, "--json", "--config", "wx250s")
    result = json.loads(out)
    assert code == 0 and result["success"] and result["plane_error"] <= 1e-4
    wrist = load_arm("wx250s").joint_frames(result["q"])[5, :3, 3]
    assert abs(wrist[0]) <= 1e-4  # the plane through the base axis and a target on the y axis is x = 0


def test_ik_with_an_impossible_plane_exits_3_and_says_so(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "ik", "0.3", "0", "0.2", "--plane", "0", "0", "1", "0", "0", "0.9", "--config", "wx250s")
    assert code == 3 and "plane not met" in out


def test_a_plane_of_three_numbers_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["ik", "0.3", "0", "0.2", "--plane", "0", "0", "1", "--config", "wx250s"])
    assert caught.value.code == 2
    assert "--plane: give arm, none, or six numbers" in capsys.readouterr().err


def test_ik_prefer_known_answers_as_the_python_api(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "ik", "0.3", "0", "0.1", "--prefer", "known", "--json", "--config", "wx250s")
    expected = load_arm("wx250s").ik([0.3, 0.0, 0.1], prefer="known")
    assert code == 0 and np.allclose(json.loads(out)["q"], expected.q)


def test_ik_json_names_the_uncomfortable_joints(capsys: pytest.CaptureFixture[str]) -> None:
    # Straight above the base: met only with the wrist bent past its comfortable range (lower, at 0.1 m,
    # only poses in contact with the waist meet it).
    code, out, _ = run(capsys, "ik", "0", "0", "0.15", "--json", "--config", "wx250s")
    result = json.loads(out)
    expected = load_arm("wx250s").ik([0.0, 0.0, 0.15])
    assert code == 0 and result["success"]
    assert result["comfortable"] is False and result["uncomfortable"] == list(expected.uncomfortable) != []
