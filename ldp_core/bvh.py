"""Read and write BVH files of the 22-joint FZJ Push skeleton.

File side: millimetres, Euler angles in degrees, CRLF line ends, one ``ROOT joint_0`` with
channels ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``, every other joint
``Zrotation Yrotation Xrotation`` (local ``R = Rz·Ry·Rx``), leaf joints closed by a
zero-length ``End Site`` that is not a joint. Core side (``Motion``): metres and rotation
matrices, frame time in seconds (60 Hz in the data).

Any other hierarchy raises ``SkeletonMismatchError``; unreadable files raise ``DataError``.
"""

from __future__ import annotations

import io
import os
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DataError, SceneError, SkeletonMismatchError
from .fileio import write_atomic
from .rotations import euler_zyx_deg_to_matrix, matrix_to_euler_zyx_deg
from .skeleton import DT, JOINT_NAMES, NUM_JOINTS, PARENTS

MM_PER_M = 1000.0
ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
#: Values per frame line: root position + 22 × (z, y, x) angles.
VALUES_PER_FRAME = 3 + 3 * NUM_JOINTS
#: Longest frame time a BVH may declare (s): one frame per second.
MAX_FRAME_TIME = 1.0
#: Largest BVH file read (bytes): an hour at 60 fps of the FZJ skeleton is ~150 MB.
MAX_BVH_BYTES = 512 * 2**20


@dataclass(frozen=True, eq=False)
class Motion:
    """Motion of one person on the FZJ skeleton.

    offsets: ``(22, 3)`` bone offsets in the parent frame (m); root_positions: ``(T, 3)`` root
    translation (m); rotations: ``(T, 22, 3, 3)`` local rotation matrices; frame_time: s.
    The arrays are copied to read-only float64 so a cached ``Motion`` cannot be changed.
    """

    offsets: np.ndarray
    root_positions: np.ndarray
    rotations: np.ndarray
    frame_time: float = DT

    def __post_init__(self) -> None:
        offsets = np.array(self.offsets, dtype=np.float64)
        root = np.array(self.root_positions, dtype=np.float64)
        rot = np.array(self.rotations, dtype=np.float64)
        if offsets.shape != (NUM_JOINTS, 3):
            raise SkeletonMismatchError(f"Motion offsets: expected (22, 3), got {offsets.shape}")
        if root.ndim != 2 or root.shape[1] != 3 or root.shape[0] < 1:
            raise SceneError(
                f"Motion root_positions: expected (T, 3) with T >= 1, got {root.shape}"
            )
        if rot.shape != (root.shape[0], NUM_JOINTS, 3, 3):
            raise SceneError(
                f"Motion rotations: expected {(root.shape[0], NUM_JOINTS, 3, 3)}, got {rot.shape}"
            )
        for name, arr in (("offsets", offsets), ("root_positions", root), ("rotations", rot)):
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"Motion {name}: contains NaN or inf")
            arr.setflags(write=False)
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise SceneError(f"Motion frame_time must be > 0 s, got {self.frame_time}")
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "root_positions", root)
        object.__setattr__(self, "rotations", rot)
        object.__setattr__(self, "frame_time", float(self.frame_time))

    @property
    def num_frames(self) -> int:
        return int(self.root_positions.shape[0])


class _Lines:
    """Cursor over the non-empty, stripped lines of a BVH file, for error messages."""

    def __init__(self, text: str, name: str):
        self.lines = [(i + 1, s.strip()) for i, s in enumerate(text.splitlines()) if s.strip()]
        self.pos = 0
        self.name = name

    def next(self, what: str) -> tuple[int, list[str]]:
        if self.pos >= len(self.lines):
            raise DataError(f"{self.name}: file ends early, expected {what}")
        number, line = self.lines[self.pos]
        self.pos += 1
        return number, line.split()

    def mismatch(self, number: int, expected: str, found: list[str]) -> SkeletonMismatchError:
        return SkeletonMismatchError(
            f"{self.name} line {number}: not the 22-joint FZJ hierarchy: expected {expected}, "
            f"found '{' '.join(found)}'"
        )


