"""`armd check` refuses what `armd serve` refuses: the HAL's servo range check is part of check's validation."""

from __future__ import annotations

import subprocess
import sys

import pytest

from armd.cli.main import main
from armd.description.yaml_reader import load_spec
from armd.errors import ConfigError
from armd.hal.servo_setup import build_plans
from tests.support.service_process import REPO, START_TIMEOUT_S, environment

OM_X = (REPO / "config" / "openmanipulator_x.yaml").read_text()
SERVO = "servo: {id: 11, model: XM430-W350}"
OFFSET = "servo: {id: 11, model: XM430-W350, offset: 30deg}"
EXPECTED = "joints[0] (joint1): servo 11: range -180.0..180.0 deg maps to ticks 341..4437, outside the servo's 0..4095"


@pytest.fixture
def off_the_dial(tmp_path):
    """OpenMANIPULATOR-X with joint1's servo offset by 30°: ±180° no longer fits in 0..4095 ticks."""
    assert SERVO in OM_X
    path = tmp_path / "offset.yaml"
    path.write_text(OM_X.replace(SERVO, OFFSET))
    return path


def test_check_refuses_a_range_outside_the_servo_ticks(off_the_dial, capsys):
    assert main(["check", str(off_the_dial)]) == 2
    err = capsys.readouterr().err
    assert EXPECTED in err and "1 problem(s) found" in err


def test_the_hal_refuses_it_with_the_same_words(off_the_dial):
    with pytest.raises(ConfigError) as exc:
        build_plans(load_spec(off_the_dial))
    assert EXPECTED in str(exc.value)


def test_serve_refuses_it_before_opening_any_port(off_the_dial, tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "armd", "serve", "--config", str(off_the_dial), "--port", str(tmp_path / "no-such-tty"),
         "--socket", str(tmp_path / "armd.sock")],
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip
    assert done.returncode != 0 and EXPECTED in done.stderr, done.stderr


def test_check_still_passes_a_config_without_servos(tmp_path, capsys):
    path = tmp_path / "kinematic.yaml"
    head, _, tail = OM_X.partition("gripper:")
    kinematic = head + tail[tail.index("\n\n"):]
    path.write_text("\n".join(line for line in kinematic.splitlines() if "servo:" not in line) + "\n")
    assert main(["check", str(path)]) == 0
    assert "none (fk/ik only)" in capsys.readouterr().out
