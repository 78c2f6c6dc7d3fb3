"""BVH (Biovision Hierarchy) reader and writer.

Any ROOT/JOINT/End Site hierarchy, 3 or 6 (or any mix of position and rotation) channels
per joint, any Euler order per joint as its CHANNELS line lists it. The MOTION block is
parsed and written whole with numpy, not value by value.

A channel ``Xposition`` replaces the joint's OFFSET x while animated (the LaFAN1
convention). A read clip keeps in ``clip.meta.bvh`` (a :class:`~tweenkit.core.meta.BvhLayout`) the
channel layout, the frame time string and the Euler angles as read, so that writing it back
reproduces every value.
"""

from __future__ import annotations

import io
import math
import re
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from tweenkit.core import quat
from tweenkit.core.clip import Clip, Skeleton
from tweenkit.core.meta import BvhLayout, ClipMeta
from tweenkit.core.timeline import blocks
from tweenkit.errors import FormatError, InputWarning
from tweenkit.formats.document import Document

POSITION_CHANNELS = {"xposition": 0, "yposition": 1, "zposition": 2}
ROTATION_CHANNELS = {"xrotation": "X", "yrotation": "Y", "zrotation": "Z"}
_FRAME_TIME = re.compile(rb"^[ \t]*Frame Time:[^\n]*$", re.IGNORECASE | re.MULTILINE)
_FIRST_WORD = re.compile(rb"\s*(\S+)")
SAME_ROTATION_RAD = 1e-6  # ~6e-5 degrees: float32 quaternions and angles agree to a few 1e-7
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-5, 3600.0  # 100,000 fps to a frame an hour: past either, the times are no motion's
LARGEST_VALUE = 1e30  # a channel value beyond this is no pose's (and sums of such overflow)
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


# --- reading ---------------------------------------------------------------------------


def _parse_hierarchy(lines: list[str], path: Path):
    """Parse HIERARCHY lines. Returns (names, parents, offsets, channels, end_sites, motion_line)."""
    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []  # joint index per open brace; -2 marks an End Site block
    pending: int | None = None
    i = 0
    while i < len(lines):
        tokens = lines[i].split()
        i += 1
        if not tokens:
            continue
        key = tokens[0].upper()
        if key == "HIERARCHY":
            continue
        if key in ("ROOT", "JOINT"):
            if len(tokens) < 2:
                raise FormatError(f"line {i}: {tokens[0]} without a name", path)
            if key == "ROOT" and stack:
                raise FormatError(f"line {i}: ROOT inside another joint", path)
            parent = next((s for s in reversed(stack) if s >= 0), -1)
            if key == "JOINT" and parent < 0:
                raise FormatError(f"line {i}: JOINT outside a ROOT", path)
            names.append(" ".join(tokens[1:]))
            parents.append(parent)
            offsets.append([0.0, 0.0, 0.0])
            channels.append([])
            pending = len(names) - 1
        elif key == "END":
            pending = -2
        elif key == "{":
            if pending is None:
                raise FormatError(f"line {i}: '{{' without a joint", path)
            stack.append(pending)
            pending = None
        elif key == "}":
            if not stack:
                raise FormatError(f"line {i}: unbalanced '}}'", path)
            stack.pop()
        elif key == "OFFSET":
            values = _floats(tokens[1:4], path, f"line {i}: OFFSET")
            if len(values) != 3:
                raise FormatError(f"line {i}: OFFSET needs 3 values", path)
            if stack and stack[-1] == -2:
                owner = next((s for s in reversed(stack) if s >= 0), None)
                if owner is not None:
                    end_sites[owner] = np.array(values)
            elif stack:
                offsets[stack[-1]] = values
        elif key == "CHANNELS":
            if not stack or stack[-1] < 0:
                raise FormatError(f"line {i}: CHANNELS outside a joint", path)
            try:
                count = int(tokens[1])
            except (IndexError, ValueError):
                raise FormatError(f"line {i}: CHANNELS needs a count", path) from None
            chans = tokens[2:]
            if len(chans) != count:
                raise FormatError(f"line {i}: CHANNELS says {count} but lists {len(chans)}", path)
            for c in chans:
                if c.lower() not in POSITION_CHANNELS and c.lower() not in ROTATION_CHANNELS:
                    raise FormatError(f"line {i}: unknown channel {c!r} on joint {names[stack[-1]]!r}", path)
            lowered = [c.lower() for c in chans]
            if len(set(lowered)) != len(lowered):
                raise FormatError(f"line {i}: joint {names[stack[-1]]!r} lists a channel twice ({' '.join(chans)})", path)
            channels[stack[-1]] = chans
        elif key == "MOTION":
            if stack:
                raise FormatError(f"line {i}: MOTION before the hierarchy is closed", path)
            return names, parents, offsets, channels, end_sites, i
        else:
            raise FormatError(f"line {i}: unexpected {tokens[0]!r} in HIERARCHY", path)
    raise FormatError("no MOTION section", path)


