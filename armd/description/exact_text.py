"""Numbers as text that reads back exactly: what the YAML and URDF writers put in their files."""

from __future__ import annotations


def exact_text(value: float) -> str:
    """The shortest text that reads back as exactly this float (``repr``), never ``-0.0``.

    An exponent gets a decimal point (``1.0e-05``, not ``1e-05``): YAML 1.1 readers such as PyYAML
    take a number without one for a string.
    """
    text = repr(float(value) + 0.0)
    mantissa, exponent_mark, exponent = text.partition("e")
    if exponent_mark and "." not in mantissa:
        text = f"{mantissa}.0e{exponent}"
    return text
