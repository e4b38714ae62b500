"""The leader arm of ``follow``: its description from the text a client sent, its bus opened on the port named."""

from __future__ import annotations

from armd.description.yaml_reader import load_spec_text
from armd.hal.dynamixel import DynamixelBus
from armd.hal.interface import ServoBus
from armd.spec import ArmSpec


class LeaderBuses:
    """What the socket's ``follow`` asks of the service (``armd.rpc.api.LeaderSource``)."""

    def load(self, text: str, source: str) -> ArmSpec:
        """The leader's description from its YAML text; ConfigError listing every problem."""
        return load_spec_text(text, source)

    def open(self, spec: ArmSpec, port: str) -> ServoBus:
        """The leader's bus, opened (every servo answered with its model); BusError otherwise."""
        bus = DynamixelBus(spec, port=port)
        bus.open()
        return bus
