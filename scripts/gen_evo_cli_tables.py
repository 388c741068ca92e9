#!/usr/bin/env python3
"""The tables evo_ape / evo_rpe print on the TUM files: clients/python/tests/data/evo_tables.json.

Reference implementation: evo 1.38.1 from PyPI (the version of tests/data/trajectory_evo.json),
in a development venv only:

    python3 -m venv /work/venv-evo && /work/venv-evo/bin/pip install evo==1.38.1
    MPLBACKEND=Agg /work/venv-evo/bin/python scripts/gen_evo_cli_tables.py [--tum DIR]

For each case it runs evo's command line (``evo_ape`` / ``evo_rpe`` of the venv) on the TUM
RGB-D files (Sturm et al., IROS 2012, CC BY 4.0; default /work/shared/data/tum, read in place)
and keeps its printed table (title, blank line, statistics), with the arguments of
``python -m rotation_service`` that ask the same. clients/python/tests/test_cli.py checks that
the client prints the same text.
"""

import argparse
import json
import os
import re
import subprocess
import sys
from importlib.metadata import version

CASES = [
    ("ape", "fr1_xyz", ["-a"], ["--align", "se3"]),
    ("ape", "fr1_xyz", ["-as", "-r", "angle_deg"], ["--align", "sim3", "--errors", "geodesic",
                                                    "--degrees"]),
    ("ape", "fr1_xyz", ["-a", "--n_to_align", "100", "-r", "angle_rad"],
     ["--align", "se3", "--n-to-align", "100", "--errors", "geodesic"]),
    ("ape", "fr2_desk", ["-r", "full"], ["--errors", "full"]),
    ("ape", "fr2_desk", ["--align_origin", "-r", "rot_part"],
     ["--align", "origin", "--errors", "frobenius"]),
    ("rpe", "fr1_xyz", ["-r", "angle_deg"], ["--errors", "geodesic", "--degrees"]),
    ("rpe", "fr2_desk", ["-a", "-r", "trans_part", "--delta", "10"],
     ["--align", "se3", "--delta", "10"]),
    ("rpe", "fr1_xyz", ["-r", "trans_part", "--delta", "0.1", "--delta_unit", "m"],
     ["--delta", "0.1", "--delta-unit", "meters"]),
]
FILES = {
    "fr1_xyz": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt"),
    "fr2_desk": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt"),
}
TABLE = re.compile(r"^(?:APE|RPE) w\.r\.t\..*?\n\n(?:\s+\w+\t-?[0-9.]+\n)+", re.M | re.S)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tum", default="/work/shared/data/tum")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "clients",
                                                  "python", "tests", "data", "evo_tables.json"))
    args = ap.parse_args()
    bindir = os.path.dirname(sys.executable)
    cases = []
    for kind, data, evo_args, client_args in CASES:
        ref, est = FILES[data]
        cmd = [os.path.join(bindir, f"evo_{kind}"), "tum", ref, est, *evo_args]
        out = subprocess.run(cmd, cwd=args.tum, capture_output=True, text=True, check=True,
                             env={**os.environ, "MPLBACKEND": "Agg"}).stdout
        match = TABLE.search(out)
        if not match:
            sys.exit(f"no table in the output of {cmd}:\n{out}")
        cases.append({"kind": kind, "reference": ref, "estimate": est, "evo_args": evo_args,
                      "client_args": client_args, "table": match.group(0)})
        print(f"{kind} {data} {' '.join(evo_args)}", file=sys.stderr)
    doc = {"generator": "scripts/gen_evo_cli_tables.py", "evo_version": version("evo"),
           "data": "TUM RGB-D (Sturm et al., IROS 2012), CC BY 4.0", "cases": cases}
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1, ensure_ascii=False)
        f.write("\n")


if __name__ == "__main__":
    main()
