"""``colcon build`` of the package yields the layout that ``ros2 run drillstring_sim sim_node``
needs: the ament index marker, package.xml under share/, the executable in lib/drillstring_sim.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).parent / "colcon"
SOURCE_ITEMS = (
    "setup.py",
    "setup.cfg",
    "package.xml",
    "README.md",
    "resource",
    "config",
    "launch",
    "drillstring_sim",
)


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_colcon_build_installs_ros2_run_layout(tmp_path: Path) -> None:
    if not COLCON.exists():
        pytest.skip(
            f"colcon is not installed in this venv ({COLCON}); "
            "pip install colcon-common-extensions 'setuptools<80' (the dev extra)"
        )
    src = tmp_path / "ws" / "src" / "drillstring_sim"
    src.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    for item in SOURCE_ITEMS:
        path = REPO / item
        if path.is_dir():
            shutil.copytree(path, src / item, ignore=ignore)
        else:
            shutil.copy2(path, src / item)
    ws = tmp_path / "ws"
    env = dict(os.environ)
    env["PATH"] = f"{COLCON.parent}{os.pathsep}{env.get('PATH', '')}"
    result = subprocess.run(
        [str(COLCON), "build", "--base-paths", "src", "--event-handlers", "console_direct-"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=540,
    )
    log = result.stdout[-4000:] + result.stderr[-4000:]
    assert result.returncode == 0, log
    install = ws / "install"
    exe = install / "drillstring_sim" / "lib" / "drillstring_sim" / "sim_node"
    assert exe.is_file() and os.access(exe, os.X_OK), log
    marker = (
        install
        / "drillstring_sim"
        / "share"
        / "ament_index"
        / "resource_index"
        / "packages"
        / "drillstring_sim"
    )
    assert marker.is_file(), log
    assert (install / "drillstring_sim" / "share" / "drillstring_sim" / "package.xml").is_file()
    # The installed executable starts and rejects a bad parameter like the console script.
    run = subprocess.run(
        [str(exe), "--ros-args", "-p", "publish_rate_hz:=-1.0"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2, run.stdout + run.stderr
    assert "publish_rate_hz" in run.stderr and "Traceback" not in run.stderr
