"""Helpers of the Ray tests: the crowd (a block of people facing +x, strong pushes just
before a tile border that carry the pushed people across it and their neighbours on the far
side), tile histories, and the listening sockets of this machine."""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLUMNS, ROWS = 24, 12  # 288 people, 0.4 m apart along x, 0.55 m along y
DX, DY = 0.4, 0.55


def crowd(frames: int = 150, pushed_column: int = 11, protocol: bool = False) -> dict:
    """The scene dict. The border of two tiles along x lies between columns 11 and 12
    (the median x); every other row of ``pushed_column`` is pushed forward (+x) at frame 5.
    ``protocol``: the pushes as dataset-protocol ``generalized`` rows (LSTM and
    interaction MLP on) instead of presets."""
    rng = np.random.default_rng(7)
    people, pushes = [], []
    for r in range(ROWS):
        for c in range(COLUMNS):
            name = f"r{r:02d}c{c:02d}"
            people.append({
                "name": name, "mass_kg": round(float(rng.uniform(60, 90)), 2), "pose": "default",
                "heading_deg": round(float(rng.uniform(-8, 8)), 2),
                "position_m": [round(c * DX + float(rng.uniform(-0.02, 0.02)), 4),
                               round(r * DY + float(rng.uniform(-0.02, 0.02)), 4)],
            })  # fmt: skip
    for r in range(0, ROWS, 2):
        name = f"r{r:02d}c{pushed_column:02d}"
        if protocol:
            rows = np.zeros((12, 4))
            rows[:, 0] = 500.0
            pushes.append({"person": name, "start_frame": 6, "generalized": rows.tolist()})
        else:
            pushes.append({"person": name, "start_frame": 5, "duration_frames": 10,
                           "preset": "strong", "direction_deg": 0.0})  # fmt: skip
    return {"version": 1, "fps": 60, "frames": frames, "people": people, "pushes": pushes}


def tile_history(q_local: np.ndarray, heading: np.ndarray, tiling) -> np.ndarray:
    """The owning tile (N, T) of every person at every frame, from local states (N, T, 4)."""
    from ldp_core.distributed.tiles import tile_of
    from ldp_core.physics.frames import rotate_xy

    frames = q_local.shape[1]
    return np.stack(
        [tile_of(tiling, rotate_xy(q_local[:, t], heading)[:, :2]) for t in range(frames)], axis=1
    )


def listening_sockets() -> set[tuple[str, str]]:
    """(family, local address hex) of every TCP socket listening on this machine (Linux)."""
    found = set()
    for family in ("tcp", "tcp6"):
        path = Path("/proc/net") / family
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A":  # LISTEN
                found.add((family, fields[1]))
    return found


def is_loopback(family: str, address: str) -> bool:
    """Whether a /proc/net address (hex, with its port) is 127.0.0.0/8, ::1 or ::ffff:127.x."""
    host = address.split(":")[0]
    if family == "tcp":
        return host[-2:] == "7F"  # little-endian: the first octet comes last
    return host == "00000000000000000000000001000000" or (
        host[:24] == "0000000000000000FFFF0000" and host[-2:] == "7F"
    )
