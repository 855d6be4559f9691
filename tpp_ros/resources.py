"""Where the package's data files are: the source tree, or share/tpp_ros of an install."""

from __future__ import annotations

from pathlib import Path
import sys


def config_path(name: str) -> Path:
    """Path of ``config/<name>``: next to the sources, else in ``<prefix>/share/tpp_ros``."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / 'config' / name,
                  Path(sys.prefix) / 'share' / 'tpp_ros' / 'config' / name]
    try:   # a sourced ROS workspace (colcon install) is on AMENT_PREFIX_PATH
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('tpp_ros')) / 'config' / name)
    except Exception:   # noqa: BLE001 - not installed through ament: fine
        pass
    for path in candidates:
        if path.is_file():
            return path
    return candidates[0]


def default_robot_path() -> Path:
    """Return the path of the paper's PUMA 560 model."""
    return config_path('puma560.yaml')
