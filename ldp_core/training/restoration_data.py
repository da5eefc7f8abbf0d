"""Training data of skeleton restoration: every person of every trial as one sequence.

A ``SequenceBank`` holds all frames of all sequences flat (F frames) as torch float32
tensors, so a batch of rollout windows is a gather of frame indices. Per frame: local
rotations (F, 22, 3, 3), world joints (F, 22, 3) m, IPM state q (F, 4) ``[x, y, θ, φ]``,
rod length (F,) m, cart height (F,) m, bone offsets (F, 22, 3) m. The IPM states are the
ground truth mapped from the recorded poses (spec §3), or, for sequences built from IPM
rollouts (``build_bank(..., rollouts=...)``), the states the trained physics predicts for
the trial: then the recorded body is moved, frame by frame, so that its hip sits on the
predicted pendulum's point mass (where inference puts it), and restoration learns to turn
the physics' own trajectories, errors included, into the recorded body.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch

from ..physics.mapping import pendulum_to_hip, skeleton_to_pendulum
from ..runtime import restoration_features as rf

INPUT_STD_FLOOR = 1e-3
OUTPUT_STD_FLOOR = 1e-4


@dataclass(frozen=True)
class SequenceBank:
    """All frames of a list of person-sequences (see the module docstring for shapes)."""

    names: tuple[str, ...]
    starts: np.ndarray  # (S,) first flat frame of each sequence
    lengths: np.ndarray  # (S,) frames per sequence
    first: torch.Tensor  # (F,) first flat frame of each frame's sequence (long)
    rotations: torch.Tensor
    positions: torch.Tensor
    q: torch.Tensor
    rod: torch.Tensor
    cart_height: torch.Tensor
    offsets: torch.Tensor

    @property
    def num_frames(self) -> int:
        return int(self.lengths.sum())

    def state(self, index: torch.Tensor, prev: torch.Tensor) -> rf.PoseState:
        """Ground-truth PoseState at flat frames ``index`` (B,) with previous frames ``prev``."""
        return rf.PoseState(
            self.rotations[index],
            self.positions[index],
            self.positions[prev],
            rf.heading(self.rotations[prev, 0]),
            self.offsets[index],
            self.cart_height[index],
        )

    def previous(self, index: torch.Tensor) -> torch.Tensor:
        """The frame before each flat frame, or the frame itself at a sequence start."""
        return torch.where(index > self.first[index], index - 1, index)

    def hip(self, index: torch.Tensor) -> torch.Tensor:
        """IPM hip point (B, 3) m at flat frames ``index``."""
        return pendulum_to_hip(self.q[index], self.rod[index], self.cart_height[index])


#: ``{trial name: (q (N, T, 4), rod (N, T))}``: IPM states predicted for every person.
Rollouts = Mapping[str, tuple[np.ndarray, np.ndarray]]


def build_bank(trials, rollouts: Rollouts | None = None, recorded: bool = True) -> SequenceBank:
    """Bank of every person of every trial (person order within a trial kept).

    ``recorded``: one sequence per person driven by the recorded IPM states; ``rollouts``:
    (also) one sequence per person driven by its predicted states, named ``...#n@rollout``,
    with the recorded body translated onto the predicted hip."""
    if not recorded and rollouts is None:
        raise ValueError("build_bank needs recorded=True or rollouts")
    names, rot, pos, q, rod, h, off, lengths = [], [], [], [], [], [], [], []
    sources = [(t, None) for t in trials] if recorded else []
    if rollouts is not None:
        missing = [t.name for t in trials if t.name not in rollouts]
        if missing:
            raise ValueError(f"build_bank: no IPM rollout for {missing[:3]}")
        sources += [(t, rollouts[t.name]) for t in trials]
    for trial, predicted in sources:
        for n, motion in enumerate(trial.motions):
            positions = np.asarray(trial.positions[n])
            pend = skeleton_to_pendulum(positions)
            t = positions.shape[0]
            name = f"{trial.name}#{n}"
            q_n, rod_n = pend.q, pend.rod_length
            if predicted is not None:
                q_n = np.asarray(predicted[0][n], dtype=np.float64)
                rod_n = np.asarray(predicted[1][n], dtype=np.float64)
                if q_n.shape != (t, 4) or rod_n.shape != (t,):
                    raise ValueError(
                        f"build_bank: rollout of {name} is {q_n.shape}/{rod_n.shape}, "
                        f"expected ({t}, 4)/({t},)"
                    )
                shift = pendulum_to_hip(q_n, rod_n, pend.cart_height) - pendulum_to_hip(
                    pend.q, pend.rod_length, pend.cart_height
                )
                positions = positions + shift[:, None, :]
                name += "@rollout"
            names.append(name)
            rot.append(motion.rotations)
            pos.append(positions)
            q.append(q_n)
            rod.append(rod_n)
            h.append(np.full(t, float(pend.cart_height)))
            off.append(np.broadcast_to(motion.offsets, (t, 22, 3)))
            lengths.append(t)
    lengths = np.asarray(lengths)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])

    def cat(xs):
        return torch.as_tensor(np.concatenate(xs), dtype=torch.float32)

    return SequenceBank(
        names=tuple(names),
        starts=starts,
        lengths=lengths,
        first=torch.as_tensor(np.repeat(starts, lengths), dtype=torch.long),
        rotations=cat(rot),
        positions=cat(pos),
        q=cat(q),
        rod=cat(rod),
        cart_height=cat(h),
        offsets=cat(off),
    )


def lower_target(state: rf.PoseState, next_rotations):
    """Lower-decoder target delta (B, 54) from ``state`` to local rotations (B, 22, 3, 3)."""
    hd = rf.heading(state.rotations[:, 0])
    after = rf.lower_rotations_6d(state._replace(rotations=next_rotations), hd)
    return after - rf.lower_rotations_6d(state, hd)


def upper_target(state: rf.PoseState, next_rotations):
    """Upper-decoder target delta (B, 78) from ``state`` to local rotations (B, 22, 3, 3)."""
    return rf.upper_rotations_6d(state._replace(rotations=next_rotations)) - (
        rf.upper_rotations_6d(state)
    )


def _stats(x: torch.Tensor, floor: float) -> dict[str, list[float]]:
    x = x.double()
    return {
        "mean": x.mean(0).tolist(),
        "std": x.std(0).clamp_min(floor).tolist(),
    }


def compute_stats(bank: SequenceBank) -> dict:
    """Standardisation statistics of the fit data (lists, JSON-ready) and loss scales.

    Keys: ``lower_frame`` (110), ``upper_frame`` (156), ``ipm`` (15), ``lower_delta`` (54),
    ``upper_delta`` (78): ``{"mean": [...], "std": [...]}``; ``loss_scale``: RMS per-frame
    change of rotations (6-D units) and positions (m) of each part.
    """
    frames = torch.arange(bank.num_frames)
    last = torch.as_tensor(bank.starts + bank.lengths - 1)
    cur = frames[~torch.isin(frames, last)]
    nxt = cur + 1
    state = bank.state(cur, bank.previous(cur))
    low_delta = lower_target(state, bank.rotations[nxt])
    up_delta = upper_target(state, bank.rotations[nxt])
    ipm = rf.ipm_features(state, bank.q[cur], bank.rod[cur], bank.q[nxt], bank.rod[nxt])
    all_states = bank.state(frames, bank.previous(frames))
    disp = bank.positions[nxt] - bank.positions[cur]

    def rms(x):
        return float(x.double().pow(2).mean().sqrt())

    return {
        "lower_frame": _stats(rf.lower_frame(all_states), INPUT_STD_FLOOR),
        "upper_frame": _stats(rf.upper_frame(all_states), INPUT_STD_FLOOR),
        "ipm": _stats(ipm, INPUT_STD_FLOOR),
        "lower_delta": _stats(low_delta, OUTPUT_STD_FLOOR),
        "upper_delta": _stats(up_delta, OUTPUT_STD_FLOOR),
        "loss_scale": {
            "lower_rotation": rms(low_delta),
            "upper_rotation": rms(up_delta),
            "lower_position": rms(disp[:, rf.LOWER_JOINTS]),
            "upper_position": rms(disp[:, rf.UPPER_ROTATED]),
        },
    }


def sample_windows(bank: SequenceBank, length: int, rng: np.random.Generator) -> np.ndarray:
    """Start frames (W,) of non-overlapping windows of ``length`` steps (length + 1 frames)
    tiling each sequence from a random offset. ``length`` must be shorter than every
    sequence."""
    if length >= int(bank.lengths.min()):
        raise ValueError(
            f"window of {length} steps needs sequences of > {length} frames, "
            f"the shortest has {int(bank.lengths.min())}"
        )
    out = []
    for start, n in zip(bank.starts, bank.lengths, strict=True):
        steps = int(n) - 1
        count = max(1, steps // length)
        slack = max(0, steps - count * length)
        base = int(rng.integers(0, slack + 1))
        out.append(start + base + length * np.arange(count))
    return np.concatenate(out)


def sequence_grid(bank: SequenceBank) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat frame indices (S, T_max) of every sequence from its frame 0, padded by repeating
    the last frame, and the validity mask (S, T_max)."""
    t_max = int(bank.lengths.max())
    steps = np.arange(t_max)[None]
    grid = bank.starts[:, None] + np.minimum(steps, bank.lengths[:, None] - 1)
    mask = steps < bank.lengths[:, None]
    return torch.as_tensor(grid, dtype=torch.long), torch.as_tensor(mask)
