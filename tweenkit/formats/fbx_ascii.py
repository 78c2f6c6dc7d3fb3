"""ASCII FBX 7.x read into the record tree of :mod:`fbx_tree`, typed as a binary file holds it.

An ASCII file prints the same tree as a binary one, but without value types: ``1`` may be an
int32, an int64 id or a double, and ``"Model::Hips"`` is the binary name ``Hips\\x00\\x01Model``.
The types are restored from where a value stands, as the FBX SDK writes them: object ids,
connections and times as int64; Properties70 values by their property type; arrays by their
record's name; other whole numbers as int32 unless the record is a known double. So a file read
here and encoded by :func:`fbx_tree.encode` is a binary FBX file that ufbx and Blender read as
they read the ASCII one.
"""

from __future__ import annotations

import base64
import re
from typing import Any

import numpy as np

from tweenkit.formats.fbx_tree import Record, TreeError

_TOKEN = re.compile(
    r"""[ \t\r]*(?:
      (?P<newline>\n)
    | (?P<comment>;[^\n]*)
    | (?P<string>"[^"\n]*")
    | (?P<key>[A-Za-z_][\w|-]*)[ \t]*:
    | (?P<count>\*\d+)
    | (?P<open>\{) | (?P<close>\}) | (?P<comma>,)
    | (?P<bare>[^\s,{}";]+)
    )""",
    re.VERBOSE,
)
_WORD = r"""(?![^\s,{}";:*]*[ \t]*:)[^\s,{}";:*]+"""  # a bare value, not a record name
_LIST = re.compile(rf"[ \t\r\n]*({_WORD}(?:[ \t\r\n]*,[ \t\r\n]*{_WORD})+)")  # FBX 6's long lists, whole
_BLANK = re.compile(r"\s*\Z")
_NAMED = re.compile(r"(\w+)::(.*)$", re.DOTALL)

INT32_PROPS = {"int", "Integer", "enum", "Enum", "bool", "Bool", "Visibility Inheritance"}
INT64_PROPS = {"KTime", "ULongLong", "LongLong"}
INT64_SCALARS = {"RootNode", "Node", "LocalTime", "ReferenceTime", "Key"}  # ids and times outside Objects
DOUBLE_SCALARS = {"Default", "Link_DeformAcuracy", "ModelUVTranslation", "ModelUVScaling", "DeformPercent", "Weight"}
FLOAT_ARRAYS = {"KeyValueFloat", "KeyAttrDataFloat"}
INT32_ARRAYS = {
    "PolygonVertexIndex",
    "Edges",
    "Materials",
    "Indexes",
    "KeyAttrFlags",
    "KeyAttrRefCount",
    "Smoothing",
    "TextureId",
    "Visibility",
}
INT64_ARRAYS = {"KeyTime"}
DOUBLE_ARRAYS = {"Vertices", "Normals", "NormalsW", "Binormals", "Tangents", "UV", "Colors", "Weights"}
DOUBLE_ARRAYS |= {"Transform", "TransformLink", "TransformAssociateModel", "Matrix", "Points", "Knots", "FullWeights"}


def version(records: list[Record]) -> int:
    """The FBXVersion the file's header extension states (0 when it states none)."""
    header = next((r for r in records if r.name == "FBXHeaderExtension"), None)
    found = header.child("FBXVersion") if header is not None else None
    return int(found.value()) if found is not None and found.values else 0


def parse(data: bytes) -> list[Record]:
    """The top-level records of an ASCII FBX file, typed as :func:`fbx_tree.parse` gives them."""
    text = data.decode("utf-8", "replace").lstrip("\ufeff")
    records, pos = _records(text, 0, top=True)
    return [_typed(r, None) for r in records]


# --- the text -----------------------------------------------------------------------------------


def _records(text: str, pos: int, top: bool = False) -> tuple[list[Record], int]:
    """Records until a closing brace (or the end of the text at the top): (records, position after)."""
    out: list[Record] = []
    while True:
        kind, token, pos = _next(text, pos)
        if kind in ("newline", "comment"):
            continue
        if kind == "end":
            if top:
                return out, pos
            raise TreeError("a '{' is never closed")
        if kind == "close":
            if top:
                raise TreeError(f"a '}}' closes nothing (byte {pos})")
            return out, pos
        if kind != "key":
            raise TreeError(f"expected a record name at byte {pos}, found {token!r}")
        record, pos = _record(text, pos, token)
        out.append(record)


def _record(text: str, pos: int, name: str) -> tuple[Record, int]:
    """One record's values (raw tokens) and children, from just after its ``Name:``."""
    record = Record(name)
    expecting = True  # after the name or a comma a value may follow on the next line
    while True:
        run = _LIST.match(text, pos) if expecting else None
        if run:  # a list of bare values (numbers, key flags) taken in one step, across line ends
            record.values += [("bare", t.strip()) for t in run.group(1).split(",")]
            expecting, pos = False, run.end()
            continue
        kind, token, after = _next(text, pos)
        if kind in ("newline", "comment"):
            ahead = _ahead(text, after)
            if ahead != "comma" and (not expecting or ahead in ("key", "close", "open", "end")):
                return record, after  # a list goes on past a line end after a comma, or before one (FBX 6)
            pos = after
        elif kind == "open":
            record.children, pos = _records(text, after)
            return record, pos
        elif kind == "count":
            record.values.append(("array", _array(text, after, int(token[1:]))))
            pos = _skip_array(text, after)
            expecting = False
        elif kind == "comma":
            expecting, pos = True, after
        elif kind in ("string", "bare"):
            record.values.append((kind, token))
            expecting, pos = False, after
        elif kind in ("close", "end"):
            return record, pos
        else:  # a key: the record had no values and ends here
            return record, pos


