"""The Python example of clients/python/README.md runs as written (against the test server, from
the repository root, where it finds tests/data/tum)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from conftest import REPO, TUM, tum_dir

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_example_runs(url: str) -> None:
    tum_dir()
    code = "\n".join(re.findall(r"```python\n(.*?)```", README.read_text(), re.S))
    code = code.replace("http://localhost:8080", url)
    if TUM != REPO / "tests" / "data" / "tum":      # a local run with ROTSVC_TUM_DIR
        code = code.replace("tests/data/tum/", f"{TUM}/")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "(1000000,) float64"
    assert lines[1] == "[45.]"
    assert lines[2] == "(100, 3, 3) True {}"
    assert lines[3] == "True True"
    assert lines[4] == "422 [('/a/quaternions/1', 'zero-length quaternion')]"
    assert lines[5].startswith("785 0.01347008884973")
    assert lines[6] == "True"
