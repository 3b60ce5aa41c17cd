"""colcon build of a copy of the package sources, as a user builds it in a workspace: the
install the ``ros2 run`` layout and installed-fleet tests start nodes from."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: What a clone of the package holds that colcon needs (the repo's .venv stays out).
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", "bcbs_ros", "msg_schemas", "config", "launch", "rviz")
#: Wall seconds the build may take on a loaded machine.
BUILD_TIMEOUT_S = 300


def colcon_install(root: Path) -> Path:
    """Build the package from a copy under ``root/src``; returns the install base
    ``root/install`` (the package's prefix is ``root/install/bcbs_ros``)."""
    src = root / "src" / "bcbs_ros"
    src.mkdir(parents=True)
    for name in SOURCES:
        path = REPO / name
        (shutil.copytree if path.is_dir() else shutil.copy2)(path, src / name)
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, env.get("AMENT_PREFIX_PATH", "")) if p)
    proc = subprocess.run([sys.executable, "-m", "colcon", "build", "--build-base", str(root / "build"),
                           "--install-base", str(root / "install"), "--base-paths", str(root / "src")],
                          cwd=root, env=env, capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root / "install"
