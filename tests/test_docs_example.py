"""docs/examples/my_controller/: the example of docs/controllers.md ("Testing your own
controller") is a file of the repository, and runs as written: its test, copied into a
folder of its own as a user's project would be, passes with the venv's pytest."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "docs" / "examples" / "my_controller"


def test_the_docs_show_the_example_file_as_it_is() -> None:
    docs = (REPO / "docs" / "controllers.md").read_text()
    block = docs.split("<!-- example:test_my_controller.py:begin -->", 1)[1]
    block = block.split("<!-- example:test_my_controller.py:end -->", 1)[0]
    code = block.strip().removeprefix("```python").removesuffix("```").strip()
    code = code.removeprefix("# test_my_controller.py").strip()
    assert code == (EXAMPLE / "test_my_controller.py").read_text().strip()
    assert (EXAMPLE / "conftest.py").read_text().strip() in docs


def test_the_example_runs_as_written(tmp_path: Path, ros_env: dict[str, str]) -> None:
    project = tmp_path / "my_project"
    shutil.copytree(EXAMPLE, project, ignore=shutil.ignore_patterns("__pycache__"))
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(project)],
        cwd=tmp_path,  # not the test's folder: the fixture resolves from the test file
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=280,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "1 passed" in proc.stdout