def _parse_hierarchy(cur: _Lines) -> np.ndarray:
    """Parse HIERARCHY … up to MOTION; return the joint offsets ``(22, 3)`` in mm."""
    number, tok = cur.next("HIERARCHY")
    if tok != ["HIERARCHY"]:
        raise DataError(f"{cur.name} line {number}: not a BVH file (expected 'HIERARCHY')")
    names: list[str] = []
    offsets: list[list[float]] = []
    stack: list[int] = []  # joint index per open brace; -1 for an End Site
    while True:
        number, tok = cur.next("a joint, 'End Site', '}' or 'MOTION'")
        head = tok[0]
        if head in ("ROOT", "JOINT"):
            if (head == "ROOT") != (not names) or len(tok) != 2:
                expected = "'ROOT joint_0'" if not names else f"'JOINT joint_{len(names)}'"
                raise cur.mismatch(number, expected, tok)
            j = len(names)
            if j >= NUM_JOINTS:
                raise cur.mismatch(number, "no more than 22 joints", tok)
            parent = stack[-1] if stack else -1
            if tok[1] != JOINT_NAMES[j] or parent != PARENTS[j]:
                raise cur.mismatch(
                    number,
                    f"joint {JOINT_NAMES[j]} with parent "
                    f"{JOINT_NAMES[PARENTS[j]] if PARENTS[j] >= 0 else 'none'}",
                    tok[:2] + [f"(parent {JOINT_NAMES[parent] if parent >= 0 else 'none'})"],
                )
            _expect(cur, ["{"])
            offsets.append(_parse_offset(cur))
            number, tok = cur.next("CHANNELS")
            channels = ROOT_CHANNELS if j == 0 else JOINT_CHANNELS
            if tok != ["CHANNELS", str(len(channels)), *channels]:
                raise cur.mismatch(number, f"'CHANNELS {len(channels)} {' '.join(channels)}'", tok)
            names.append(JOINT_NAMES[j])
            stack.append(j)
        elif tok == ["End", "Site"]:
            if not stack or stack[-1] < 0:
                raise cur.mismatch(number, "'End Site' inside a joint", tok)
            _expect(cur, ["{"])
            _parse_offset(cur)
            stack.append(-1)
        elif tok == ["}"]:
            if not stack:
                raise cur.mismatch(number, "'MOTION' after the hierarchy", tok)
            stack.pop()
        elif tok == ["MOTION"]:
            if stack or len(names) != NUM_JOINTS:
                raise cur.mismatch(
                    number, f"22 joints closed before MOTION (got {len(names)})", tok
                )
            return np.asarray(offsets)
        else:
            raise cur.mismatch(number, "a joint, 'End Site', '}' or 'MOTION'", tok)


def _expect(cur: _Lines, expected: list[str]) -> None:
    number, tok = cur.next(" ".join(expected))
    if tok != expected:
        raise cur.mismatch(number, f"'{' '.join(expected)}'", tok)


def _parse_offset(cur: _Lines) -> list[float]:
    number, tok = cur.next("OFFSET")
    if len(tok) != 4 or tok[0] != "OFFSET":
        raise DataError(
            f"{cur.name} line {number}: expected 'OFFSET x y z', found '{' '.join(tok)}'"
        )
    try:
        values = [float(v) for v in tok[1:]]
    except ValueError:
        values = []
    if not values or not np.all(np.isfinite(values)):
        raise DataError(f"{cur.name} line {number}: OFFSET values are not finite numbers")
    return values


def _parse_motion(cur: _Lines) -> tuple[np.ndarray, float]:
    """Parse ``Frames:``, ``Frame Time:`` and the frame lines -> ``(T, 69)`` values, frame time."""
    number, tok = cur.next("'Frames: <count>'")
    try:
        if tok[0] != "Frames:" or len(tok) != 2:
            raise ValueError
        frames = int(tok[1])
        number, tok = cur.next("'Frame Time: <seconds>'")
        if tok[:2] != ["Frame", "Time:"] or len(tok) != 3:
            raise ValueError
        frame_time = float(tok[2])
    except ValueError:
        raise DataError(f"{cur.name} line {number}: bad MOTION header '{' '.join(tok)}'") from None
    if frames < 1 or not 0 < frame_time <= MAX_FRAME_TIME:
        raise DataError(
            f"{cur.name}: needs >= 1 frame and a frame time in (0, {MAX_FRAME_TIME:g}] s, "
            f"got {frames} frames of {frame_time} s"
        )
    # Files store 6 decimals (0.016667); snap to the exact 1/fps they stand for.
    fps = round(1.0 / frame_time)
    if abs(frame_time - 1.0 / fps) < 5e-7:
        frame_time = 1.0 / fps
    rows = cur.lines[cur.pos :]
    if len(rows) != frames:
        raise DataError(f"{cur.name}: header says {frames} frames but the file has {len(rows)}")
    counts = {len(line.split()) for _, line in rows}
    if counts != {VALUES_PER_FRAME}:
        bad = next(n for n, line in rows if len(line.split()) != VALUES_PER_FRAME)
        raise DataError(
            f"{cur.name} line {bad}: expected {VALUES_PER_FRAME} values per frame "
            f"(truncated or wrong channels?)"
        )
    try:
        values = np.array(" ".join(line for _, line in rows).split(), dtype=np.float64)
    except ValueError:
        raise DataError(f"{cur.name}: frame data contains something that is not a number") from None
    if not np.all(np.isfinite(values)):
        raise DataError(f"{cur.name}: frame data contains NaN or inf")
    return values.reshape(frames, VALUES_PER_FRAME), frame_time


