"""The offline verbs fk and check, called through the CLI's entry point."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from armd import load_arm
from armd.cli.main import VERBS, main


def test_fk_json_gives_position_rotation_and_rpy(capsys):
    assert main(["fk", "0", "-0.5", "0.3", "0", "0.4", "0", "--json", "--config", "wx250s"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = load_arm("wx250s").fk([0, -0.5, 0.3, 0, 0.4, 0])
    assert np.allclose(out["position"], expected[:3, 3])
    assert np.allclose(out["rotation"], expected[:3, :3])
    assert len(out["rpy"]) == 3


def test_fk_in_degrees_equals_radians(capsys):
    main(["fk", "10", "20", "30", "40", "--deg", "--json", "--config", "openmanipulator_x"])
    in_degrees = json.loads(capsys.readouterr().out)
    main(["fk", *(str(math.radians(a)) for a in (10, 20, 30, 40)), "--json", "--config", "openmanipulator_x"])
    assert np.allclose(json.loads(capsys.readouterr().out)["position"], in_degrees["position"])


def test_fk_with_the_wrong_number_of_angles_is_a_usage_error(capsys):
    assert main(["fk", "0", "0", "--config", "wx250s"]) == 2
    assert "wx250s has 6 joints, got 2 angles" in capsys.readouterr().err


def test_fk_refuses_nan():
    with pytest.raises(SystemExit) as exc:
        main(["fk", "nan", "0", "0", "0", "--config", "openmanipulator_x"])
    assert exc.value.code == 2


def test_check_prints_a_summary(capsys):
    assert main(["check", "openmanipulator_x"]) == 0
    out = capsys.readouterr().out
    assert "4 DOF" in out and "joint1" in out


def test_check_reports_every_problem_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\njoints: []\nrest: {}\nbogus: 1\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:4:1" in err and "problem(s) found" in err


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_every_verb_has_help(verb, capsys):
    with pytest.raises(SystemExit) as exc:
        main([verb, "--help"])
    assert exc.value.code == 0
    assert "usage: armd" in capsys.readouterr().out


def test_check_says_which_loop_rates_each_baud_rate_carries(capsys):
    assert main(["check", "wx250s"]) == 0
    out = capsys.readouterr().out
    assert "control loop at 100 Hz" in out
    lines = {line.split("baud")[0].strip(): line for line in out.splitlines() if " baud: up to " in line}
    assert "too slow" in lines["57600"] and "ok" in lines["1000000"] and "configured" in lines["1000000"]
    assert "cannot open" in lines["4500000"]
