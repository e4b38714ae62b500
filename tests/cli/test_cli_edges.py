"""The rough edges a new user hits on the command line: units, negative angles, pipes, versions, URDFs."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import armd
from armd import load_arm
from armd.cli.main import main
from tests.support.service_process import REPO, START_TIMEOUT_S, environment

UR5 = REPO / "tests" / "support" / "urdf" / "ur5.urdf"


def run_armd(*argv: str, stdout: int | None = subprocess.PIPE, env: dict[str, str] | None = None):
    """`python -m armd ARGV` in a fresh interpreter."""
    return subprocess.run(
        [sys.executable, "-m", "armd", *argv],
        cwd=REPO, env=environment(env), stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip


# -- 7: negative angles with a unit are values, not options -----------------------------------


def test_fk_takes_negative_angles_in_degrees(capsys):
    assert main(["fk", "0", "-20deg", "30deg", "0", "45deg", "0", "--json", "--config", "wx250s"]) == 0
    expected = load_arm("wx250s").fk(np.radians([0, -20, 30, 0, 45, 0]))
    assert np.allclose(json.loads(capsys.readouterr().out)["position"], expected[:3, 3])


def test_rpy_takes_negative_angles_in_degrees_and_exponents(capsys):
    assert main(["ik", "0.3", "0", "0.2", "--rpy", "0", "-90deg", "-1e-9", "--json", "--config", "wx250s"]) in (0, 3)
    assert "q" in json.loads(capsys.readouterr().out)


# -- 5: fk outside the limits warns (text) and flags (--json) ---------------------------------


def test_fk_outside_the_limits_warns_in_both_units(capsys):
    assert main(["fk", "0", "200deg", "0", "0", "0", "0", "--config", "wx250s"]) == 0
    err = capsys.readouterr().err
    assert "warning: shoulder at 3.49066 rad = 200deg is outside its limits -1.88496..1.98968 rad = -108..114deg" in err


def test_fk_json_flags_the_joints_outside_the_limits(capsys):
    main(["fk", "0", "200deg", "0", "0", "0", "0", "--json", "--config", "wx250s"])
    flagged = json.loads(capsys.readouterr().out)["outside_limits"]
    assert [entry["joint"] for entry in flagged] == ["shoulder"]
    assert flagged[0]["value"] == pytest.approx(math.radians(200))
    main(["fk", "0", "0", "0", "0", "0", "0", "--json", "--config", "wx250s"])
    assert json.loads(capsys.readouterr().out)["outside_limits"] == []


def test_fk_within_the_limits_says_nothing_on_stderr(capsys):
    main(["fk", "0", "0", "0", "0", "0", "0", "--config", "wx250s"])
    assert capsys.readouterr().err == ""


# -- 8: a reader that goes away ends the output quietly ---------------------------------------


@pytest.mark.parametrize("argv", [("check", "wx250s"), ("fk", "0", "0", "0", "0", "--config", "openmanipulator_x")])
def test_a_closed_pipe_on_stdout_is_no_traceback(argv):
    reader, writer = os.pipe()
    os.close(reader)  # the reader is gone before the first byte: as `| head -0` would
    try:
        done = run_armd(*argv, stdout=writer)
    finally:
        os.close(writer)
    assert "Traceback" not in done.stderr and "BrokenPipeError" not in done.stderr, done.stderr
    assert done.returncode == 1


# -- 10: a URDF where a config is expected ----------------------------------------------------


def test_a_urdf_config_says_to_convert_it(capsys):
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--config", str(UR5)]) == 2
    err = capsys.readouterr().err
    assert "is a URDF, not an armd config" in err and "armd urdf2yaml" in err and "base=" in err
    assert "YAML" not in err


def test_serve_with_a_urdf_config_says_to_convert_it(capsys):
    assert main(["serve", "--config", str(UR5)]) == 2
    err = capsys.readouterr().err
    assert "is a URDF, not an armd config" in err and "Traceback" not in err


# -- 11: --version, check's default config, the package's names --------------------------------


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"armd {armd.__version__}"


def test_check_without_a_config_falls_back_like_every_verb(capsys, monkeypatch):
    monkeypatch.setenv("ARMD_CONFIG", "openmanipulator_x")
    assert main(["check"]) == 0
    assert capsys.readouterr().out.startswith("openmanipulator_x: 4 DOF")
    assert main(["check", "--config", "wx250s"]) == 0
    assert capsys.readouterr().out.startswith("wx250s: 6 DOF")


def test_check_refuses_two_configs(capsys):
    assert main(["check", "wx250s", "--config", "openmanipulator_x"]) == 2
    assert "not both" in capsys.readouterr().err


def test_import_armd_exports_only_its_public_names():
    code = textwrap.dedent(
        """
        import types, armd
        print(sorted(n for n, v in vars(armd).items() if not n.startswith("_") and not isinstance(v, types.ModuleType)))
        """
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=environment(), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.replace("'", '"')) == []
    assert sorted(armd.__all__) == ["Arm", "load_arm", "matrix_to_rpy", "rpy_to_matrix"]


# -- 2: the scipy method's import is not counted in its time limit ------------------------------

SLOW_SCIPY = """
import importlib.abc, sys, time

class SlowImport(importlib.abc.MetaPathFinder):
    '''Makes importing scipy.optimize take longer than the whole ik.time_limit, as a cold disk can.'''

    def find_spec(self, name, path=None, target=None):
        if name == "scipy.optimize":
            time.sleep(1.5)
        return None

sys.meta_path.insert(0, SlowImport())
from armd.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_scipy_solves_a_reachable_target_however_slow_its_import():
    target = load_arm("wx250s").fk([0.3, 0.2, 0.1, 0.0, 0.4, 0.0])[:3, 3]
    argv = ["ik", *map(str, target), "--method", "scipy", "--json", "--config", "wx250s"]
    done = subprocess.run(
        [sys.executable, "-c", SLOW_SCIPY, *argv],
        cwd=REPO, env=environment(), capture_output=True, text=True, timeout=START_TIMEOUT_S,
    )  # fmt: skip
    result = json.loads(done.stdout)
    assert (done.returncode, result["success"], result["timed_out"]) == (0, True, False), done.stderr


def test_ik_says_when_the_time_limit_cut_it_short(tmp_path, capsys):
    config = tmp_path / "slow.yaml"
    config.write_text((REPO / "config" / "wx250s.yaml").read_text() + "ik: {time_limit: 1e-9}\n")
    assert main(["ik", "5", "0", "0", "--config", str(config)]) == 3
    assert "timed out: the solve was cut short by ik.time_limit (1e-09 s)" in capsys.readouterr().out
    main(["ik", "5", "0", "0", "--config", str(config), "--json"])
    assert json.loads(capsys.readouterr().out)["timed_out"] is True
