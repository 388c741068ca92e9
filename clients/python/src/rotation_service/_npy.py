"""NPY parts out, NPZ answers in, without copying the arrays (api.md "Binary arrays").

An NPY part is numpy's own header (``numpy.lib.format``) followed by the array's memory as it
is: a C-contiguous array is sent through a ``memoryview`` of its buffer, a Fortran-contiguous
one through its transpose's with ``fortran_order`` set, so the upload reads the caller's
arrays in place. An NPZ answer (a stored zip archive, as ``numpy.savez`` writes it) is read
into one buffer; each member becomes ``numpy.frombuffer`` over its slice of that buffer.
"""

from __future__ import annotations

import io
import json
import struct
import zipfile
import zlib
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

#: The dtypes the service reads from an NPY part; anything else is converted to ``<f8``.
WIRE_DTYPES = (np.dtype("<f8"), np.dtype(">f8"), np.dtype("<f4"), np.dtype(">f4"))


def wire_array(value: Any) -> NDArray[Any]:
    """``value`` as an array the service reads: kept as it is when it is a float64/float32
    array (either byte order) laid out C- or Fortran-contiguously, else converted to ``<f8``."""
    arr = np.asarray(value)
    if arr.dtype not in WIRE_DTYPES:
        arr = arr.astype("<f8")
    if not (arr.flags.c_contiguous or arr.flags.f_contiguous):
        arr = np.ascontiguousarray(arr)
    return arr


def npy_chunks(arr: NDArray[Any]) -> list[bytes | memoryview]:
    """The NPY file of ``arr`` (see :func:`wire_array`) as a header and a view of its memory."""
    fortran = not arr.flags.c_contiguous
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header,
        {"descr": np.lib.format.dtype_to_descr(arr.dtype), "fortran_order": fortran,
         "shape": arr.shape},
    )
    data = arr.T if fortran else arr
    if data.size == 0:
        return [header.getvalue()]
    return [header.getvalue(), data.data.cast("B")]


class _BufferFile(io.RawIOBase):
    """A seekable read-only file over a buffer, so that ``zipfile`` reads only the directory."""

    def __init__(self, buf: memoryview) -> None:
        self._buf = buf
        self._pos = 0

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        base = {io.SEEK_SET: 0, io.SEEK_CUR: self._pos, io.SEEK_END: len(self._buf)}[whence]
        self._pos = max(0, base + offset)
        return self._pos

    def readinto(self, b: Any) -> int:
        view = memoryview(b).cast("B")
        chunk = self._buf[self._pos : self._pos + len(view)]
        view[: len(chunk)] = chunk
        self._pos += len(chunk)
        return len(chunk)

    def read(self, size: int | None = -1) -> bytes:
        end = len(self._buf) if size is None or size < 0 else self._pos + size
        chunk = bytes(self._buf[self._pos : end])
        self._pos += len(chunk)
        return chunk


def _member_data(buf: memoryview, info: zipfile.ZipInfo) -> memoryview:
    """The stored bytes of one member, as a view into the archive's buffer."""
    start = info.header_offset
    sig, name_len, extra_len = (
        buf[start : start + 4].tobytes(),
        *struct.unpack("<HH", buf[start + 26 : start + 30]),
    )
    if sig != b"PK\x03\x04":
        raise ValueError(f"NPZ answer: no local header for {info.filename!r}")
    data_start = start + 30 + name_len + extra_len
    data = buf[data_start : data_start + info.compress_size]
    if len(data) != info.compress_size:
        raise ValueError(f"NPZ answer: {info.filename!r} is truncated")
    return data


def _npy_array(data: memoryview, name: str) -> NDArray[Any]:
    """The array of an NPY file held in ``data``, as a view of it (no copy)."""
    head = io.BytesIO(data[: min(len(data), 65536 + 16)].tobytes())
    version = np.lib.format.read_magic(head)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(head)
    else:
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(head)
    if dtype.hasobject:
        raise ValueError(f"NPZ answer: member {name!r} holds objects")
    count = 1
    for n in shape:
        count *= n
    arr = np.frombuffer(data, dtype=dtype, count=count, offset=head.tell())
    return arr.reshape(shape[::-1]).T if fortran else arr.reshape(shape)


def read_npz(body: bytearray | bytes) -> tuple[dict[str, NDArray[Any]], Any]:
    """The members of an NPZ answer by name (without ``.npy``) and its ``response.json``.

    Stored members are views of ``body`` (writable when ``body`` is a ``bytearray``);
    a deflated one (not what the service writes) is inflated.
    """
    buf = memoryview(body).cast("B")
    arrays: dict[str, NDArray[Any]] = {}
    meta: Any = {}
    with zipfile.ZipFile(cast(Any, _BufferFile(buf))) as archive:
        for info in archive.infolist():
            data = _member_data(buf, info)
            if info.compress_type == zipfile.ZIP_DEFLATED:
                data = memoryview(bytearray(zlib.decompress(data, -15)))
            elif info.compress_type != zipfile.ZIP_STORED:
                raise ValueError(f"NPZ answer: unsupported compression of {info.filename!r}")
            if info.filename == "response.json":
                meta = json.loads(data.tobytes())
            elif info.filename.endswith(".npy"):
                arrays[info.filename[:-4]] = _npy_array(data, info.filename)
    return arrays, meta


def multipart_chunks(
    boundary: str, request: bytes | None, arrays: Sequence[tuple[str, NDArray[Any]]]
) -> list[bytes | memoryview]:
    """A ``multipart/form-data`` body: the ``request`` part, then one NPY part per array."""
    chunks: list[bytes | memoryview] = []
    sep = b"--" + boundary.encode("ascii")
    if request is not None:
        chunks.append(
            sep + b'\r\nContent-Disposition: form-data; name="request"\r\n'
            b"Content-Type: application/json\r\n\r\n" + request + b"\r\n"
        )
    for name, arr in arrays:
        disposition = f'Content-Disposition: form-data; name="{name}"; filename="{name}.npy"'
        chunks.append(
            sep + b"\r\n" + disposition.encode("ascii")
            + b"\r\nContent-Type: application/octet-stream\r\n\r\n"
        )
        chunks.extend(npy_chunks(arr))
        chunks.append(b"\r\n")
    chunks.append(sep + b"--\r\n")
    return chunks