def _ahead(text: str, pos: int) -> str:
    """The kind of the next token past line ends and comments."""
    while True:
        kind, _, after = _next(text, pos)
        if kind not in ("newline", "comment"):
            return kind
        pos = after


def _next(text: str, pos: int) -> tuple[str, str, int]:
    m = _TOKEN.match(text, pos)
    if m is None or m.end() == pos:
        if _BLANK.match(text, pos):
            return "end", "", len(text)
        raise TreeError(f"unreadable text at byte {pos}")
    kind = m.lastgroup
    token = m.group(kind)
    return kind, token, m.end()


def _array(text: str, pos: int, count: int) -> np.ndarray:
    """The numbers of ``*N { a: ... }`` as float64 (typed later by the record's name)."""
    start = text.find("{", pos)
    end = text.find("}", start)
    if start < 0 or end < 0:
        raise TreeError(f"an array at byte {pos} is not closed")
    body = text[start + 1 : end].strip()
    if body.startswith("a"):
        body = body.split(":", 1)[1] if ":" in body else ""
    values = _numbers([s for s in body.replace("\n", "").split(",") if s.strip()])
    if len(values) != count:
        raise TreeError(f"an array at byte {pos} holds {len(values)} values, not the {count} it states")
    return values


def _numbers(items: list[str]) -> np.ndarray:
    try:
        return np.array(items, dtype=np.float64) if items else np.zeros(0)
    except ValueError:
        raise TreeError("an array holds something that is not a number") from None


def _skip_array(text: str, pos: int) -> int:
    return text.find("}", text.find("{", pos)) + 1


# --- types --------------------------------------------------------------------------------------


def _typed(record: Record, parent: str | None) -> Record:
    """``record`` with each raw token turned into the (type code, value) a binary file holds."""
    if is_array(record.name) and record.values and all(k == "bare" for k, _ in record.values):  # FBX 6: a, b, c
        numbers = _numbers([t for _, t in record.values])
        return Record(record.name, [array_value(record.name, numbers)], [_typed(c, record.name) for c in record.children])
    values = [_value(record, parent, i, kind, token) for i, (kind, token) in enumerate(record.values)]
    return Record(record.name, values, [_typed(c, record.name) for c in record.children])


def _value(record: Record, parent: str | None, i: int, kind: str, token: Any) -> tuple[str, Any]:
    name = record.name
    if kind == "array":
        return array_value(name, token)
    if kind == "string":
        s = token[1:-1].replace("&quot;", '"')
        if name == "Content":
            return "R", base64.b64decode(s) if s else b""
        if _holds_a_name(name, parent, i):
            m = _NAMED.match(s)
            if m:
                s = f"{m.group(2)}\x00\x01{m.group(1)}"
        return "S", s.encode("utf-8")
    n = _number(token)
    if n is None:
        return ("C", ord(token)) if len(token) == 1 else ("S", token.encode("utf-8"))  # Shading: Y, Type: C
    whole = isinstance(n, int)
    if (name == "P" and i >= 4) or (name == "Property" and i >= 3):  # Properties70 / FBX 6's Properties60
        ptype = record.values[1][1][1:-1] if len(record.values) > 1 else ""
        if ptype in INT64_PROPS and whole:
            return "L", n
        if ptype in INT32_PROPS and whole:
            return "I", n
        return "D", float(n)
    if not whole or name in DOUBLE_SCALARS:
        return "D", float(n)
    an_id = (parent == "Objects" and i == 0) or (name == "C" and i in (1, 2)) or (name == "Document" and i == 0)
    if an_id or name in INT64_SCALARS:
        return "L", n
    return ("I", n) if -(2**31) <= n < 2**31 else ("L", n)


def _number(token: str) -> int | float | None:
    """A bare value as a whole number, a decimal one, or None (a letter or a word)."""
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return float(token)
    except ValueError:
        return None


def _holds_a_name(name: str, parent: str | None, i: int) -> bool:
    """Where a binary file holds an object's name as ``Name\\x00\\x01Class`` (an ASCII one ``Class::Name``):
    the objects themselves (FBX 7 after the id, FBX 6 first), SceneInfo, and FBX 6's name references."""
    return (
        (parent in ("Objects", "Relations") and i <= 1)
        or (name == "SceneInfo" and i == 0)
        or (name == "Connect" and i in (1, 2))
        or (name in ("Node", "Media") and i == 0)
        or (name == "Model" and parent == "Take" and i == 0)
    )


def is_array(name: str) -> bool:
    """Whether a record of this name holds one array (FBX 6 writes it as a list of numbers)."""
    return name in DOUBLE_ARRAYS | FLOAT_ARRAYS | INT32_ARRAYS | INT64_ARRAYS or name.endswith("Index")


def array_value(name: str, values: np.ndarray) -> tuple[str, np.ndarray]:
    """The array typed as a binary FBX 7 file holds a record of this name."""
    if name in INT64_ARRAYS:
        return "l", values.astype(np.int64)
    if name in INT32_ARRAYS or name.endswith("Index"):
        return "i", values.astype(np.int32)
    if name in FLOAT_ARRAYS:
        return "f", values.astype(np.float32)
    return "d", values
