"""Loader of the FZJ Push data folder (BVH + JSON + npz; see its README.md).

A ``Trial`` is one recording: the motions of its N people (person 0 is the pushed one),
their masses (kg), world joint positions ``(N, T, 22, 3)`` in metres (+z up, 60 Hz), and the
input push of person 0 as generalized force rows ``(D, 4)``: ``[F_x N, F_y N, tau_theta N·m,
tau_phi N·m]``, row t acting in the step t -> t+1.

Trial order follows ``split.json``: per subject (single) or setting (group) in the file's
order, indices in the listed order; with ``split=None`` every trial, per subject/setting in
ascending index order. Parsed BVH files are cached in-process by absolute path.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bvh import Motion, read_bvh
from .errors import DataError
from .kinematics import forward_kinematics

SCENARIOS = ("single", "group")
SPLITS = ("train", "eval")
#: The paper labels every wait_2 push medium; the other group settings carry no label.
GROUP_DEFAULT_LABELS = {"wait_2": "medium"}
REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RELATIVE = Path("..") / "shared" / "data" / "fzj_push"


#: The help of every command's ``--data`` option (the search order of ``resolve_data_dir``).
DATA_HELP = "FZJ Push data folder (default: LDP_DATA, else ../shared/data/fzj_push)"


def add_data_argument(parser) -> None:
    """Add the ``--data DIR`` option (default None: ``resolve_data_dir`` looks) to an
    ``argparse`` parser; every command that reads FZJ Push takes it the same way."""
    parser.add_argument("--data", default=None, metavar="DIR", help=DATA_HELP)


def resolve_data_dir(path: str | os.PathLike | None = None) -> Path:
    """Find the data folder (the one holding ``split.json``).

    An explicit ``path`` is used alone, else env ``LDP_DATA`` alone when set, else
    ``../shared/data/fzj_push`` relative to the repository root, then to the working
    directory. Raises ``DataError`` naming every place looked at.
    """
    if path is not None:
        candidates = [("given path", Path(path))]
    elif os.environ.get("LDP_DATA"):
        candidates = [("LDP_DATA", Path(os.environ["LDP_DATA"]))]
    else:
        candidates = [
            ("next to the repository", REPO_ROOT / DEFAULT_RELATIVE),
            ("next to the working directory", Path.cwd() / DEFAULT_RELATIVE),
        ]
    for _, candidate in candidates:
        if (candidate / "split.json").is_file():
            return candidate.resolve()
    looked = "; ".join(f"{why}: {where}" for why, where in candidates)
    raise DataError(
        f"FZJ Push data folder not found (no split.json) — looked at {looked}. "
        "Pass --data DIR or set LDP_DATA."
    )


@dataclass(frozen=True, eq=False)
class Trial:
    """One FZJ Push recording.

    files: BVH paths relative to the data folder, person 0 (the pushed one) first;
    masses: ``(N,)`` kg; positions: ``(N, T, 22, 3)`` m (FK of ``motions``);
    push: ``(D, 4)`` generalized push rows of person 0; push_label: 'weak' | 'medium' |
    'strong' or None; setting: subject (single) or setting name (group); index: the trial's
    index within it as used by ``split.json``.
    """

    scenario: str
    name: str
    files: tuple[str, ...]
    subjects: tuple[str, ...]
    masses: np.ndarray
    motions: tuple[Motion, ...]
    positions: np.ndarray
    push: np.ndarray
    push_label: str | None
    split: str
    setting: str
    index: int

    @property
    def num_people(self) -> int:
        return len(self.motions)

    @property
    def num_frames(self) -> int:
        return int(self.positions.shape[1])


@functools.lru_cache(maxsize=1024)
def _cached_motion(path: str) -> tuple[Motion, np.ndarray]:
    motion = read_bvh(path)
    positions = forward_kinematics(motion.offsets, motion.root_positions, motion.rotations)
    positions.setflags(write=False)
    return motion, positions


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"missing data file: {path}") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read {path}: {exc}") from None


def _read_only(values, shape_tail: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.array(values, dtype=np.float64)
    if arr.ndim != len(shape_tail) + 1 or arr.shape[1:] != shape_tail or arr.shape[0] < 1:
        raise DataError(f"{what}: expected shape (n, {', '.join(map(str, shape_tail))})")
    arr.setflags(write=False)
    return arr


def _make_trial(root: Path, scenario: str, entry: dict, split: str) -> Trial:
    if scenario == "single":
        files = (entry["file"],)
        subjects = (entry["subject"],)
        masses = [entry["mass_kg"]]
        name = entry["file"].removesuffix(".bvh")
        setting, label = entry["subject"], entry["push_label"]
        duration = entry["push_duration_frames"]
    else:
        people = sorted(entry["people"], key=lambda p: p["person_index"])
        files = tuple(p["file"] for p in people)
        subjects = tuple(p["subject"] for p in people)
        masses = [p["mass_kg"] for p in people]
        name = entry["folder"]
        setting = entry["setting"]
        label = entry.get("push_label", GROUP_DEFAULT_LABELS.get(setting))
        duration = entry["push_duration_frames_used_by_reference"]
    loaded = [_cached_motion(str(root / f)) for f in files]
    frames = {m.num_frames for m, _ in loaded}
    if frames != {int(entry["frames"])}:
        raise DataError(
            f"{name}: trials.json says {entry['frames']} frames, "
            f"the BVH files have {sorted(frames)}"
        )
    positions = np.stack([p for _, p in loaded])
    positions.setflags(write=False)
    push = _read_only(entry["push_force"]["values"], (4,), f"{name} push_force")
    if push.shape[0] != int(duration):
        raise DataError(f"{name}: push duration is {duration} frames but has {push.shape[0]} rows")
    mass_arr = np.array(masses, dtype=np.float64)
    if np.any(~np.isfinite(mass_arr) | (mass_arr <= 0)):
        raise DataError(f"{name}: masses must be > 0 kg, got {masses}")
    mass_arr.setflags(write=False)
    return Trial(
        scenario=scenario,
        name=name,
        files=files,
        subjects=subjects,
        masses=mass_arr,
        motions=tuple(m for m, _ in loaded),
        positions=positions,
        push=push,
        push_label=label,
        split=split,
        setting=setting,
        index=int(entry["index"] if scenario == "single" else entry["trial"]),
    )


def load_trials(
    data_dir: str | os.PathLike | None, scenario: str, split: str | None = None
) -> list[Trial]:
    """Load every trial of ``scenario`` ('single' | 'group') in ``split`` ('train' | 'eval' |
    None = all), in split.json order (see the module docstring)."""
    if scenario not in SCENARIOS:
        raise DataError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    if split is not None and split not in SPLITS:
        raise DataError(f"split must be one of {SPLITS} or None, got {split!r}")
    root = resolve_data_dir(data_dir)
    split_lists = _read_json(root / "split.json")[scenario]
    entries = _read_json(root / scenario / "trials.json")["trials"]
    key = "index" if scenario == "single" else "trial"
    by_id = {(e["subject" if scenario == "single" else "setting"], int(e[key])): e for e in entries}
    membership: dict[tuple[str, int], str] = {}
    for which in SPLITS:
        for setting, indices in split_lists[which].items():
            for i in indices:
                membership[(setting, int(i))] = which
    if split is None:
        settings = dict.fromkeys([*split_lists["train"], *split_lists["eval"]])
        order = sorted(
            ((s, int(i)) for s in settings for w in SPLITS for i in split_lists[w].get(s, [])),
            key=lambda k: (list(settings).index(k[0]), k[1]),
        )
    else:
        order = [(s, int(i)) for s, idx in split_lists[split].items() for i in idx]
    trials = []
    for ident in order:
        if ident not in by_id:
            raise DataError(
                f"split.json lists {scenario} {ident[0]} #{ident[1]}, not in trials.json"
            )
        which = membership.get(ident)
        entry = by_id[ident]
        if which is None or entry.get("split", which) != which:
            raise DataError(
                f"{scenario} {ident[0]} #{ident[1]}: split.json says {which}, "
                f"trials.json says {entry.get('split')}"
            )
        trials.append(_make_trial(root, scenario, entry, which))
    return trials


def load_group_forces(data_dir: str | os.PathLike | None, trial: Trial) -> dict[str, np.ndarray]:
    """The force series of a group trial (``forces.npz``; shapes in the data README):
    ``push_series (T-1, 4)``, ``total_force / individual_force / interaction_force
    (N, T-1, 4)`` and, in row_1 only, ``rod_length_series (N, T-1)``."""
    if trial.scenario != "group":
        raise DataError(f"{trial.name}: force series exist only for group trials")
    path = resolve_data_dir(data_dir) / trial.name / "forces.npz"
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: np.array(npz[k]) for k in npz.files}
    except FileNotFoundError:
        raise DataError(f"missing force file: {path}") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read {path}: {exc}") from None
