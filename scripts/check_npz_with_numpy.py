#!/usr/bin/env python3
"""Checks an NPZ answer of the service with numpy itself: numpy.load reads it (without pickle)
from memory, as a client would (numpy.load(io.BytesIO(body))), and its members and
response.json are exactly what the expectation says.

Usage: check_npz_with_numpy.py ARCHIVE.npz EXPECTED.json

EXPECTED.json: {"members": {name: {"descr": "<f8", "shape": [...], "values": [...]}},
                "response": <the JSON of the response.json member>}
values are in C order; "nan" stands for NaN. The Rust test
an_archive_for_the_numpy_check_matches_its_expectation (tests/binary_codec.rs) writes both
files to $NPZ_CHECK_DIR (default: target's tmp dir, npz-check/fit_results.{npz,json}):

    NPZ_CHECK_DIR=/tmp/npz cargo test --test binary_codec numpy_check
    python3 scripts/check_npz_with_numpy.py /tmp/npz/fit_results.npz /tmp/npz/fit_results.json

Exits 0 and prints "N passed, 0 failed" when everything matches, 1 otherwise.
"""

import io
import json
import math
import sys

import numpy as np


def same(got, want):
    if want == "nan":
        return isinstance(got, float) and math.isnan(got)
    if isinstance(want, bool) or isinstance(got, bool):
        return type(got) is type(want) and got == want
    return got == want


def main(archive, expected_path):
    with open(archive, "rb") as f:
        body = f.read()
    with open(expected_path) as f:
        expected = json.load(f)
    passed, failed = 0, []

    def check(ok, what):
        nonlocal passed
        if ok:
            passed += 1
        else:
            failed.append(what)

    npz = np.load(io.BytesIO(body), allow_pickle=False)
    want_names = set(expected["members"]) | {"response.json"}
    check(set(npz.files) == want_names, "member names %s != %s" % (sorted(npz.files), sorted(want_names)))
    for name, want in expected["members"].items():
        if name not in npz.files:
            check(False, "missing member %s" % name)
            continue
        a = npz[name]
        check(a.dtype.str == want["descr"], "%s: dtype %s != %s" % (name, a.dtype.str, want["descr"]))
        check(list(a.shape) == want["shape"], "%s: shape %s != %s" % (name, a.shape, want["shape"]))
        got = a.ravel(order="C").tolist()
        ok = len(got) == len(want["values"]) and all(same(g, w) for g, w in zip(got, want["values"]))
        check(ok, "%s: values %s != %s" % (name, got, want["values"]))
    # A member that is not an NPY file comes back as its bytes.
    response = json.loads(bytes(npz["response.json"]))
    check(response == expected["response"], "response.json %s != %s" % (response, expected["response"]))
    # numpy.savez's layout: every member stored, NPY members named <name>.npy.
    import zipfile

    with zipfile.ZipFile(io.BytesIO(body)) as z:
        for info in z.infolist():
            check(info.compress_type == zipfile.ZIP_STORED, "%s is compressed" % info.filename)
            check(
                info.filename == "response.json" or info.filename.endswith(".npy"),
                "unexpected member file %s" % info.filename,
            )
        check(z.testzip() is None, "a CRC does not match")
    for f in failed:
        print("FAIL:", f)
    print("%d passed, %d failed" % (passed, len(failed)))
    return 0 if not failed else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        print(__doc__)
        sys.exit(2)
    sys.exit(main(sys.argv[1], sys.argv[2]))
