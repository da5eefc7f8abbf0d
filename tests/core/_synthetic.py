"""Synthetic FZJ-skeleton motions for tests that must run without the data folder."""

from __future__ import annotations

import numpy as np

from ldp_core.bvh import Motion
from ldp_core.rotations import euler_zyx_deg_to_matrix
from ldp_core.skeleton import NUM_JOINTS


def random_offsets(rng: np.random.Generator) -> np.ndarray:
    """Bone offsets (22, 3) in m of plausible size (5–40 cm), root offset zero."""
    offsets = rng.uniform(-0.4, 0.4, size=(NUM_JOINTS, 3))
    offsets[0] = 0.0
    return offsets


def random_motion(rng: np.random.Generator, frames: int = 7, max_deg: float = 170.0) -> Motion:
    """A random motion: root near 1 m height, local rotations with any Euler angles."""
    angles = rng.uniform(-max_deg, max_deg, size=(frames, NUM_JOINTS, 3))
    angles[..., 1] *= 0.5  # keep y inside (-90°, 90°) like real data
    root = np.array([0.1, -0.2, 1.0]) + rng.normal(scale=0.05, size=(frames, 3))
    return Motion(random_offsets(rng), root, euler_zyx_deg_to_matrix(angles))


def synthetic_trial(rng: np.random.Generator, people: int = 2, frames: int = 5, name="group/s/0"):
    """A group-like ``Trial`` built from random motions (no data folder needed)."""
    from ldp_core.data import Trial
    from ldp_core.kinematics import motion_positions

    motions = tuple(random_motion(rng, frames=frames, max_deg=30.0) for _ in range(people))
    return Trial(
        scenario="group",
        name=name,
        files=tuple(f"{name}/{n}_X-{n:02d}.bvh" for n in range(people)),
        subjects=tuple(f"X{n:02d}" for n in range(people)),
        masses=np.full(people, 70.0),
        motions=motions,
        positions=np.stack([motion_positions(m) for m in motions]),
        push=np.zeros((3, 4)),
        push_label="medium",
        split="eval",
        setting="s",
        index=0,
    )


def load_script(name: str):
    """Import ``scripts/<name>.py`` (``name`` with its room, e.g. ``"bench/bench"``) as a
    module, as ``python scripts/<name>.py`` would run it: its own folder first on
    ``sys.path`` while it is imported (a script may import its room's one shared module)."""
    import importlib.util
    import sys
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(path.parent))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(path.parent))
    return module
