"""Arm descriptions in and out: YAML reader, nodes and writer, URDF reader and writer, config lookup.

Errors name the file, the line and the field; the result is a frozen ``armd.spec.ArmSpec``.
"""
