"""Uncompressed ``.npz`` files written piece by piece and read header first.

A ``.npz`` is a zip archive of ``.npy`` members. :func:`write_npz` writes it uncompressed
(``ZIP_STORED``): zlib at the default level cost 14 of 20 profiled seconds of a 100 s run and saved
little on floating-point series. A member may be given as :class:`Pieces` (its shape, dtype and an
iterable of row blocks), so a long run's results are assembled from its checkpoint parts with one
part in memory at a time. :func:`read_headers` reads every member's shape and dtype without
touching its data, so a reader can refuse a wrong or oversized array before loading it, and
:func:`read_member` can map a stored member into memory instead of reading it.
"""

from __future__ import annotations

import math
import mmap
import os
import struct
import zipfile
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Pieces", "Header", "write_npz", "verify_crcs", "read_headers", "read_member"]

fmt = np.lib.format


@dataclass(frozen=True)
class Pieces:
    """A member written from row blocks: ``blocks()`` yields arrays whose rows stack to ``shape``."""

    shape: tuple
    dtype: np.dtype
    blocks: Callable[[], Iterable[np.ndarray]]


@dataclass(frozen=True)
class Header:
    """What the ``.npy`` header of a member says, and where its data start (stored members only)."""

    shape: tuple
    dtype: np.dtype
    fortran: bool
    stored: bool           # uncompressed (ZIP_STORED): can be memory-mapped
    data_offset: int       # byte offset of the data in the archive file (-1 if compressed)
    file_size: int         # uncompressed size of the member [bytes]

    @property
    def nbytes(self) -> int:
        return math.prod(self.shape) * self.dtype.itemsize


ALIGN = 64  # the data of every member start on a multiple of 64 bytes (numpy's own ARRAY_ALIGN)
_PAD_ID = 0x6565  # a private zip extra-field id ("ee") that only pads


def _aligned_info(zf: zipfile.ZipFile, name: str) -> zipfile.ZipInfo:
    """A ZipInfo whose local header is padded (with an extra field) so that the member's bytes start
    at a multiple of ALIGN: numpy pads the .npy header to ALIGN, so the array data are then aligned
    and can be memory-mapped as an aligned array (scipy's splines refuse unaligned ones)."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_STORED
    start = zf.fp.tell() + 30 + len(name.encode("utf-8")) + 20  # local header + name + the zip64 extra
    pad = (-(start + 4)) % ALIGN
    info.extra = struct.pack("<HH", _PAD_ID, pad) + b"\0" * pad
    return info


def _write_member(zf: zipfile.ZipFile, name: str, value):
    with zf.open(_aligned_info(zf, name + ".npy"), "w", force_zip64=True) as fh:
        if not isinstance(value, Pieces):
            fmt.write_array(fh, np.asanyarray(value), allow_pickle=False)
            return
        dtype = np.dtype(value.dtype)
        fmt.write_array_header_1_0(fh, {"descr": fmt.dtype_to_descr(dtype), "fortran_order": False,
                                        "shape": tuple(value.shape)})
        rows, row_shape = 0, tuple(value.shape[1:])
        for block in value.blocks():
            block = np.ascontiguousarray(block, dtype=dtype)
            if block.shape[1:] != row_shape:
                raise ValueError(f"{name}: a block of shape {block.shape} does not stack to {value.shape}")
            if block.size:  # an empty block (e.g. a controller with no state: (N, 0)) has no bytes
                fh.write(memoryview(block).cast("B"))
            rows += block.shape[0]
        if rows != value.shape[0]:
            raise ValueError(f"{name}: the blocks hold {rows} rows, the header says {value.shape[0]}")


def write_npz(fh, arrays: dict) -> dict[str, int]:
    """Write ``arrays`` (name → ndarray or :class:`Pieces`) as an uncompressed ``.npz`` into ``fh``;
    returns each member's CRC-32 by name (the zip's own, of the ``.npy`` bytes: header and data)."""
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, value in arrays.items():
            _write_member(zf, name, value)
    return {info.filename[:-4]: info.CRC for info in zf.infolist()}


def verify_crcs(path) -> dict[str, int]:
    """Check every member of the archive at ``path`` against the CRC-32 of the central directory, and
    return the CRCs by member name. A stored member's bytes are the ``.npy`` header and data found by
    its local header's name and extra lengths — where :func:`read_member`'s memory map finds them —
    and are hashed straight from a memory map (≈3 GB/s, no copy); other members are read through
    zipfile, which checks them itself. Not covered, as inert: the headers' timestamps, version and
    attribute fields, the padding extra field's zero bytes.

    Raises ``ValueError`` naming the member whose bytes do not match (or a malformed archive)."""
    out, name = {}, None
    try:
        with open(path, "rb") as fh, zipfile.ZipFile(fh) as zf:
            size = os.fstat(fh.fileno()).st_size
            mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if size else None
            try:
                for info in zf.infolist():
                    name = info.filename
                    if info.compress_type == zipfile.ZIP_STORED and mm is not None:
                        signature, local_name, start = _local_header(mm, info)
                        if signature != b"PK\x03\x04" or start < 0:
                            raise ValueError("its local header is damaged")
                        if local_name != info.orig_filename.encode("utf-8"):
                            raise ValueError("its local header names another file")
                        if start + info.file_size > size:
                            raise ValueError("it runs past the end of the file")
                        with memoryview(mm)[start:start + info.file_size] as view:
                            crc = zlib.crc32(view)
                        if crc != info.CRC:
                            raise ValueError(f"Bad CRC-32 (computed {crc:08x}, the directory says {info.CRC:08x})")
                    else:
                        with zf.open(info) as member:
                            while member.read(1 << 24):
                                pass
                    out[info.filename.removesuffix(".npy")] = info.CRC
            finally:
                if mm is not None:
                    mm.close()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError, struct.error) as exc:
        where = f"member {name}: " if name else ""
        raise ValueError(f"{where}{exc}") from None
    return out


def _local_header(fh, info: zipfile.ZipInfo) -> tuple[bytes, bytes, int]:
    """(signature, name, data offset) of a member's local file header (30 bytes + name + extra): where a
    stored member's bytes start. ``fh`` the archive opened for reading, or a memory map of it."""
    fh.seek(info.header_offset)
    local = fh.read(30)
    if len(local) < 30:
        return local[:4], b"", -1
    name_len, extra_len = struct.unpack("<HH", local[26:30])
    return local[:4], fh.read(name_len), info.header_offset + 30 + name_len + extra_len