def _floats(tokens: list[str], path: Path, where: str) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        raise FormatError(f"{where}: non-numeric value", path) from None
    for t, v in zip(tokens, values):
        if not math.isfinite(v):
            raise FormatError(f"{where}: {t[:24]!r} is not finite", path)
    return values


def _parse_motion(lines: list[str], start: int, body: io.BytesIO, num_channels: int, path: Path):
    """Parse ``Frames:``/``Frame Time:`` and the data block ``body`` (the text after them).

    Returns (data (T, C), frame_time str). The block is parsed in one numpy call; only a
    block that does not parse cleanly is walked line by line, to name the bad frame.
    """
    header: dict[str, str] = {}
    time_line = start
    for i, raw in enumerate(lines[start:], start):
        line = raw.strip()
        if not line:
            continue
        if line.lower().startswith("frames:"):
            header["frames"] = line.split(":", 1)[1].strip()
        elif line.lower().startswith("frame time:"):
            header["time"] = line.split(":", 1)[1].strip()
            time_line = i + 1
        else:
            raise FormatError(f"expected 'Frames:' and 'Frame Time:' after MOTION, got {line[:40]!r}", path)
    if "frames" not in header or "time" not in header:
        raise FormatError("MOTION lacks 'Frames:' or 'Frame Time:'", path)
    try:
        frames = int(header["frames"])
        frame_time = float(header["time"])
    except ValueError:
        raise FormatError("MOTION header: Frames must be an integer and Frame Time a number", path) from None
    if frames < 1 or not frame_time > 0:
        raise FormatError(f"MOTION header: {frames} frames at frame time {header['time']}", path)
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise FormatError(
            f"line {time_line}: Frame Time {header['time'][:24]} is not a plausible rate "
            f"({1 / MAX_FRAME_TIME:g} to {1 / MIN_FRAME_TIME:,.0f} frames per second)",
            path,
        )
    if num_channels == 0:
        return np.zeros((frames, 0)), header["time"]
    data = parse_block(body, frames, num_channels, path)
    if len(data) > frames:  # some exporters write one row more than they count: keep every row
        warnings.warn(
            InputWarning(f"Frames: says {frames}, the MOTION block holds {len(data)} rows: all {len(data)} read"), stacklevel=2
        )
    return data, header["time"]


def parse_block(body: str | bytes | io.BytesIO, frames: int, num_channels: int, path: str | Path = "<bvh>") -> np.ndarray:
    """The MOTION rows ``body`` (text, bytes, or a binary stream at their start) as a (T, C) array,
    in one call of numpy's C text parser (T >= ``frames``).

    (On the real clips ``np.loadtxt`` on bytes measured 1.75x ``np.fromstring``.)"""
    if isinstance(body, io.BytesIO):
        stream, start = body, body.tell()
    else:
        stream, start = (io.BytesIO(body) if isinstance(body, bytes) else io.StringIO(body)), 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            data = np.loadtxt(stream, dtype=np.float64, ndmin=2)
        except (ValueError, UserWarning):
            data = None
    # NaN fails the comparison, so this passes exactly when every value is finite and of plausible size.
    if (
        data is not None
        and data.shape[0] >= frames
        and data.shape[1] == num_channels
        and (data.size == 0 or np.abs(data).max() <= LARGEST_VALUE)
    ):
        return data
    stream.seek(start)
    text = stream.read()
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    rows = [r for r in text.splitlines() if r.strip()]
    if len(rows) < frames:
        raise FormatError(f"truncated MOTION block: header says {frames} frames, found {len(rows)}", path)
    _diagnose(rows, num_channels, Path(path))


