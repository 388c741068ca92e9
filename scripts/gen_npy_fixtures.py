#!/usr/bin/env python3
"""Writes the NPY fixtures of tests/binary_codec.rs into tests/data/npy/ with numpy itself.

Every file is written by numpy.lib.format.write_array (the code behind numpy.save), so the
Rust reader is tested against numpy's own bytes: format versions 1.0, 2.0 and 3.0, the four
float dtypes <f8 >f8 <f4 >f4, C and Fortran order, 1-D/2-D/3-D and 0-d arrays, an empty array,
NaN and infinities; and files the service must refuse: int64, float16, bool, an object array
(pickled) and a structured dtype. expected.json lists, for each file, what the reader must
report: the shape, the order, and every value in C order as the hex bits of the f64 it widens
to (exact, NaN included), or the kind of refusal.

Usage: /work/venv-npy/bin/python scripts/gen_npy_fixtures.py   (numpy >= 1.23)
"""

import io
import json
import pathlib
import struct

import numpy as np
from numpy.lib import format as npformat

OUT = pathlib.Path(__file__).resolve().parent.parent / "tests" / "data" / "npy"
rng = np.random.default_rng(20090115)


def bits(values):
    return ["%016x" % struct.unpack("<Q", struct.pack("<d", float(v)))[0] for v in values]


def write(name, array, version, expect=None):
    path = OUT / name
    with open(path, "wb") as f:
        npformat.write_array(f, array, version=version, allow_pickle=True)
    entry = {"file": name, "version": "%d.%d" % version}
    if expect is None:
        fortran = bool(array.flags.f_contiguous and not array.flags.c_contiguous)
        entry.update(
            {
                "descr": array.dtype.str,
                "fortran_order": fortran,
                "shape": list(array.shape),
                # C order, each value widened to f64 exactly (f4 -> f8 is exact).
                "bits": bits(np.ascontiguousarray(array).astype("<f8").ravel(order="C")),
            }
        )
    else:
        entry["refused"] = expect
    return entry


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*.npy"):
        old.unlink()
    entries = []
    shapes = {"1d": (5,), "2d": (3, 4), "3d": (2, 3, 4)}
    for version in [(1, 0), (2, 0), (3, 0)]:
        for descr in ["<f8", ">f8", "<f4", ">f4"]:
            for dims, shape in shapes.items():
                for order in ["C", "F"]:
                    a = rng.standard_normal(shape).astype(descr)
                    a = np.asfortranarray(a) if order == "F" else np.ascontiguousarray(a)
                    name = "v%d%d_%s_%s_%s.npy" % (
                        version[0],
                        version[1],
                        {"<": "le", ">": "be"}[descr[0]] + "_" + descr[1:],
                        dims,
                        order,
                    )
                    entries.append(write(name, a, version))
    entries.append(write("v10_le_f8_0d.npy", np.array(-2.5, dtype="<f8"), (1, 0)))
    entries.append(write("v10_le_f8_empty.npy", np.zeros((0, 4), dtype="<f8"), (1, 0)))
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308])
    entries.append(write("v10_le_f8_special.npy", special, (1, 0)))
    special4 = np.array([np.nan, np.inf, -np.inf, -0.0, 1e-45, 3.4028235e38], dtype=">f4")
    entries.append(write("v20_be_f4_special.npy", special4, (2, 0)))
    entries.append(write("refused_int64.npy", np.arange(6, dtype="<i8").reshape(2, 3), (1, 0), "integer"))
    entries.append(write("refused_float16.npy", np.ones(3, dtype="<f2"), (1, 0), "float16"))
    entries.append(write("refused_bool.npy", np.array([True, False, True]), (1, 0), "boolean"))
    entries.append(
        write("refused_object.npy", np.array([1.0, "x", None], dtype=object), (1, 0), "object")
    )
    structured = np.zeros(2, dtype=[("x", "<f8"), ("y", "<f8")])
    entries.append(write("refused_structured.npy", structured, (1, 0), "structured"))
    # numpy's own headers for the NPZ writer to match byte for byte (v1.0, C order).
    headers = []
    for descr, shape in [
        ("<f8", ()),
        ("<f8", (3,)),
        ("<f8", (3, 4)),
        ("<f8", (1000000,)),
        ("<f8", (7, 2, 3, 3)),
        ("<i8", (12,)),
        ("|b1", (12,)),
        ("<f8", (0,)),
        ("<f8", (123456789012,)),
    ]:
        d = {"descr": descr, "fortran_order": False, "shape": shape}
        buf = io.BytesIO()
        npformat.write_array_header_1_0(buf, d)
        headers.append({"descr": descr, "shape": list(shape), "header_hex": buf.getvalue().hex()})
    doc = {
        "generator": "scripts/gen_npy_fixtures.py with numpy " + np.__version__,
        "files": entries,
        "headers": headers,
    }
    (OUT / "expected.json").write_text(json.dumps(doc, indent=1) + "\n")
    print("wrote %d files and expected.json to %s" % (len(entries), OUT))


if __name__ == "__main__":
    main()
