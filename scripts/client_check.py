"""Drives the service through the Python client generated from its served spec (issue 14).

Usage: client_check.py BASE_URL SPEC_PATH, with the generated package `rotation_service_client`
importable and the run's API key in CLIENT_CHECK_KEY. Expected values are computed here from
the definitions of Huynh (2009) and Kanatani (1994), not taken from the server.
"""

import io
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

from jsonschema import Draft202012Validator
from rotation_service_client import AuthenticatedClient, Client
from rotation_service_client.api.distances import distances
from rotation_service_client.api.fitting import fit
from rotation_service_client.api.iso_error import iso_error_plot
from rotation_service_client.models import (
    DistancesRequest,
    DistancesResponse,
    ErrorEntry,
    FitList,
    FitProblem,
    FitResult,
    IsoErrorRequest,
    MetricName,
    Problem,
    ResultsFitResult,
    RotationBatch,
)
from rotation_service_client.types import File, Unset

CHECKS = []


def check(name, ok, detail=""):
    CHECKS.append((name, bool(ok)))
    print(("ok   " if ok else "FAIL ") + name + ("" if ok else f": {detail}"), flush=True)


def close(a, b, tol=1e-12):
    return abs(a - b) <= tol * max(1.0, abs(b))


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]


def client_calls(base, key):
    c = AuthenticatedClient(base_url=base, token=key, raise_on_unexpected_status=True)

    # 1. A correlation fit with the model's defaults: K a rotation, so tr(RᵀK) is largest at R = K.
    k = rot_z(0.7)
    r = fit.sync(client=c, body=FitProblem(correlation=k))
    check("correlation fit with defaults is a typed FitResult", isinstance(r, FitResult), r)
    if isinstance(r, FitResult):
        err = max(abs(r.rotation.matrix[i][j] - k[i][j]) for i in range(3) for j in range(3))
        check("correlation fit returns R = K", err < 1e-12, err)
        check("correlation fit has no point-only fields", isinstance(r.translation, Unset)
              and isinstance(r.rmsd, Unset), r.to_dict())

    # 2. Distances with "all", read as typed floats: a = I, b = Rot(z, t).
    t = 0.5
    req = DistancesRequest(
        a=RotationBatch(quaternions=[[1.0, 0.0, 0.0, 0.0]]),
        b=RotationBatch(rotation_vectors=[[0.0, 0.0, t]]),
        metrics=MetricName.ALL,
        euler_sequence="ZYX",
    )
    d = distances.sync(client=c, body=req)
    check("distances answer is a typed DistancesResponse", isinstance(d, DistancesResponse), d)
    if isinstance(d, DistancesResponse):
        want = {  # Huynh 2009 eqs 17–23 for a rotation by t about one axis
            "euler": t,
            "quaternion_difference": 2 * math.sin(t / 4),
            "quaternion_angle": t / 2,
            "quaternion_inner": 1 - math.cos(t / 2),
            "frobenius": 2 * math.sqrt(2) * math.sin(t / 2),
            "geodesic": t,
        }
        for name, value in want.items():
            got = getattr(d.distances, name)
            check(
                f"distances.{name} is a list of floats equal to {value:.6f}",
                isinstance(got, list) and all(isinstance(x, float) for x in got)
                and close(got[0], value, 1e-9),
                got,
            )

    # 3. A fit list with a bad item (all weights zero): a result and an error entry.
    pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]
    good = FitProblem(source=pts, target=pts)
    bad = FitProblem(source=pts, target=pts, weights=[0.0, 0.0, 0.0, 0.0])
    lst = fit.sync(client=c, body=FitList(problems=[good, bad]))
    check("a fit list answers a typed ResultsFitResult", isinstance(lst, ResultsFitResult), lst)
    if isinstance(lst, ResultsFitResult):
        first, second = lst.results
        check("the good problem has a FitResult", isinstance(first, FitResult), first)
        check("the bad problem has an ErrorEntry", isinstance(second, ErrorEntry), second)
        if isinstance(second, ErrorEntry):
            ptrs = [e.pointer for e in second.error.errors] if second.error.errors else []
            check(
                "the error entry is a 422 problem naming /problems/1",
                second.error.status == 422 and any(p.startswith("/problems/1") for p in ptrs),
                second.error.to_dict(),
            )

    # 4. A 422 read as a typed Problem: a zero quaternion.
    raw = AuthenticatedClient(base_url=base, token=key)
    p = distances.sync(
        client=raw,
        body=DistancesRequest(
            a=RotationBatch(quaternions=[[0.0, 0.0, 0.0, 0.0]]),
            b=RotationBatch(quaternions=[[1.0, 0.0, 0.0, 0.0]]),
        ),
    )
    check(
        "a zero quaternion is a typed 422 Problem pointing at /a/quaternions/0",
        isinstance(p, Problem) and p.status == 422
        and [e.pointer for e in p.errors] == ["/a/quaternions/0"],
        p,
    )
    # Without the key, /v1 is a typed 401 problem (the spec's bearer scheme).
    anon = distances.sync_detailed(client=Client(base_url=base), body=req)
    check("without the bearer key /v1 answers 401", anon.status_code == 401, anon.status_code)

    # 5. The SVG plot.
    svg = iso_error_plot.sync(client=c, body=IsoErrorRequest(theta0=40.0, degrees=True))
    check("the SVG operation answers a File", isinstance(svg, File), type(svg))
    if isinstance(svg, File):
        root = ET.parse(io.BytesIO(svg.payload.read())).getroot()
        check("the SVG parses with an <svg> root", root.tag.endswith("svg"), root.tag)