def _data_offset(fh, info: zipfile.ZipInfo) -> int:
    """Offset of a stored member's bytes (:func:`_local_header`)."""
    return _local_header(fh, info)[2]


def read_headers(path) -> dict[str, Header]:
    """The header of every ``.npy`` member of the archive at ``path``, by name (no data read).

    Raises ``ValueError`` for a member that is not a readable ``.npy`` (or holds Python objects).
    """
    path = Path(path)
    out = {}
    with open(path, "rb") as raw, zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            name = info.filename[:-4]
            with zf.open(info) as fh:
                try:
                    version = fmt.read_magic(fh)
                    read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
                    shape, fortran, dtype = read(fh)
                except Exception as exc:  # noqa: BLE001 - any malformed header means "not ours"
                    raise ValueError(f"{name}: not a readable .npy member ({exc})") from None
                header_len = fh.tell()
            if dtype.hasobject:
                raise ValueError(f"{name}: holds Python objects (pickles are never loaded)")
            stored = info.compress_type == zipfile.ZIP_STORED
            offset = _data_offset(raw, info) + header_len if stored else -1
            out[name] = Header(tuple(shape), dtype, bool(fortran), stored, offset, info.file_size)
            if info.file_size < header_len + out[name].nbytes:
                raise ValueError(f"{name}: the member holds {info.file_size} bytes, fewer than its header's "
                                 f"shape {tuple(shape)} of {dtype} needs")
    return out


def read_member(path, name: str, header: Header, *, mmap: bool = False) -> np.ndarray:
    """The array of member ``name``; memory-mapped read-only when ``mmap`` and the member is stored."""
    path = Path(path)
    if mmap and header.stored and header.nbytes > 0 and header.data_offset % header.dtype.alignment == 0:
        return np.memmap(path, dtype=header.dtype, mode="r", offset=header.data_offset, shape=header.shape,
                         order="F" if header.fortran else "C")
    with zipfile.ZipFile(path) as zf, zf.open(name + ".npy") as fh:
        return fmt.read_array(fh, allow_pickle=False)
