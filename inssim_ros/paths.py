"""Where the packaged configuration lives, in a source checkout or an install."""

from __future__ import annotations

from pathlib import Path

PACKAGE_NAME = "inssim_ros"
DEFAULT_SCENARIO_NAME = "vehicle.yaml"


def config_dir() -> Path:
    """The ``config/`` directory: the source tree's, else ``<prefix>/share/inssim_ros/config``.

    The share directory is found by walking up from the installed package, which
    covers colcon (``install/inssim_ros``), apt (``/opt/ros/jazzy``) and pip prefixes.
    """
    package_dir = Path(__file__).resolve().parent
    source_config = package_dir.parent / "config"
    if (source_config / "scenarios").is_dir():
        return source_config
    for prefix in package_dir.parents:
        installed = prefix / "share" / PACKAGE_NAME / "config"
        if installed.is_dir():
            return installed
    raise FileNotFoundError(f"cannot find the {PACKAGE_NAME} config directory (looked in {source_config} and in "
                            f"share/{PACKAGE_NAME}/config above {package_dir})")


def default_scenario() -> Path:
    """The scenario the programs run when none is given."""
    return config_dir() / "scenarios" / DEFAULT_SCENARIO_NAME
