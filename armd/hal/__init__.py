"""Hardware abstraction: the ServoBus interface and its Dynamixel implementation.

- ``interface``: the ServoBus Protocol and its value types (what the controller codes against);
- ``dynamixel``: DynamixelBus, the implementation over dynamixel-sdk;
- ``scan``: finding servos on a port (``armd scan``);
- ``sdk``: the patched SDK link (timeouts, busy flag, stuffing, exclusive open, one owner);
- ``servo_setup``: what the config asks of each servo (limits in ticks, registers, shadows);
- ``limits``: clamping of goals; ``bus_errors``: classified exceptions;
- ``provision``: setting up a new servo's id and baud rate.
"""
