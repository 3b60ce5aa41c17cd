"""Where the package's node executables and params files are, found as ``ros2 run`` finds them.

``ros2 run bcbs_ros <executable>`` looks the package up in the ament index (the prefixes
of ``AMENT_PREFIX_PATH`` holding ``share/ament_index/resource_index/packages/bcbs_ros``)
and runs ``<prefix>/lib/bcbs_ros/<executable>``; the package's files are under
``<prefix>/share/bcbs_ros/``. :func:`find_installation` does the same, so that bcbs-demo
starts the installed executables with the installed ``config/`` files, as a user would.
Without an indexed install (a source tree on ``PYTHONPATH``, a pip install) the nodes run
as ``python -m bcbs_ros.ros.<executable>`` and the params files are those beside the
package's source, else under ``<sys.prefix>/share/bcbs_ros/config``.

No rclpy: ``ament_index_python`` is imported if present (a ROS 2 install has it).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

from .core.errors import InvalidInputError

PACKAGE = "bcbs_ros"


@dataclass(frozen=True)
class Installation:
    """Where the nodes of the package come from.

    Attributes
    ----------
    prefix : the package's install prefix in the ament index, or None (run from the source
        tree or a pip install: each node as ``python -m bcbs_ros.ros.<executable>``).
    share_dir : directory that holds the package's ``config/`` (the params files
        ``<executable>.yaml``, the fleet files): ``<prefix>/share/bcbs_ros`` or the source tree.
    """

    prefix: Path | None
    share_dir: Path

    def command(self, executable: str) -> list:
        """The command (argv before ``--ros-args``) that runs ``executable``:
        ``[<prefix>/lib/bcbs_ros/<executable>]`` as ``ros2 run`` does, or
        ``[sys.executable, -m, bcbs_ros.ros.<executable>]`` without an install.

        Raises InvalidInputError if the install has no such executable file.
        """
        if self.prefix is None:
            return [sys.executable, "-m", f"{PACKAGE}.ros.{executable}"]
        path = self.prefix / "lib" / PACKAGE / executable
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise InvalidInputError("executable", executable, f"no executable file {path} in the install of "
                                    f"{PACKAGE} found at {self.prefix} (AMENT_PREFIX_PATH)")
        return [str(path)]

    def params_file(self, relative: str) -> Path:
        """The path of a file of the package given relative to its share directory
        (``config/<name>.yaml``, :attr:`bcbs_ros.fleet_layout.NodeSpec.params_file`)."""
        return self.share_dir / relative


def _indexed_prefix() -> Path | None:
    """The prefix of the package in the ament index, or None if it is not indexed (or
    ament_index_python is missing)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    except ImportError:
        return None
    try:
        return Path(get_package_prefix(PACKAGE))
    except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        return None


def find_installation() -> Installation:
    """The installation the nodes are started from (module docstring).

    Raises InvalidInputError if no ``config/`` directory is found.
    """
    prefix = _indexed_prefix()
    if prefix is not None:
        return Installation(prefix, prefix / "share" / PACKAGE)
    for share in (Path(__file__).resolve().parent.parent, Path(sys.prefix) / "share" / PACKAGE):
        if (share / "config").is_dir():
            return Installation(None, share)
    raise InvalidInputError("config", str(Path(sys.prefix) / "share" / PACKAGE / "config"),
                            f"no params files of {PACKAGE}: not beside its source, not installed under sys.prefix")