def read_bvh(path: str | os.PathLike) -> Motion:
    """Read one FZJ BVH file (mm, degrees) into a ``Motion`` (m, rotation matrices)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise DataError(f"BVH file not found: {path}") from None
    except (OSError, ValueError) as exc:  # e.g. a name too long, a NUL in the path
        raise DataError(f"cannot read BVH file {path}: {exc}") from None
    if stat.S_ISDIR(info.st_mode):
        raise DataError(f"BVH file {path} is a folder, expected a .bvh file")
    if not stat.S_ISREG(info.st_mode):
        raise DataError(f"BVH file {path} is not a regular file (a device or a pipe?)")
    if info.st_size > MAX_BVH_BYTES:
        raise DataError(f"BVH file {path} has {info.st_size} bytes; at most {MAX_BVH_BYTES}")
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read BVH file {path}: {exc}") from None
    cur = _Lines(text, path.name)
    offsets_mm = _parse_hierarchy(cur)
    values, frame_time = _parse_motion(cur)
    rotations = euler_zyx_deg_to_matrix(values[:, 3:].reshape(-1, NUM_JOINTS, 3))
    return Motion(
        offsets=offsets_mm / MM_PER_M,
        root_positions=values[:, :3] / MM_PER_M,
        rotations=rotations,
        frame_time=frame_time,
    )


def _hierarchy_text(offsets_mm: np.ndarray) -> list[str]:
    children: dict[int, list[int]] = {j: [] for j in range(NUM_JOINTS)}
    for j, parent in enumerate(PARENTS):
        if parent >= 0:
            children[parent].append(j)
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        head = "ROOT" if PARENTS[j] < 0 else "JOINT"
        channels = ROOT_CHANNELS if PARENTS[j] < 0 else JOINT_CHANNELS
        x, y, z = offsets_mm[j]
        lines.extend(
            [
                f"{pad}{head} {JOINT_NAMES[j]}",
                f"{pad}{{",
                f"{pad}\tOFFSET {x:.6f} {y:.6f} {z:.6f}",
                f"{pad}\tCHANNELS {len(channels)} {' '.join(channels)}",
            ]
        )
        for child in children[j]:
            emit(child, depth + 1)
        if not children[j]:
            lines.extend(
                [
                    f"{pad}\tEnd Site",
                    f"{pad}\t{{",
                    f"{pad}\t\tOFFSET 0.000000 0.000000 0.000000",
                    f"{pad}\t}}",
                ]
            )
        lines.append(f"{pad}}}")

    emit(0, 0)
    return lines


def write_bvh(path: str | os.PathLike, motion: Motion) -> None:
    """Write ``motion`` as an FZJ BVH file (mm, degrees, CRLF), atomically; creates parent dirs."""
    path = Path(path)
    angles = matrix_to_euler_zyx_deg(motion.rotations).reshape(motion.num_frames, -1)
    values = np.concatenate([motion.root_positions * MM_PER_M, angles], axis=1)
    body = io.StringIO()
    np.savetxt(body, values, fmt="%.6f", delimiter=" ", newline="\r\n")
    header = _hierarchy_text(motion.offsets * MM_PER_M)
    header += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {motion.frame_time:.6f}"]
    text = "\r\n".join(header) + "\r\n" + body.getvalue()
    write_atomic(path, text.encode("ascii"), what="BVH file")
