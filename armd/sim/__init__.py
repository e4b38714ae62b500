"""A simulated Dynamixel Protocol 2.0 bus on a pseudo-terminal: a device for the real SDK, not a mock.

- ``process.start_sim_bus(spec, wire_timing=False, faults=())`` runs an arm's bus in its own
  process and returns a handle with ``device`` (open it with ``PortHandler``), ``inject``,
  ``clear`` and ``stop``; this is what ``--sim`` and the benchmarks use.
- ``process.make_bus(spec, stepped=True)`` plus ``transport.PtyBus(bus)`` serve it from a thread
  of the calling process; with a stepped clock, ``bus.advance(seconds)`` moves time, so tests
  are deterministic.
- ``servo.SimServo`` is one servo (register rules and physical model, see its docstring);
  ``bus.SimBus`` routes packets; ``codec`` frames bytes; ``injection`` names what can break;
  ``power_up`` builds an arm's servos as found at power-up.
"""