def _diagnose(rows: list[str], num_channels: int, path: Path) -> None:
    """Slow path, only for a broken block: name the first bad frame."""
    for k, row in enumerate(rows):
        tokens = row.split()
        if len(tokens) != num_channels:
            raise FormatError(f"frame {k} has {len(tokens)} values, expected {num_channels}", path)
        for t in tokens:
            if not _NUMBER.match(t):
                raise FormatError(f"frame {k}: non-numeric value {t[:20]!r}", path)
            if not math.isfinite(float(t)) or abs(float(t)) > LARGEST_VALUE:
                raise FormatError(f"frame {k}: {t[:20]!r} is not finite or beyond any pose's values ({LARGEST_VALUE:g})", path)
    raise FormatError("MOTION block holds values that are not finite", path)


def read_bvh(path: str | Path) -> Clip:
    """Read a BVH file into a :class:`Clip` (local quaternions, local translations)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FormatError("no such file", path) from None
    except OSError as e:
        raise FormatError(f"cannot read: {e.strerror}", path) from None
    parsed = parse_channels(raw, path)
    del raw  # a long clip's text goes before its rotations are made
    return _clip_from_channels(*parsed)


def parse_bvh(text: str | bytes, path: str | Path = "<bvh>") -> Clip:
    """Parse BVH text (or the file's bytes) into a Clip; ``path`` names the source in errors."""
    return _clip_from_channels(*parse_channels(text, path))


def parse_channels(text: str | bytes, path: str | Path = "<bvh>") -> tuple[Skeleton, list[list[str]], np.ndarray, str]:
    """Parse BVH text or bytes to (skeleton, channel names per joint, (T, C) values, frame time).

    Only the hierarchy is decoded and walked in Python; the MOTION block goes to numpy's C
    parser as it is."""
    path = Path(path)
    raw = text.encode("utf-8") if isinstance(text, str) else text
    first = _FIRST_WORD.match(raw)
    if first is None:
        raise FormatError("empty file", path)
    if first.group(1).upper() != b"HIERARCHY":
        raise FormatError("not a BVH file (it does not start with HIERARCHY)", path)
    ft = _FRAME_TIME.search(raw)
    head = raw[: ft.end()] if ft else raw
    body = io.BytesIO(raw)  # shares the bytes (no copy of a long MOTION block)
    body.seek(ft.end() if ft else len(raw))
    lines = head.decode("utf-8", errors="replace").splitlines()
    names, parents, offsets, channels, end_sites, motion_at = _parse_hierarchy(lines, path)
    if not names:
        raise FormatError("no ROOT joint", path)
    num_channels = sum(len(c) for c in channels)
    data, frame_time = _parse_motion(lines, motion_at, body, num_channels, path)
    return Skeleton(names, np.array(parents), np.array(offsets), end_sites=end_sites), channels, data, frame_time


def _layout(channels: list[list[str]]):
    """Column indices: pos_cols (J, 3) (-1 if absent), rot_cols (J, 3), orders (J,)."""
    J = len(channels)
    pos_cols = -np.ones((J, 3), dtype=np.int64)
    rot_cols = -np.ones((J, 3), dtype=np.int64)
    orders = []
    col = 0
    for j, chans in enumerate(channels):
        order = ""
        for c in chans:
            lc = c.lower()
            if lc in POSITION_CHANNELS:
                pos_cols[j, POSITION_CHANNELS[lc]] = col
            else:
                rot_cols[j, len(order)] = col
                order += ROTATION_CHANNELS[lc]
            col += 1
        orders.append(order)
    return pos_cols, rot_cols, orders


def _clip_from_channels(skeleton: Skeleton, channels, data: np.ndarray, frame_time: str) -> Clip:
    T, J = data.shape[0], skeleton.num_joints
    pos_cols, rot_cols, orders = _layout(channels)
    positions = np.broadcast_to(skeleton.offsets, (T, J, 3)).copy()
    has_pos = pos_cols >= 0
    jj, aa = np.nonzero(has_pos)
    positions[:, jj, aa] = data[:, pos_cols[jj, aa]]
    rotations = np.tile(quat.IDENTITY, (T, J, 1))
    euler = np.zeros((T, J, 3))
    for order in set(orders):
        js = [j for j, o in enumerate(orders) if o == order]
        if not order:
            continue
        if len(order) != 3 or len(set(order)) != 3:
            raise FormatError(f"joint {skeleton.names[js[0]]!r}: rotation channels {order!r} are not three distinct axes")
        for b in blocks(T):
            angles = data[b][:, rot_cols[js]]  # (frames, n, 3) in channel order
            euler[b, js] = angles
            rotations[b, js] = quat.from_euler(angles, order)
    layout = BvhLayout(channels, frame_time, euler, bool(np.all(np.abs(euler) <= 180.0 + 1e-9)), euler[0] if len(euler) else None)
    return Clip(
        skeleton, rotations, positions, fps=1.0 / float(frame_time), translated=has_pos.any(axis=1), meta=ClipMeta(bvh=layout)
    )


# --- writing ---------------------------------------------------------------------------


def default_channels(clip: Clip) -> list[list[str]]:
    """Channel layout for a clip that did not come from BVH: ZXY rotations, positions where translated."""
    out = []
    for j in range(clip.skeleton.num_joints):
        rot = ["Zrotation", "Xrotation", "Yrotation"]
        out.append((["Xposition", "Yposition", "Zposition"] if clip.translated[j] else []) + rot)
    return out


def clip_to_channels(
    clip: Clip, frames: slice = slice(None), previous: np.ndarray | None = None
) -> tuple[np.ndarray, list[list[str]]]:
    """The channel block of a clip's ``frames`` (rows, C) in its BVH layout (the source's, or ZXY).
    ``previous`` is the row before ``frames`` when the clip is written a block at a time: unwrapped
    angles go on from it."""
    bvh = clip.meta.bvh
    channels = bvh.channels if bvh else default_channels(clip)
    T, J = clip.num_frames, clip.skeleton.num_joints
    rotations, positions = clip.rotations[frames], clip.positions[frames]
    pos_cols, rot_cols, orders = _layout(channels)
    C = sum(len(c) for c in channels)
    data = np.zeros((len(rotations), C))
    jj, aa = np.nonzero(pos_cols >= 0)
    data[:, pos_cols[jj, aa]] = positions[:, jj, aa]
    reference = bvh.reference(T, J) if bvh else None
    reference = reference[frames] if reference is not None else None
    for order in set(orders):
        if not order:
            continue
        js = [j for j, o in enumerate(orders) if o == order]
        ref = reference[:, js] if reference is not None else None
        angles = quat.to_euler(rotations[:, js], order, reference=ref)
        if ref is not None:
            # Where the reference angles are this very rotation (within float32 storage, as
            # after a trip through USD or glTF), they are its exact values: write them. Only
            # angles a little off the reference need the check (near gimbal lock a float32
            # rotation's angles move by more than their storage error).
            gap = np.abs(angles - ref).max(axis=-1)
            idx = np.nonzero((gap > 1e-9) & (gap < 1.0))
            if len(idx[0]):
                same = quat.angle(quat.from_euler(ref[idx], order), rotations[:, js][idx]) < SAME_ROTATION_RAD
                hit = tuple(i[same] for i in idx)
                angles[hit] = ref[hit]
        if ref is None and not (bvh and bvh.euler_wrapped):
            angles = np.unwrap(angles, period=360.0, axis=0)
            start = (
                previous[rot_cols[js]]
                if previous is not None
                else bvh.euler_start[js]
                if bvh and bvh.euler_start is not None
                else None
            )
            if start is not None and len(angles):
                angles += 360.0 * np.round((np.asarray(start) - angles[0]) / 360.0)
        data[:, rot_cols[js]] = angles
    return data, channels


def _header(skeleton: Skeleton, channels: list[list[str]]) -> str:
    out = ["HIERARCHY"]
    J = skeleton.num_joints

    def fmt(v) -> str:
        return " ".join(f"{x:.6f}" for x in v)

    children: list[list[int]] = [[] for _ in range(J)]
    for j in range(J):
        if skeleton.parents[j] >= 0:
            children[skeleton.parents[j]].append(j)
    # Depth first without recursion (a chain thousands of joints deep is still a BVH file).
    stack: list[tuple[int, int, bool]] = [(r, 0, False) for r in reversed(range(J)) if skeleton.parents[r] < 0]
    while stack:
        j, depth, closing = stack.pop()
        ind = "\t" * depth
        if closing:
            if j in skeleton.end_sites or not children[j]:
                end = skeleton.end_sites.get(j, np.zeros(3))
                out.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {fmt(end)}", f"{ind}\t}}"])
            out.append(f"{ind}}}")
            continue
        out.append(f"{ind}{'ROOT' if skeleton.parents[j] < 0 else 'JOINT'} {skeleton.names[j]}")
        out.append(f"{ind}{{")
        out.append(f"{ind}\tOFFSET {fmt(skeleton.offsets[j])}")
        if channels[j]:
            out.append(f"{ind}\tCHANNELS {len(channels[j])} {' '.join(channels[j])}")
        stack.append((j, depth, True))
        stack.extend((c, depth + 1, False) for c in reversed(children[j]))
    return "\n".join(out) + "\n"


