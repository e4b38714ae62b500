"""Which arm description to read: a path or bundled name, else $ARMD_CONFIG, /etc/armd, the default.

Bundled configs live in the repository's top-level ``config/`` directory; the wheel carries them
as ``armd/_bundled_config/`` (pyproject's force-include), so names resolve after a plain install.
"""

from __future__ import annotations

import os
from pathlib import Path

from armd.errors import ConfigError

ENV_VARIABLE = "ARMD_CONFIG"
SYSTEM_CONFIG = Path("/etc/armd/arm.yaml")
BUNDLED_DEFAULT = "wx250s"  # the 6-DOF arm
CONFIG_SUFFIX = ".yaml"
_PACKAGE_DIR = Path(__file__).resolve().parent.parent  # armd/
_INSTALLED_DIR = _PACKAGE_DIR / "_bundled_config"  # inside an installed wheel
_CHECKOUT_DIR = _PACKAGE_DIR.parent / "config"  # in a source checkout


def bundled_dir() -> Path:
    """The directory holding the bundled configs (installed copy first, then the checkout's)."""
    return _INSTALLED_DIR if _INSTALLED_DIR.is_dir() else _CHECKOUT_DIR


def bundled_configs() -> list[str]:
    """The names of the bundled configs (file names without ``.yaml``), sorted."""
    directory = bundled_dir()
    if not directory.is_dir():
        return []
    return sorted(p.stem for p in directory.glob(f"*{CONFIG_SUFFIX}") if p.is_file())


def _bundled_path(name: str) -> Path | None:
    """The file of a bundled name (``wx250s`` or ``wx250s.yaml``), or None if there is none."""
    if os.sep in name or (os.altsep and os.altsep in name):
        return None
    stem = name.removesuffix(CONFIG_SUFFIX)
    if stem not in bundled_configs():
        return None
    return bundled_dir() / f"{stem}{CONFIG_SUFFIX}"


def _find(name_or_path: str, given_by: str) -> Path:
    """An existing file, else the bundled config of that name; else ConfigError naming them."""
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path
    bundled = _bundled_path(name_or_path)
    if bundled is not None:
        return bundled
    names = ", ".join(bundled_configs()) or "none found"
    raise ConfigError(
        [
            f"{name_or_path}: {given_by} is neither a config file nor a bundled config name "
            f"(bundled: {names})"
        ]
    )


def resolve_config(name_or_path: str | Path | None = None) -> Path:
    """The file to read: the argument, $ARMD_CONFIG, /etc/armd/arm.yaml or the default, in turn."""
    if name_or_path is not None and str(name_or_path) != "":
        return _find(str(name_or_path), "the config given")
    from_env = os.environ.get(ENV_VARIABLE, "")
    if from_env:
        return _find(from_env, f"${ENV_VARIABLE}")
    if SYSTEM_CONFIG.is_file():
        return SYSTEM_CONFIG
    return _find(BUNDLED_DEFAULT, "the bundled default")
