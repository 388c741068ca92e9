"""APE and RPE through the client against evo 1.38.1's values (tests/data/trajectory_evo.json
of the repository, written by scripts/gen_trajectory_reference.py), on files and on arrays."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import REPO, tum_dir
from rotation_service import Client, Quaternions

EVO = json.loads((REPO / "tests" / "data" / "trajectory_evo.json").read_text())
TRAJ = REPO / "tests" / "data" / "trajectories"
RTOL, ATOL = 1e-9, 1e-13   # as tests/api/trajectory.rs
ERRORS = ["translation", "full", "frobenius", "geodesic"]
KEYS = {"translation": "translation", "full": "full", "frobenius": "rotation_part"}


def files(case: dict[str, Any]) -> tuple[Path, Path, str | None]:
    ds = EVO["datasets"][case["dataset"]]
    base = tum_dir() if ds["shared"] else TRAJ
    return base / ds["reference"], base / ds["estimate"], None


def options(case: dict[str, Any], degrees: bool) -> dict[str, Any]:
    out: dict[str, Any] = {"alignment": case["alignment"], "errors": ERRORS,
                           "association": case["association"], "degrees": degrees}
    if case["align_poses"] is not None:
        out["align_poses"] = case["align_poses"]
    if case["kind"] == "rpe":
        out.update(delta=case["delta"], delta_unit=case["delta_unit"],
                   all_pairs=case["all_pairs"], tolerance=case["tolerance"])
    return out


def check(case: dict[str, Any], r: Any, degrees: bool) -> None:
    assert r.association["matched"] == case["matched"]
    for name in ERRORS:
        key = KEYS.get(name, "angle_deg" if degrees else "angle_rad")
        theirs = case["relations"][key]
        for stat, value in theirs["statistics"].items():
            assert abs(r.statistics[name][stat] - value) <= RTOL * abs(value) + ATOL, \
                (case["name"], name, stat)
        assert r.errors[name].shape == (r.count,)
        if "errors" in theirs:
            np.testing.assert_allclose(r.errors[name], theirs["errors"], rtol=RTOL, atol=ATOL)
    if case["evo_alignment"] is None:
        assert r.alignment is None
    else:
        np.testing.assert_allclose(r.alignment.rotation, case["evo_alignment"]["rotation"],
                                   rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(r.alignment.translation,
                                   case["evo_alignment"]["translation"], rtol=RTOL, atol=1e-12)
    if case["kind"] == "rpe":
        assert r.pairs is not None and len(r.pairs) == case["pairs"]["count"]
        head = case["pairs"]["head"]
        np.testing.assert_array_equal(r.pairs[: len(head)], head)


SYNTH = [c for c in EVO["cases"] if not EVO["datasets"][c["dataset"]]["shared"]]


@pytest.mark.parametrize("case", SYNTH, ids=[f"{c['dataset']}/{c['name']}" for c in SYNTH])
def test_synthetic_cases_match_evo(client: Client, case: dict[str, Any]) -> None:
    ref, est, _ = files(case)
    degrees = SYNTH.index(case) % 2 == 1
    method = client.ape if case["kind"] == "ape" else client.rpe
    check(case, method(ref, est, **options(case, degrees)), degrees)


SHARED = [c for c in EVO["cases"] if EVO["datasets"][c["dataset"]]["shared"]
          and c["name"] in ("ape se3", "ape sim3 offset 0.005", "rpe frames 1",
                            "rpe meters 0.5 sim3")]


@pytest.mark.parametrize("case", SHARED, ids=[f"{c['dataset']}/{c['name']}" for c in SHARED])
def test_tum_cases_match_evo(client: Client, case: dict[str, Any]) -> None:
    ref, est, _ = files(case)
    method = client.ape if case["kind"] == "ape" else client.rpe
    check(case, method(ref, est, **options(case, False)), False)


def read_tum(path: Path) -> dict[str, Any]:
    rows = np.loadtxt(path, comments="#")
    return {"timestamps": rows[:, 0], "positions": rows[:, 1:4],
            "orientations": Quaternions(rows[:, 4:8], scalar_last=True)}


@pytest.mark.parametrize("transport", ["json", "npy"])
def test_arrays_give_what_files_give(url: str, transport: str) -> None:
    c = Client(url, binary_threshold=0 if transport == "npy" else 1 << 62)
    ref, est = TRAJ / "synth_tum_reference.txt", TRAJ / "synth_tum_estimate.txt"
    opts = {"alignment": "sim3", "errors": ["translation", "geodesic"]}
    from_files = c.ape(ref, est, **opts)
    from_arrays = c.ape(read_tum(ref), read_tum(est), **opts)
    assert c.last_transport[0] == transport
    assert from_arrays.count == from_files.count
    for name in ("translation", "geodesic"):
        # The files' decimals are parsed by the service, the arrays' by numpy: within an ulp.
        np.testing.assert_allclose(from_arrays.errors[name], from_files.errors[name],
                                   rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(from_arrays.timestamps, from_files.timestamps, rtol=1e-15)


def test_format_is_taken_from_the_file_or_given(client: Client) -> None:
    ref, est = TRAJ / "synth_euroc_reference.csv", TRAJ / "synth_euroc_estimate.txt"
    assert client.ape(ref, est, association={"offset": -0.25}).count > 0
    kitti = TRAJ / "synth_kitti_reference.txt"
    r = client.ape(kitti, TRAJ / "synth_kitti_estimate.txt", format="kitti")
    assert r.timestamps is None or len(r.timestamps) == r.count


def test_ape_svg(client: Client) -> None:
    svg = client.ape_svg(TRAJ / "synth_tum_reference.txt", TRAJ / "synth_tum_estimate.txt",
                         alignment="se3")
    assert svg.lstrip().startswith(b"<svg") and b"APE" in svg
    svg = client.rpe_svg(TRAJ / "synth_tum_reference.txt", TRAJ / "synth_tum_estimate.txt",
                         delta=2)
    assert svg.lstrip().startswith(b"<svg")