def format_block(data: np.ndarray, decimals: int = 6) -> str:
    """The MOTION rows as text, ``%.{decimals}f`` values separated by spaces, one row a line.

    Vectorised: values are rounded to fixed point, their digits laid out in a byte matrix
    (one row per value, right-aligned), and the padding squeezed out in one pass.
    """
    T, C = data.shape
    if C == 0:
        return "\n" * T
    x = data.ravel()
    scale = 10**decimals
    fixed = np.round(np.abs(x) * scale).astype(np.int64)
    negative = (x < 0) & (fixed > 0)
    whole, frac = np.divmod(fixed, scale)
    if whole.max(initial=0) < 2**31:
        whole, frac = whole.astype(np.int32), frac.astype(np.int32)
    digits = np.ones(len(x), dtype=np.int8)
    for p in range(1, 19):
        more = whole >= 10**p
        if not more.any():
            break
        digits += more
    width = int(digits.max())
    pad = 0  # a byte that never occurs in the output
    cols = 1 + width + 1 + decimals + 1  # sign, integer digits, point, fraction, separator
    out = np.full((len(x), cols), pad, dtype=np.uint8)
    rest = whole.copy()
    for p in range(width):
        col = width - p  # column 1..width holds integer digits, units at column `width`
        rest, d = np.divmod(rest, 10)
        out[:, col] = np.where(digits > p, d.astype(np.uint8) + 48, pad)
    rows = np.nonzero(negative)[0]
    out[rows, width - digits[rows]] = ord("-")
    out[:, width + 1] = ord(".")
    rest = frac
    for p in range(decimals):
        rest, d = np.divmod(rest, 10)
        out[:, width + 1 + decimals - p] = d.astype(np.uint8) + 48
    out[:, -1] = ord(" ")
    out[C - 1 :: C, -1] = ord("\n")
    return out[out != pad].tobytes().decode("ascii")


