"""The config's ``controller:`` section: defaults, every key read, and an error naming the place for each bad value."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from armd.description.yaml_reader import bundled_dir, load_spec
from armd.errors import ConfigError
from armd.spec import ControllerSpec


def with_controller(tmp_path: Path, section: str) -> Path:
    """The bundled wx250s config with a ``controller:`` section appended."""
    text = (bundled_dir() / "wx250s.yaml").read_text(encoding="utf-8")
    path = tmp_path / "arm.yaml"
    path.write_text(text + "\ncontroller:\n" + section, encoding="utf-8")
    return path


def test_bundled_arms_get_the_default_settings() -> None:
    assert load_spec(bundled_dir() / "wx250s.yaml").controller == ControllerSpec()


def test_every_key_is_read(tmp_path: Path) -> None:
    section = """\
  rate_hz: 50
  missing_cycles: 3
  temperature_limit: 60
  voltage_min: 10.5
  voltage_max: 13
  following_error: 10deg
  following_time: 0.25
  fault_policy: torque_off
  torque_explicit: true
  idle_timeout: 600
  speed: 0.25
  settle_tolerance: 0.02
  settle_timeout: 2
"""
    settings = load_spec(with_controller(tmp_path, section)).controller
    assert settings == ControllerSpec(
        rate_hz=50.0,
        missing_cycles=3,
        temperature_limit=60.0,
        voltage_min=10.5,
        voltage_max=13.0,
        following_error=math.radians(10),
        following_time=0.25,
        fault_policy="torque_off",
        torque_explicit=True,
        idle_timeout=600.0,
        speed=0.25,
        settle_tolerance=0.02,
        settle_timeout=2.0,
    )


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ("  rate_hz: 0\n", "controller.rate_hz: must be positive (got 0)"),
        ("  missing_cycles: 0\n", "controller.missing_cycles: must be at least 1 (got 0)"),
        ("  missing_cycles: 2.5\n", "controller.missing_cycles: must be an integer"),
        ("  fault_policy: drop\n", "controller.fault_policy: unknown value 'drop'"),
        ("  torque_explicit: 1\n", "controller.torque_explicit: must be true or false"),
        ("  speed: 1.5\n", "controller.speed: must be at most 1"),
        ("  speed: -0.5\n", "controller.speed: must be positive (got -0.5)"),
        ("  idle_timeout: .nan\n", "controller.idle_timeout: must be finite"),
        ("  voltage_min: 12\n  voltage_max: 11\n", "controller.voltage_max: must exceed voltage_min (12)"),
        ("  following_time: 1deg\n", "controller.following_time: must be a number; a 'deg' suffix"),
        ("  rate: 100\n", "controller.rate: unknown key (did you mean 'rate_hz'?)"),
    ],
)
def test_bad_values_are_named_with_their_place(tmp_path: Path, section: str, message: str) -> None:
    path = with_controller(tmp_path, section)
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    key = message.split(":")[0].removeprefix("controller.")
    lines = path.read_text(encoding="utf-8").splitlines()
    line = next(n for n, text in enumerate(lines, 1) if text.startswith(f"  {key}:"))
    assert any(p.startswith(f"{path}:{line}:") and message in p for p in caught.value.problems), caught.value.problems
