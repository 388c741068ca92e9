"""The NPY/NPZ codec against numpy's own writer and reader, and the zero-copy claims."""

from __future__ import annotations

import email.parser
import email.policy
import io
import zipfile

import numpy as np

from rotation_service._answer import Answer
from rotation_service._npy import multipart_chunks, npy_chunks, read_npz, wire_array
from rotation_service._request import Stacked, as_json_tree, without_arrays


def test_npz_written_by_numpy_is_read_as_views() -> None:
    rng = np.random.default_rng(0)
    arrays = {"distances.geodesic": rng.normal(size=1000),
              "results.rotation.matrix": rng.normal(size=(7, 3, 3)),
              "results.rank": np.arange(7, dtype="<i8"),
              "results.unique": np.array([True, False] * 3 + [True]),
              "fortran": np.asfortranarray(rng.normal(size=(5, 4))),
              "big_endian": rng.normal(size=6).astype(">f8")}
    buf = io.BytesIO()
    np.savez(buf, **arrays)   # numpy writes zip64 headers since 1.15
    body = bytearray(buf.getvalue())
    members, meta = read_npz(body)
    assert meta == {}
    for name, want in arrays.items():
        got = members[name]
        np.testing.assert_array_equal(got, want, strict=True)
        base = got
        while isinstance(base, np.ndarray):
            base = base.base
        assert isinstance(base, memoryview) and base.obj is body, name
        assert got.flags.writeable


def test_npz_deflated_members_are_inflated() -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, x=np.arange(10.0))
    members, _ = read_npz(buf.getvalue())
    np.testing.assert_array_equal(members["x"], np.arange(10.0))


def test_response_json_member_is_the_meta() -> None:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("response.json", b'{"count": 3}')
    _, meta = read_npz(buf.getvalue())
    assert meta == {"count": 3}


def test_npy_chunks_are_numpys_file_and_a_view_of_the_array() -> None:
    for arr in (np.arange(12.0).reshape(3, 4), np.asfortranarray(np.arange(12.0).reshape(3, 4)),
                np.arange(6, dtype=">f4"), np.zeros((0, 3))):
        chunks = npy_chunks(wire_array(arr))
        data = b"".join(bytes(c) for c in chunks)
        np.testing.assert_array_equal(np.load(io.BytesIO(data)), arr, strict=True)
        if arr.size:
            view = chunks[-1]
            assert isinstance(view, memoryview)
            assert np.shares_memory(np.frombuffer(view, dtype=arr.dtype), arr)


def test_wire_array_converts_only_what_the_service_does_not_read() -> None:
    f8 = np.ones((4, 3))
    assert wire_array(f8) is f8
    assert wire_array(np.ones(3, dtype=np.float32)).dtype == np.float32
    assert wire_array(np.ones(3, dtype=np.int64)).dtype == np.dtype("<f8")
    strided = np.ones((10, 3))[::2]
    assert wire_array(strided).flags.c_contiguous


def test_multipart_body_parses_as_form_data() -> None:
    a = np.arange(8.0).reshape(2, 4)
    chunks = multipart_chunks("b0undary", b'{"metrics": "all"}', [("a.quaternions", a)])
    body = b"".join(bytes(c) for c in chunks)
    msg = email.parser.BytesParser(policy=email.policy.HTTP).parsebytes(
        b"Content-Type: multipart/form-data; boundary=b0undary\r\n\r\n" + body)
    parts = {p.get_param("name", header="content-disposition"): p for p in msg.iter_parts()}
    assert set(parts) == {"request", "a.quaternions"}
    assert parts["request"].get_content_type() == "application/json"
    payload = parts["a.quaternions"].get_payload(decode=True)
    np.testing.assert_array_equal(np.load(io.BytesIO(payload)), a)


def test_stacked_problems_in_both_forms() -> None:
    src = np.arange(12.0).reshape(2, 2, 3)
    tree = {"problems": Stacked({"source": src, "target": src + 1, "method": "svd"}, 2)}
    assert as_json_tree(tree) == {"problems": [
        {"source": src[0].tolist(), "target": (src[0] + 1).tolist(), "method": "svd"},
        {"source": src[1].tolist(), "target": (src[1] + 1).tolist(), "method": "svd"}]}
    assert without_arrays(tree) == {"problems": {"method": "svd"}}
    assert without_arrays({"a": {"quaternions": src}, "b": {"quaternions": src,
                                                          "scalar_last": True}}) == \
        {"b": {"scalar_last": True}}


def test_answer_stacks_json_as_npz_does() -> None:
    meta = {"results": [{"rmsd": 1.0, "rank": 3, "solutions": [{"t": [1, 2]}, {"t": [3, 4]}]},
                        {"error": {"status": 422}},
                        {"rmsd": 2.0, "rank": 2, "solutions": [{"t": [5, 6]}, {"t": [7, 8]}]}]}
    a = Answer(meta)
    np.testing.assert_array_equal(a.array("results.rmsd"), [1.0, np.nan, 2.0])
    np.testing.assert_array_equal(a.array("results.rank", np.int64), [3, 0, 2])
    t = a.array("results.solutions.t")
    assert t.shape == (3, 2, 2) and np.isnan(t[1]).all()
    np.testing.assert_array_equal(t[2], [[5, 6], [7, 8]])
    assert set(a.item_errors("results")) == {1}
    assert a.array("results.nothing", shape=(3,)).shape == (3, 3)
