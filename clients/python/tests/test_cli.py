"""``python -m rotation_service`` prints the tables evo_ape / evo_rpe 1.38.1 print on the TUM
files (tests/data/evo_tables.json, written by scripts/gen_evo_cli_tables.py), byte for byte."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from conftest import DATA, REPO, tum_dir

TABLES = json.loads((DATA / "evo_tables.json").read_text())["cases"]


def run(url: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rotation_service", *args, "--url", url],
                          capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.mark.parametrize("case", TABLES,
                         ids=[f"{c['kind']} {' '.join(c['evo_args'])}" for c in TABLES])
def test_the_table_is_evos(url: str, case: dict[str, Any]) -> None:
    tum = tum_dir()
    out = run(url, case["kind"], case["reference"], case["estimate"], *case["client_args"],
              cwd=tum)
    assert out.returncode == 0, out.stderr
    assert out.stdout == case["table"] + "\n"


def test_several_errors_and_the_plot(url: str, tmp_path: Path) -> None:
    tum = tum_dir()
    plot = tmp_path / "ape.svg"
    out = run(url, "ape", str(tum / "freiburg1_xyz-groundtruth.txt"),
              str(tum / "freiburg1_xyz-rgbdslam.txt"), "--align", "se3", "--errors",
              "translation", "geodesic", "--degrees", "--plot", str(plot))
    assert out.returncode == 0, out.stderr
    blocks = out.stdout.split("\n\n")
    assert blocks[0] == "APE w.r.t. translation part (m)\n(with SE(3) Umeyama alignment)"
    assert blocks[2].startswith("APE w.r.t. rotation angle in degrees (deg)")
    assert "      rmse\t0.013470\n" in out.stdout and "      rmse\t2.057700\n" in out.stdout
    svg = plot.read_bytes()
    assert svg.lstrip().startswith(b"<svg") and svg.rstrip().endswith(b"</svg>")


def test_a_bad_file_is_reported_with_its_line(url: str, tmp_path: Path) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n")
    ref = REPO / "tests" / "data" / "trajectories" / "synth_tum_reference.txt"
    out = run(url, "ape", str(ref), str(bad))
    assert out.returncode == 1 and out.stdout == ""
    assert "/estimate/text" in out.stderr and "line 2" in out.stderr
