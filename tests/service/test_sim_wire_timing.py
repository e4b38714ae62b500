"""``--sim`` starts a simulated bus that takes the wire's time; ``--sim-fast`` one that answers at once."""

from __future__ import annotations

import pytest

from armd import load_arm
from armd.cli.main import build_parser
from armd.service import daemon
from armd.sim import process


class Started(Exception):
    """Raised by the stand-in for start_sim_bus, carrying the wire timing it was asked for."""


def record_start(spec: object, *, wire_timing: bool = False, **options: object) -> None:
    """Stand-in for start_sim_bus: say how the bus would have been started, start nothing."""
    raise Started(wire_timing)


@pytest.mark.parametrize(("sim_fast", "wire_timing"), [(False, True), (True, False)])
def test_the_simulated_service_bus_takes_wire_time_unless_sim_fast(
        monkeypatch: pytest.MonkeyPatch, sim_fast: bool, wire_timing: bool) -> None:
    monkeypatch.setattr(process, "start_sim_bus", record_start)
    with pytest.raises(Started) as started, daemon.open_bus(load_arm("wx250s"), sim=True, port=None,
                                                            meanwhile=lambda: None, sim_fast=sim_fast):
        pass
    assert started.value.args == (wire_timing,)


@pytest.mark.parametrize("verb", [["serve"], ["reach", "0.3", "0", "0.2"]])
def test_sim_fast_is_an_option_of(verb: list[str]) -> None:
    args = build_parser(verb[0]).parse_args([*verb, "--sim-fast"])
    assert args.sim_fast and not args.sim