def schema_checks(spec):
    def validator(name):
        return Draft202012Validator(
            {"$ref": f"#/components/schemas/{name}", "components": spec["components"]}
        )

    q = {"quaternions": [[1, 0, 0, 0]]}
    k = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    pts = [[0, 0, 0], [1, 0, 0], [0, 2, 0]]
    cases = [
        ("DistancesRequest", {"a": q, "b": q}, True),
        ("DistancesRequest", {"a": {}, "b": q}, False),
        ("DistancesRequest", {"a": q, "b": q, "metrics": "all"}, True),
        ("DistancesRequest", {"a": q, "b": q, "metrics": ["geodesic", "nope"]}, False),
        ("DistancesRequest", {"a": q, "b": q, "metrics": "phi7"}, False),
        ("FitProblem", {"correlation": k}, True),
        ("FitProblem", {"source": pts, "target": pts}, True),
        ("FitProblem", {"source": pts, "target": pts, "correlation": k}, False),
        ("FitRequest", {"source": pts, "target": pts, "correlation": k}, False),
        ("FitRequest", {}, False),
        ("EssentialRequest", {"matrix": k}, True),
        ("EssentialRequest", {}, False),
        ("RotationBatch", {"quaternions": [[1, 0, 0, 0]]}, True),
        ("RotationBatch", {"quaternions": [[1, 0, 0]]}, False),
        ("RotationBatch", {"euler": [[0, 0, 0]], "sequence": "ZYX"}, True),
        ("RotationBatch", {"euler": [[0, 0, 0]], "sequence": "ZZX"}, False),
        ("CovarianceRequest", {}, False),
    ]
    for name, instance, valid in cases:
        got = validator(name).is_valid(instance)
        check(f"jsonschema: {name} {json.dumps(instance)} is {'valid' if valid else 'invalid'}",
              got == valid)


def main():
    base, spec_path = sys.argv[1], sys.argv[2]
    with open(spec_path, encoding="utf-8") as f:
        spec = json.load(f)
    Draft202012Validator.check_schema({"components": spec["components"]})
    client_calls(base, os.environ["CLIENT_CHECK_KEY"])
    schema_checks(spec)
    failed = sum(1 for _, ok in CHECKS if not ok)
    print(f"client check: {len(CHECKS) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