def bvh_parts(clip: Clip) -> Iterator[str]:
    """The BVH file for a clip, piece by piece: the header, then the MOTION rows a block at a time."""
    channels = clip.meta.bvh.channels if clip.meta.bvh else default_channels(clip)
    step = clip.frame_step()
    frame_time = clip.meta.bvh.frame_time if clip.meta.bvh else None
    if frame_time is None or abs(float(frame_time) - step) > 1e-6:
        frame_time = f"{step:.8f}"
    yield _header(clip.skeleton, channels) + f"MOTION\nFrames: {clip.num_frames}\nFrame Time: {frame_time}\n"
    previous = None
    for frames in blocks(clip.num_frames):  # the text of a long clip is never all in memory at once
        data, _ = clip_to_channels(clip, frames, previous)
        previous = data[-1] if len(data) else previous
        yield format_block(data)


def bvh_text(clip: Clip) -> str:
    """The whole BVH file for a clip."""
    return "".join(bvh_parts(clip))


def write_bvh(clip: Clip, path: str | Path) -> None:
    """Write ``clip`` as BVH to ``path`` (the caller handles atomic replacement)."""
    with open(path, "w") as f:
        f.writelines(bvh_parts(clip))


def load_bvh(path: Path) -> Document:
    clip = read_bvh(path)
    return Document(path, "bvh", [clip])


def save_bvh(doc: Document, path: Path, final: Path) -> None:
    """Registry writer: the document's one clip as BVH."""
    write_bvh(doc.single(final), path)


EVEN_FRAMES = True  # every frame one Frame Time after the last: a key between grid frames cannot be kept as it is
readers = {"bvh": load_bvh}
writers = {"bvh": save_bvh}
