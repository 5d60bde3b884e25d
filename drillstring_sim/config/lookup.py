"""Where the shipped configuration files are (default.yaml, cases/, sweeps/, scenarios/): an
environment variable, the source checkout, the ament index (colcon), or ``sys.prefix`` (pip).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from .errors import ConfigError

PACKAGE = "drillstring_sim"
CONFIG_DIR_ENV = "DRILLSTRING_SIM_CONFIG_DIR"


def _source_config_dir() -> Path | None:
    """config/ of a source checkout when this module is imported from one (editable install)."""
    root = Path(__file__).resolve().parents[2]  # drillstring_sim/config/ -> the checkout
    if (root / "package.xml").is_file() and (root / "config" / "default.yaml").is_file():
        return root / "config"
    return None


def _ament_config_dir() -> Path | None:
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if not prefix:
            continue
        marker = Path(prefix) / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
        candidate = Path(prefix) / "share" / PACKAGE / "config"
        if marker.is_file() and (candidate / "default.yaml").is_file():
            return candidate
    return None


def config_dir() -> Path:
    """The directory holding default.yaml and cases/.

    Look-up order: ``$DRILLSTRING_SIM_CONFIG_DIR``; the source checkout this module is imported
    from (so an editable install never reads a stale installed copy); the ament index (when
    ``AMENT_PREFIX_PATH`` lists a prefix holding the package); ``sys.prefix/share/drillstring_sim/
    config`` (pip install).
    """
    env = os.environ.get(CONFIG_DIR_ENV)
    if env:
        p = Path(env)
        if not (p / "default.yaml").is_file():
            raise ConfigError(f"{CONFIG_DIR_ENV}={env}: no default.yaml in that directory")
        return p
    for candidate in (_source_config_dir(), _ament_config_dir()):
        if candidate is not None:
            return candidate
    installed = Path(sys.prefix) / "share" / PACKAGE / "config"
    if (installed / "default.yaml").is_file():
        return installed
    raise ConfigError(
        f"cannot find the {PACKAGE} configuration files: looked in the source tree, the ament "
        f"index (AMENT_PREFIX_PATH) and {installed}; set {CONFIG_DIR_ENV}"
    )


def default_config_path() -> Path:
    """Path of the shipped ``default.yaml``."""
    return config_dir() / "default.yaml"


def cases_dir() -> Path:
    """Directory of the shipped Section 3 case files."""
    return config_dir() / "cases"
