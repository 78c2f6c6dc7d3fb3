"""The binary FBX container: a tree of named records, each with typed values and children.

``parse(data)`` reads a binary FBX file (versions 7100 to 7700) into :class:`Record` trees;
``encode(records, version)`` writes them back. Values keep their FBX type codes (``I`` int32,
``L`` int64, ``C`` a byte, ``D`` double, ``S`` string, ``R`` raw bytes, lower case for arrays), so a file read
and written again holds the same tree. The layout follows Blender's FBX exporter
(``io_scene_fbx/encode_bin.py``) and ufbx's reader: a header, the top-level records, a null
record, and a footer.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MAGIC = b"Kaydara FBX Binary  \x00\x1a\x00"
FOOT_ID = b"\xfa\xbc\xab\x09\xd0\xc8\xd4\x66\xb1\x76\xfb\x83\x1c\xf7\x26\x7e"
FOOT_MAGIC = b"\xf8\x5a\x8c\x6a\xde\xf5\xd9\x7e\xec\xe9\x0c\xe3\x75\x8f\x29\x0b"
SCALARS = {"Y": "<h", "C": "<B", "I": "<i", "F": "<f", "D": "<d", "L": "<q"}
ARRAYS = {"f": np.float32, "d": np.float64, "l": np.int64, "i": np.int32, "b": np.bool_, "c": np.uint8}
ALWAYS_SENTINEL = {"AnimationStack", "AnimationLayer"}  # records FBX SDK readers expect a null record in


class TreeError(ValueError):
    """The bytes are not a binary FBX tree this module can read."""


@dataclass
class Record:
    """One FBX record: ``values`` are (type code, value) pairs; arrays are numpy arrays."""

    name: str
    values: list[tuple[str, Any]] = field(default_factory=list)
    children: list[Record] = field(default_factory=list)

    def child(self, name: str) -> Record | None:
        return next((c for c in self.children if c.name == name), None)

    def all(self, name: str) -> list[Record]:
        return [c for c in self.children if c.name == name]

    def value(self, i: int = 0) -> Any:
        return self.values[i][1]


def is_binary(data: bytes) -> bool:
    return data[: len(MAGIC)] == MAGIC


def version(data: bytes) -> int:
    return struct.unpack_from("<I", data, len(MAGIC))[0]


def parse(data: bytes) -> list[Record]:
    """The top-level records of a binary FBX file."""
    if not is_binary(data):
        raise TreeError("not a binary FBX file")
    wide = version(data) >= 7500
    records, pos = [], len(MAGIC) + 4
    while True:
        record, pos = _record(data, pos, wide)
        if record is None:
            return records
        records.append(record)


def _record(data: bytes, pos: int, wide: bool) -> tuple[Record | None, int]:
    head = "<QQQB" if wide else "<IIIB"
    try:
        end, count, _, name_len = struct.unpack_from(head, data, pos)
    except struct.error:
        raise TreeError(f"the record at byte {pos} is cut short") from None
    pos += struct.calcsize(head)
    if end == 0:
        return None, pos
    if end > len(data) or end < pos:
        raise TreeError(f"the record at byte {pos} ends outside the file")
    name = data[pos : pos + name_len].decode("utf-8", "replace")
    pos += name_len
    values = []
    for _ in range(count):
        code, pos = chr(data[pos]), pos + 1
        value, pos = _value(data, pos, code)
        values.append((code, value))
    children = []
    while pos < end:
        child, pos = _record(data, pos, wide)
        if child is None:
            break
        children.append(child)
    return Record(name, values, children), end


def _value(data: bytes, pos: int, code: str) -> tuple[Any, int]:
    if code in SCALARS:
        fmt = SCALARS[code]
        return struct.unpack_from(fmt, data, pos)[0], pos + struct.calcsize(fmt)
    if code in ("S", "R"):
        (n,) = struct.unpack_from("<I", data, pos)
        raw = bytes(data[pos + 4 : pos + 4 + n])
        if len(raw) != n:
            raise TreeError(f"a string at byte {pos} is cut short")
        return raw, pos + 4 + n
    if code in ARRAYS:
        count, encoding, length = struct.unpack_from("<III", data, pos)
        raw = data[pos + 12 : pos + 12 + length]
        if encoding == 1:
            raw = zlib.decompress(raw)
        dtype = np.dtype(ARRAYS[code]).newbyteorder("<")
        if len(raw) != count * dtype.itemsize:
            raise TreeError(f"an array at byte {pos} holds {len(raw)} bytes for {count} values")
        return np.frombuffer(raw, dtype=dtype).copy(), pos + 12 + length
    raise TreeError(f"unknown value type {code!r} at byte {pos - 1}")


def encode(records: list[Record], version: int) -> bytes:
    """A binary FBX file of ``records`` in ``version`` (7100 to 7700)."""
    wide = version >= 7500
    out = bytearray(MAGIC + struct.pack("<I", version))
    for r in records:
        _write(out, r, wide, top=True)
    out += _null(wide)
    out += FOOT_ID + b"\0" * 4
    out += b"\0" * (((len(out) + 15) & ~15) - len(out) or 16)
    out += struct.pack("<I", version) + b"\0" * 120 + FOOT_MAGIC
    return bytes(out)


def _null(wide: bool) -> bytes:
    return b"\0" * (25 if wide else 13)


def _write(out: bytearray, r: Record, wide: bool, top: bool = False) -> None:
    head = "<QQQB" if wide else "<IIIB"
    start = len(out)
    out += b"\0" * struct.calcsize(head)
    name = r.name.encode("utf-8")
    out += name
    props_start = len(out)
    for code, value in r.values:
        out += code.encode("ascii") + _encode_value(code, value)
    props_len = len(out) - props_start
    if r.children:
        for c in r.children:
            _write(out, c, wide)
        out += _null(wide)
    elif not r.values or r.name in ALWAYS_SENTINEL:
        out += _null(wide)
    struct.pack_into(head, out, start, len(out), len(r.values), props_len, len(name))


def _encode_value(code: str, value: Any) -> bytes:
    if code in SCALARS:
        return struct.pack(SCALARS[code], value)
    if code in ("S", "R"):
        raw = value.encode("utf-8") if isinstance(value, str) else bytes(value)
        return struct.pack("<I", len(raw)) + raw
    if code in ARRAYS:
        raw = np.ascontiguousarray(value, dtype=np.dtype(ARRAYS[code]).newbyteorder("<")).tobytes()
        count = len(raw) // np.dtype(ARRAYS[code]).itemsize
        packed, encoding = (zlib.compress(raw, 1), 1) if len(raw) > 128 else (raw, 0)
        return struct.pack("<III", count, encoding, len(packed)) + packed
    raise TreeError(f"unknown value type {code!r}")
