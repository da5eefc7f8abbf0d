"""Training of the artist self-force: the learned reaction of artist scenes.

Artist scenes push people with external forces *added* to their own (``ldp predict``),
not with the dataset's inverse-dynamics rows that replace them. This stage trains the
balance-frame LSTM (``physics.self_frame``, ``ipm_model.ArtistNets``) for exactly that
formulation, on the single-person fit trials, in the artist protocol itself:

* every trial becomes an artist scene — its frame-0 pose standing still (zero velocity),
  its mass, a push from behind (+x) at 1.3 m above the floor from frame 0 for the trial's
  push duration, at the **force level of the trial's label**, a parameter learned with the
  network (``ArtistNets.log_preset``; the presets of ``ldp_core/assets/presets.json``);
* the rollout runs ``extra_steps`` past the recording's end; inside the recording the loss
  is the IPM loss of ``train_ipm`` (L1 on the state, its rates and the hip point); past it
  no data exists and a physical prior takes over: people come to rest — the cart and hip
  speeds and the lean away from the standing lean are penalised with a weight that ramps
  from 0 at the recording's end to ``rest_weight`` over ``rest_ramp`` steps, so the motion
  runs on (people are still walking at 1 m/s when the recordings stop) and then stops.

The checkpoint kept is the one with the best validation score: hipADE of the artist
protocol over the validation trials' recordings plus the mean hip speed over the last
second of the extended rollout (a model that does not stop is not a candidate).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ..errors import one_line_errors
from ..physics import constants as K
from ..physics.inputs import batch_trials
from ..physics.mapping import pendulum_to_hip
from ..physics.rollout import PhysicsConfig, RolloutInput, rollout
from ..physics.self_frame import balance_inputs, rod_kinematics
from .ipm_model import PRESET_LABELS, ArtistNets, TorchArtistForces

#: Physics of artist scenes (``ldp predict`` uses exactly these): the learned balance-frame
#: self-force on everybody; between people only the body contact, smooth in positions and
#: speeds (the sign-table torques switch at |lean| = 0.1 rad and the repulsion at an
#: approach of 0.1 m/s: hard gates whose flip changes the outcome). ``balance_relative``
#: (features relative to the standing pose) is off: tried with the no-cliff term, its feet
#: were still moving at the end of the sweeps and the front person moved less (TRAINING.md).
ARTIST_PHYSICS = PhysicsConfig(
    learned_self_force=True,
    learned_interaction=False,
    balance_frame=True,
    use_repulsion=False,
    use_torques=False,
    contact=True,
)
PUSH_HEIGHT = 1.3  # m above the floor: the protocol's contact point (upper back)
LURCH_STEPS = 15  # 0.25 s at 60 fps: the early-travel check


@dataclass(frozen=True)
class ArtistTrainConfig:
    """Optimisation of the artist stage."""

    hidden: int = 128
    lr: float = 1e-3
    preset_lr: float = 2e-2
    final_lr_fraction: float = 0.1
    iterations: int = 210  # single-person trials only (the horizon curriculum runs here)
    #: phase 2: single and group batches in turn, full horizon, from phase 1's best; off
    #: in the shipped recipe: tried from the shipped phase 1 (lr ×0.3), its validation
    #: score after 30 iterations was 0.208 against 0.181 at its start (docs/TRAINING.md)
    group_iterations: int = 0
    group_lr_scale: float = 0.3
    extra_steps: int = 150  # 2.5 s past the longest recording
    horizons: tuple[int, ...] = (60, 140, 10_000)  # curriculum, capped by the batch length
    state_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    velocity_weights: tuple[float, ...] = (0.1, 0.1, 0.1, 0.03)
    hip_weight: float = 1.0
    rest_weight: float = 0.5
    rest_ramp: int = 90  # steps from the recording's end to full rest weight
    grad_clip: float = 1.0
    validate_every: int = 20
    #: weight of the no-cliff term (``sweep_loss``): a push ×1.5 stronger must not carry a
    #: person more than ``sweep_growth`` × as far (+ 3 cm) nor less far; 0 = off, as in the
    #: shipped recipe (tried at 1: no cliff from any side, but other regressions;
    #: docs/TRAINING.md)
    sweep_weight: float = 0.0
    sweep_growth: float = 1.8
    sweep_impulses: tuple[float, ...] = tuple(3.0 * 1.5**k for k in range(9))  # N·s
    sweep_people: int = 2  # fit trials whose first poses are swept
    sweep_steps: int = 240  # 4 s: travel measured at the end
    #: with the sweep on: the most the lightest push of the sweep (a 3 N·s nudge) may carry
    #: a person (m; a nudge is a sway, docs/SCENES.md "Dynamics"), and the most any push of
    #: the sweep may (m; the recordings' 0.15–0.2 s pushes: 1.63 m at their ends, still at
    #: 1 m/s); None = no such bound. Penalised ``relu(d − bound)`` like the cliff terms
    sweep_sway_m: float | None = None
    sweep_cap_m: float | None = None
    #: with the sweep and its cap on: the presets' own levels (``log_preset``, with their
    #: gradient) pushed for the sweep's 0.2 s are bounded by ``sweep_cap_m`` too, so the
    #: strong preset cannot grow past the cap where the fixed impulses stop
    sweep_cap_presets: bool = False
    seed: int = 0
    #: weight of the squared end-travel error (m²) of each fit trial's pushed person once
    #: the horizon covers the recordings (the mean of the travels, where the L1 state loss
    #: fits their median); 0 = off, as in the shipped recipe (tried at 1: docs/TRAINING.md)
    travel_weight: float = 0.0
    #: weight of the pushed people's end-travel error in the checkpoint score (the mean over
    #: the validation trials of |hip displacement at the recording's end − the recorded|,
    #: m): 0 = hipADE + speed left only, whose choice favours the short pushes' early frames
    checkpoint_travel_weight: float = 0.0
    #: weight of the line prior (``line_loss``): lines of ``line_people`` fit poses,
    #: ``line_spacings`` m apart, the back one pushed from behind with each preset for
    #: ``line_duration`` steps; the pushed person must travel at least as far as anybody in
    #: front of them over ``line_steps`` (recorded lines: 0.64 m, the front person 0.31 m).
    #: 0 = off
    line_weight: float = 0.0
    line_people: int = 5
    line_spacings: tuple[float, ...] = (0.33, 0.45)
    line_duration: int = 12
    line_steps: int = 180
    #: the line ladder (continuity of the chain): the same lines pushed at the weak preset's
    #: level × each factor of ``line_ladder`` (the level detached: the ladder shapes the
    #: network, not the presets), and ``cliff_penalty`` on every person's travel over the
    #: rungs with growth ``sweep_growth`` — a bumped person's travel may grow with the push,
    #: not jump from standing to walking between neighbouring levels. Weight
    #: ``line_ladder_weight``; () or 0 = off (needs ``line_weight`` > 0 for the lines)
    line_ladder: tuple[float, ...] = ()
    line_ladder_weight: float = 0.0
    #: the line twin (continuity near the presets): every preset row rolled again with the
    #: push × (1 + ``line_twin``); per person ``relu(|d' − d| − 3·ln(1 + line_twin)·max(d,
    #: d') − 0.005)`` (m) on the end travels d, d' (a travel growing like the push³ passes;
    #: a flip from standing to walking does not), summed over the people, averaged, times
    #: ``line_twin_weight``; 0 = off (needs ``line_weight`` > 0)
    line_twin: float = 0.0
    line_twin_weight: float = 0.0
    #: the line shift (continuity under a small move): every preset row rolled again with
    #: person 1 moved ``line_shift`` m aside (+y); per person ``relu(max_t |Δhip_t| −
    #: line_shift_gain·line_shift)`` (m; person 1's own shift taken out), summed over the
    #: people, averaged, times ``line_shift_weight`` — a smooth reaction moves with the
    #: shift, a flip of a step does not. 0 = off (needs ``line_weight`` > 0)
    line_shift: float = 0.0
    line_shift_weight: float = 0.0
    line_shift_gain: float = 10.0  # issue 14: 1 mm → ≤ 1 cm
    #: weight of the early-travel ("lurch") error: the mean over the trials' pushed people
    #: of |hip travel ``LURCH_STEPS`` after the onset − the recorded| (m), in the loss once
    #: the horizon covers it (``lurch_weight``) and in the checkpoint score
    #: (``checkpoint_lurch_weight``); 0 = off
    lurch_weight: float = 0.0
    checkpoint_lurch_weight: float = 0.0
    #: ground friction μ (N·s/m) the stage starts from (learned with the network); with
    #: the PD's velocity gain it is the viscous damper the learned reaction must overcome
    #: to keep stepping
    friction_init: float = K.FRICTION
    physics: PhysicsConfig = field(default_factory=lambda: ARTIST_PHYSICS)

    @classmethod
    def smoke(cls) -> ArtistTrainConfig:
        return cls(hidden=8, iterations=2, group_iterations=2, extra_steps=10,
                   horizons=(10_000,), validate_every=1, sweep_steps=30)  # fmt: skip


class ArtistBatch:
    """Artist-protocol inputs and recorded truth of B trials with N people (padded), torch
    float32; person 0 of each trial is the pushed one.

    q0, rod0, mass, height, present: (B, N, ...) as in ``RolloutInput``; label: (B,) preset
    index; active: (B, N, S) 1 while the push acts on person 0 (step t < D); q_true,
    rod_true: (B, N, T, 4/…) recorded states padded with the last frame; lengths: (B,)
    recorded frames; steps: S.
    """

    def __init__(self, trials, extra_steps: int):
        tb = batch_trials(trials)
        t_max = int(max(t.num_frames for t in trials))
        steps = t_max - 1 + extra_steps
        b = len(trials)

        def conv(a):
            return torch.as_tensor(np.asarray(a), dtype=torch.float32)

        self.present = conv(tb.inputs.present)
        self.q0 = conv(tb.inputs.q0)
        self.rod0 = conv(tb.inputs.rod0)
        self.mass = conv(tb.inputs.mass)
        self.height = conv(tb.cart_height)
        self.q_true = conv(tb.q_true)
        self.qd_true = conv(tb.qd_true)
        self.rod_true = conv(tb.rod_true)
        self.lengths = torch.as_tensor(tb.lengths)
        self.label = torch.as_tensor(
            [PRESET_LABELS.index(t.push_label or "medium") for t in trials]
        )
        active = np.zeros((b, tb.inputs.q0.shape[1], steps))
        for i, t in enumerate(trials):
            active[i, 0, : min(t.push.shape[0], steps)] = 1.0
        self.active = conv(active)
        self.steps = steps
        self.t_max = t_max


def artist_rollout(nets: ArtistNets, batch: ArtistBatch, steps: int, physics: PhysicsConfig):
    """Roll the batch's artist scenes ``steps`` steps with the presets of ``nets``."""
    force = torch.exp(nets.log_preset)[batch.label]  # (B,)
    return push_rollout(nets, batch.q0, batch.rod0, batch.mass, batch.height, batch.present,
                        force, batch.active[..., :steps], physics)  # fmt: skip


def push_rollout(nets, q0, rod0, mass, height, present, force, active, physics):
    """Artist rollout from rest of (B, N) people: row b pushed from behind (+x) with
    ``force[b]`` N at ``PUSH_HEIGHT`` on the steps where ``active`` (B, N, S) is 1."""
    push_force = torch.stack([force[:, None, None] * active, 0 * active, 0 * active], dim=-1)
    distance = (PUSH_HEIGHT - height)[..., None].clamp(min=0.05) + 0 * active
    zeros = torch.zeros((*active.shape, 4))
    inp = RolloutInput(q0=q0, qd0=0 * q0, rod0=rod0, mass=mass, push=zeros,
                       replace=zeros[..., 0], present=present, push_force=push_force,
                       push_distance=distance)  # fmt: skip
    return rollout(inp, active.shape[-1], TorchArtistForces(nets), physics)


def _hip_speed(q, qd, rod):
    """Horizontal hip speed (B, N, T) m/s of states q, qd (B, N, T, 4)."""
    _, v = rod_kinematics(q, qd, rod)
    return torch.linalg.norm(qd[..., :2] + v[..., :2], dim=-1)


def artist_loss(nets: ArtistNets, batch: ArtistBatch, horizon: int, cfg: ArtistTrainConfig):
    """(loss, hip error m) of the artist rollouts over ``horizon`` steps (module docstring)."""
    steps = min(horizon, batch.steps)
    out = artist_rollout(nets, batch, steps, cfg.physics)
    t = torch.arange(steps + 1)
    recorded = (t[None, :] < batch.lengths[:, None]) & (t[None, :] > 0)  # (B, T)
    recorded = recorded[:, None, :].float() * batch.present[..., None]
    tt = min(steps + 1, batch.t_max)
    q_t = batch.q_true[:, :, :tt]
    qd_t = batch.qd_true[:, :, :tt]
    sw, vw = torch.tensor(cfg.state_weights), torch.tensor(cfg.velocity_weights)
    per = (torch.abs(out.q[:, :, :tt] - q_t) * sw).sum(-1)
    per = per + (torch.abs(out.qd[:, :, :tt] - qd_t) * vw).sum(-1)
    h = batch.height[..., None]
    hip = pendulum_to_hip(out.q[:, :, :tt], out.rod[:, :, :tt], h)
    hip_t = pendulum_to_hip(q_t, batch.rod_true[:, :, :tt], h)
    per = per + cfg.hip_weight * torch.abs(hip - hip_t).sum(-1)
    mask = recorded[..., :tt]
    data = (per * mask).sum() / mask.sum().clamp(min=1.0)
    hip_err = (torch.linalg.norm(hip - hip_t, dim=-1) * mask).sum() / mask.sum().clamp(min=1.0)
    past = (t[None, :] - batch.lengths[:, None] + 1).float() / cfg.rest_ramp
    ramp = past.clamp(0.0, 1.0)[:, None, :] * batch.present[..., None]  # (B, N, T)
    speed = _hip_speed(out.q, out.qd, out.rod)
    lean = torch.abs(out.q[..., 2:] - batch.q0[..., None, 2:]).sum(-1)
    cart = torch.linalg.norm(out.qd[..., :2], dim=-1)
    rest = speed + cart + lean + 0.1 * torch.abs(out.qd[..., 2:]).sum(-1)
    rest_term = (ramp * rest).sum() / ramp.gt(0).float().sum().clamp(min=1.0)
    loss = data + cfg.rest_weight * rest_term
    if cfg.travel_weight > 0 and steps + 1 >= batch.t_max:
        last = (batch.lengths - 1).long()[:, None, None, None].expand(-1, 1, 1, 3)
        end = hip.gather(2, last)[:, 0, 0, :2] - hip[:, 0, 0, :2]
        end_true = hip_t.gather(2, last)[:, 0, 0, :2] - hip_t[:, 0, 0, :2]
        loss = loss + cfg.travel_weight * ((end - end_true) ** 2).sum(-1).mean()
    if cfg.lurch_weight > 0 and tt > LURCH_STEPS:
        loss = loss + cfg.lurch_weight * lurch_error(hip, hip_t)
    return loss, hip_err


def lurch_error(hip, hip_t):
    """Mean |travel − recorded travel| (m) of person 0's hip ``LURCH_STEPS`` after frame 0,
    from hip points (B, N, T, 3) of the rollout and the recording."""
    travel = torch.linalg.norm(hip[:, 0, LURCH_STEPS, :2] - hip[:, 0, 0, :2], dim=-1)
    travel_t = torch.linalg.norm(hip_t[:, 0, LURCH_STEPS, :2] - hip_t[:, 0, 0, :2], dim=-1)
    return torch.abs(travel - travel_t).mean()


def end_travel(q, rod, height):
    """Horizontal hip distance (m) from the first to the last frame of rollouts ``q``
    (..., T, 4), ``rod`` (..., T) of people with cart heights ``height`` (...)."""
    return path_travel(pendulum_to_hip(q, rod, height[..., None]))


def path_travel(hip):
    """Horizontal distance (m) from the first to the last frame of hip paths (..., T, ≥ 2)."""
    return torch.linalg.norm(hip[..., -1, :2] - hip[..., 0, :2], dim=-1)


class LineBatch:
    """Lines for the line prior (``ArtistTrainConfig.line_weight``): the first poses and
    masses of the first ``people`` fit trials' pushed people, standing along +x
    ``spacing`` m apart (person 0 at the back, x = 0), one row per (spacing, preset);
    person 0 is pushed from behind for ``duration`` steps. With ``ladder`` factors, rows per
    (spacing, factor) follow, pushed at the weak preset's level × the factor
    (``ArtistTrainConfig.line_ladder``); ``scale`` (R,) holds 1 for the preset rows."""

    def __init__(self, trials, people: int, spacings, duration: int, steps: int, ladder=()):
        if len(trials) < people:
            raise ValueError(f"the line prior needs {people} fit trials, got {len(trials)}")
        tb = batch_trials(list(trials)[:people])
        q0 = np.asarray(tb.inputs.q0)[:, 0].copy()  # (P, 4)
        q0[:, 1] = 0.0
        preset_rows = len(spacings) * len(PRESET_LABELS)
        rows = preset_rows + len(spacings) * len(ladder)

        def line(a):  # (P, ...) → (rows, P, ...)
            a = torch.as_tensor(np.asarray(a), dtype=torch.float32)
            return a[None].repeat(rows, *([1] * a.dim()))

        self.q0 = line(q0)
        gaps = [s for s in spacings for _ in PRESET_LABELS] + [s for s in spacings for _ in ladder]
        self.q0[..., 0] = torch.tensor([s * k for s in gaps
                                        for k in range(people)]).reshape(rows, people)  # fmt: skip
        self.rod0 = line(np.asarray(tb.inputs.rod0)[:, 0])
        self.mass = line(np.asarray(tb.inputs.mass)[:, 0])
        self.height = line(np.asarray(tb.cart_height)[:, 0])
        self.present = torch.ones_like(self.mass)
        weak = PRESET_LABELS.index("weak")
        self.label = torch.cat([torch.arange(len(PRESET_LABELS)).repeat(len(spacings)),
                                torch.full((rows - preset_rows,), weak)])  # fmt: skip
        factors = torch.tensor([float(f) for f in ladder]).repeat(len(spacings))
        self.scale = torch.cat([torch.ones(preset_rows), factors])
        self.preset_rows, self.ladder, self.spacings = preset_rows, len(ladder), len(spacings)
        self.active = torch.zeros((rows, people, steps))
        self.active[:, 0, :duration] = 1.0


def line_loss(nets: ArtistNets, lines: LineBatch, cfg: ArtistTrainConfig):
    """The line prior: hip travels d_i (m) at the end of the lines' rollouts; penalised
    ``Σ_(i>0) relu(d_i − d_0)`` per line, averaged; with a ladder, ``line_ladder_weight`` ×
    ``cliff_penalty`` of every person's travels over the rungs is added. Returns (loss, worst
    ratio max d_i / d_0 over the preset rows). With ``line_twin`` the preset rows' twins
    pushed harder add the continuity term (``ArtistTrainConfig.line_twin``), with
    ``line_shift`` their twins with person 1 moved aside (``shift_penalty``)."""
    level = torch.exp(nets.log_preset)
    preset = torch.arange(lines.label.shape[0]) < lines.preset_rows
    force = torch.where(preset, level[lines.label], level[lines.label].detach()) * lines.scale
    inputs = (lines.q0, lines.rod0, lines.mass, lines.height, lines.present, lines.active)
    k, rows = lines.preset_rows, lines.label.shape[0]
    twin = cfg.line_twin > 0 and cfg.line_twin_weight > 0
    if twin:  # the preset rows again, pushed (1 + line_twin)× as hard
        inputs = tuple(torch.cat([a, a[:k]]) for a in inputs)
        force = torch.cat([force, force[:k] * (1.0 + cfg.line_twin)])
    shift = cfg.line_shift > 0 and cfg.line_shift_weight > 0
    if shift:  # the preset rows again, person 1 moved line_shift m aside
        moved = lines.q0[:k].clone()
        moved[:, 1, 1] += cfg.line_shift
        inputs = (torch.cat([inputs[0], moved]),
                  *(torch.cat([a, a[:k]]) for a in inputs[1:]))  # fmt: skip
        force = torch.cat([force, force[:k]])
    q0, rod0, mass, height, present, active = inputs
    out = push_rollout(nets, q0, rod0, mass, height, present, force, active, cfg.physics)
    # rows: R (presets, rungs), then k twins, then k shifted, where on
    hip = pendulum_to_hip(out.q, out.rod, height[..., None])  # (rows', P, T, 3)
    travel_all = path_travel(hip)
    travel = travel_all[: lines.preset_rows]
    excess = torch.relu(travel[:, 1:] - travel[:, :1])
    worst = (travel[:, 1:].max(dim=1).values / travel[:, 0].clamp(min=1e-3)).max()
    loss = excess.sum(dim=1).mean()
    if lines.ladder > 1 and cfg.line_ladder_weight > 0:
        rungs = travel_all[lines.preset_rows : rows].reshape(lines.spacings, lines.ladder, -1)
        per_person = rungs.transpose(1, 2).reshape(-1, lines.ladder)  # (S·P, K)
        cliff, _ = cliff_penalty(per_person, cfg.sweep_growth)
        loss = loss + cfg.line_ladder_weight * cliff
    if twin:
        harder = travel_all[rows : rows + k]
        loss = loss + cfg.line_twin_weight * twin_penalty(travel, harder, cfg.line_twin)
    if shift:
        loss = loss + cfg.line_shift_weight * shift_penalty(
            hip[:k], hip[-k:], cfg.line_shift, cfg.line_shift_gain
        )
    return loss, float(worst.detach())


def shift_penalty(hip, moved, shift: float, gain: float):
    """The line shift's term: hip paths (R, P, T, ≥ 2) m of the lines and of the same lines
    with person 1 moved ``shift`` m along +y; per person ``relu(max_t |Δ_t| − gain·shift)``
    with person 1's own shift taken out, summed over the people, averaged over the rows."""
    own = torch.zeros(hip.shape[1], 2, dtype=hip.dtype)
    own[1, 1] = shift
    delta = moved[..., :2] - hip[..., :2] - own[:, None, :]
    change = torch.sqrt((delta**2).sum(dim=-1) + 1e-12).amax(dim=-1)  # (R, P)
    return torch.relu(change - gain * shift).sum(dim=1).mean()


def twin_penalty(travel, harder, twin: float):
    """The line twin's term: travels (R, P) m at the presets and (1 + ``twin``)× harder;
    per person ``relu(|d' − d| − 3·ln(1 + twin)·max(d, d') − 0.005)``, summed, averaged."""
    slack = 3.0 * float(np.log1p(twin)) * torch.maximum(travel, harder) + 0.005
    return torch.relu(torch.abs(harder - travel) - slack).sum(dim=1).mean()


SWEEP_FRAMES = 12  # 0.2 s pushes of the sweep (the plausibility sweep's duration)


class SweepBatch:
    """The first poses of a few fit trials' pushed people, each pushed from behind at 1.3 m
    with every impulse of ``impulses`` (N·s over 0.2 s): rows (P·K, 1) of one batch."""

    def __init__(self, trials, impulses, steps: int):
        tb = batch_trials(trials)
        k = len(impulses)

        def conv(a):
            return torch.as_tensor(np.asarray(a), dtype=torch.float32)

        def rows(a):  # person 0 of each trial, repeated for every impulse
            return conv(a)[:, :1].repeat_interleave(k, dim=0)

        self.q0, self.rod0 = rows(tb.inputs.q0), rows(tb.inputs.rod0)
        self.mass, self.height = rows(tb.inputs.mass), rows(tb.cart_height)
        self.force = conv(np.tile(np.asarray(impulses) / (SWEEP_FRAMES / 60.0), len(trials)))
        self.levels, self.steps = k, steps
        self.people = len(trials)


def _with_preset_rows(nets: ArtistNets, sweep: SweepBatch):
    """The sweep's rows followed by one row per (person, preset) at the presets' learned
    levels: (q0, rod0, mass, height, force) with P·(K + L) rows."""
    presets = len(PRESET_LABELS)
    first = torch.arange(sweep.people) * sweep.levels  # each person's first row

    def extend(a):
        return torch.cat([a, a[first].repeat_interleave(presets, dim=0)])

    force = torch.cat([sweep.force, torch.exp(nets.log_preset).repeat(sweep.people)])
    return (extend(sweep.q0), extend(sweep.rod0), extend(sweep.mass), extend(sweep.height),
            force)  # fmt: skip


def sweep_loss(nets: ArtistNets, sweep: SweepBatch, cfg: ArtistTrainConfig):
    """No cliff in the response (``ArtistTrainConfig.sweep_weight``): hip travel d_k at the
    end of the sweep's rollouts; penalised ``relu(d_(k+1) − g·d_k − 0.03) + relu(d_k −
    d_(k+1))`` (m) for consecutive impulses, g = ``sweep_growth``, plus the bounds
    ``sweep_sway_m`` (the lightest push) and ``sweep_cap_m`` (every push) where set.
    With ``sweep_cap_presets`` the presets' levels pushed for the same 0.2 s are bounded by
    the cap as well (``relu(d − cap)`` summed per person, averaged).
    Returns (loss, worst growth (d_(k+1) − 0.03) / d_k)."""
    q0, rod0, mass, height, force = sweep.q0, sweep.rod0, sweep.mass, sweep.height, sweep.force
    capped = cfg.sweep_cap_presets and cfg.sweep_cap_m is not None
    if capped:
        q0, rod0, mass, height, force = _with_preset_rows(nets, sweep)
    active = torch.zeros((q0.shape[0], 1, sweep.steps))
    active[..., :SWEEP_FRAMES] = 1.0
    out = push_rollout(nets, q0, rod0, mass, height, torch.ones_like(mass), force, active,
                       cfg.physics)  # fmt: skip
    travel_all = end_travel(out.q[:, 0], out.rod[:, 0], height[:, 0])
    rows = sweep.people * sweep.levels
    travel = travel_all[:rows].reshape(-1, sweep.levels)
    loss, growth = cliff_penalty(travel, cfg.sweep_growth)
    loss = loss + bound_penalty(travel, cfg.sweep_sway_m, cfg.sweep_cap_m)
    if capped:
        at_presets = travel_all[rows:].reshape(sweep.people, -1)
        loss = loss + bound_penalty(at_presets, None, cfg.sweep_cap_m)
    return loss, growth


def bound_penalty(travel, sway: float | None, cap: float | None):
    """Bounds on travels ``(P, K)`` m at rising impulses: per person ``relu(d_0 − sway) +
    Σ_k relu(d_k − cap)`` (a None bound contributes nothing), averaged over the people."""
    loss = 0 * travel.sum()
    if sway is not None:
        loss = loss + torch.relu(travel[:, 0] - sway).mean()
    if cap is not None:
        loss = loss + torch.relu(travel - cap).sum(dim=1).mean()
    return loss


def cliff_penalty(travel, growth: float):
    """(penalty, worst growth) of travels ``(P, K)`` m at impulses ×1.5 apart: per person
    ``Σ_k relu(d_(k+1) − growth·d_k − 0.03) + relu(d_k − d_(k+1))``, averaged; the worst
    growth is max (d_(k+1) − 0.03) / d_k."""
    a, b = travel[:, :-1], travel[:, 1:]
    loss = torch.relu(b - growth * a - 0.03) + torch.relu(a - b)
    worst = ((b - 0.03) / a.clamp(min=1e-3)).max()
    return loss.sum(dim=1).mean(), float(worst.detach())


@torch.no_grad()
def artist_validation(nets: ArtistNets, batch: ArtistBatch, cfg: ArtistTrainConfig) -> dict:
    """hipADE (m) over the recordings, hip travel at their ends (m: the mean lengths and the
    mean error of the pushed people's displacements), the mean hip speed (m/s) over the last
    second of the extended rollout (``extra_steps`` ≥ 60), and the checkpoint score."""
    out = artist_rollout(nets, batch, batch.steps, cfg.physics)
    tt = batch.t_max
    h = batch.height[..., None]
    hip = pendulum_to_hip(out.q[:, :, :tt], out.rod[:, :, :tt], h)
    hip_t = pendulum_to_hip(batch.q_true[:, :, :tt], batch.rod_true[:, :, :tt], h)
    t = torch.arange(tt)
    mask = ((t[None, :] < batch.lengths[:, None]) & (t[None, :] > 0))[:, None, :].float()
    mask = mask * batch.present[..., None]
    err = torch.linalg.norm(hip - hip_t, dim=-1)
    ade = float((err * mask).sum() / mask.sum())
    last = (batch.lengths - 1).long()
    idx = last[:, None, None, None].expand(-1, 1, 1, 3)
    end_pred = hip.gather(2, idx)[:, 0, 0, :2] - hip[:, 0, 0, :2]
    end_true = hip_t.gather(2, idx)[:, 0, 0, :2] - hip_t[:, 0, 0, :2]
    travel_pred = torch.linalg.norm(end_pred, dim=-1)
    travel_true = torch.linalg.norm(end_true, dim=-1)
    travel_error = float(torch.linalg.norm(end_pred - end_true, dim=-1).mean())
    speed = _hip_speed(out.q, out.qd, out.rod) * batch.present[..., None]
    tail = float(speed[..., -60:].sum() / (60 * batch.present.sum())) if batch.steps >= 60 else 0.0
    lurch = float(lurch_error(hip, hip_t)) if tt > LURCH_STEPS else 0.0
    score = ade + tail + cfg.checkpoint_travel_weight * travel_error
    return {
        "hip_ade": ade,
        "travel_pred": float(travel_pred.mean()),
        "travel_true": float(travel_true.mean()),
        "end_speed": tail,
        "travel_error": travel_error,
        "lurch_error": lurch,
        "score": score + cfg.checkpoint_lurch_weight * lurch,
    }


def _optimiser(nets: ArtistNets, cfg: ArtistTrainConfig, scale: float, iterations: int):
    net_params = [p for n, p in nets.named_parameters() if n != "log_preset"]
    opt = torch.optim.AdamW(
        [{"params": net_params, "lr": cfg.lr * scale},
         {"params": [nets.log_preset], "lr": cfg.preset_lr * scale}],
        weight_decay=0.0,
    )  # fmt: skip
    decay = torch.optim.lr_scheduler.LinearLR(
        opt, 1.0, cfg.final_lr_fraction, total_iters=max(iterations, 1)
    )
    return opt, decay


def train_artist(fit, val, cfg: ArtistTrainConfig = ArtistTrainConfig(), log=print,
                 nets: ArtistNets | None = None, group_fit=(), group_val=()):  # fmt: skip
    """Train ``ArtistNets`` (module docstring) in two phases, keeping the best validation
    checkpoint (the sum of the single and, where given, group scores):

    1. ``cfg.iterations`` on the single-person ``fit`` trials with the horizon curriculum;
    2. from phase 1's best checkpoint, ``cfg.group_iterations`` alternating the single batch
       and the group batches (every person of a line in one rollout, body contact between
       them), at ``group_lr_scale`` of the learning rates, decaying again.

    ``nets`` given with ``cfg.iterations = 0`` resumes at phase 2 (``nets`` = phase 1's
    result). Returns (nets, history)."""
    torch.manual_seed(cfg.seed)
    if nets is None:
        inputs = balance_inputs(cfg.physics)
        nets = ArtistNets(cfg.hidden, friction_init=cfg.friction_init, features=inputs)
    single = ArtistBatch(fit, cfg.extra_steps)
    group_fit = sorted(group_fit, key=lambda t: t.num_frames)
    size = max(1, -(-len(group_fit) // 2))
    groups = [ArtistBatch(group_fit[i : i + size], cfg.extra_steps)
              for i in range(0, len(group_fit), size)]  # fmt: skip
    sweep = None
    if cfg.sweep_weight > 0:
        sweep = SweepBatch(list(fit)[: cfg.sweep_people], cfg.sweep_impulses, cfg.sweep_steps)
    growth = None
    lines = worst_line = None
    if cfg.line_weight > 0:
        lines = LineBatch(fit, cfg.line_people, cfg.line_spacings, cfg.line_duration,
                          cfg.line_steps, cfg.line_ladder)  # fmt: skip
    val_batches = {"single": ArtistBatch(val, max(cfg.extra_steps, 60))}
    if group_val:
        val_batches["group"] = ArtistBatch(list(group_val), max(cfg.extra_steps, 60))

    def validate():
        scores = {k: artist_validation(nets, b, cfg) for k, b in val_batches.items()}
        return sum(v["score"] for v in scores.values()), scores

    score, v = validate()
    best = (score, 0, copy.deepcopy(nets.state_dict()), v)
    log(f"[artist] start: validation {_fmt(v)}")
    history: dict = {"val": [(0, v)], "loss": []}
    start = time.time()
    phase2 = cfg.group_iterations if groups else 0
    total = cfg.iterations + phase2
    opt, decay = _optimiser(nets, cfg, 1.0, cfg.iterations)
    for it in range(1, total + 1):
        if it == cfg.iterations + 1:
            nets.load_state_dict(best[2])
            opt, decay = _optimiser(nets, cfg, cfg.group_lr_scale, phase2)
            log(f"[artist] phase 2 from iteration {best[1]}: single and group batches")
        if it <= cfg.iterations:
            k = min(len(cfg.horizons) - 1, (it - 1) * len(cfg.horizons) // cfg.iterations)
            batch, horizon = single, cfg.horizons[k]
        else:
            batches = [single, *groups]
            batch = batches[(it - cfg.iterations - 1) % len(batches)]
            horizon = cfg.horizons[-1]
        loss, hip = artist_loss(nets, batch, horizon, cfg)
        if sweep is not None:
            extra, growth = sweep_loss(nets, sweep, cfg)
            loss = loss + cfg.sweep_weight * extra
        if lines is not None:
            extra, worst_line = line_loss(nets, lines, cfg)
            loss = loss + cfg.line_weight * extra
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(list(nets.parameters()), cfg.grad_clip)
        opt.step()
        decay.step()
        history["loss"].append(float(loss.detach()))
        if it % cfg.validate_every == 0 or it == total:
            score, v = validate()
            history["val"].append((it, v))
            if score < best[0]:
                best = (score, it, copy.deepcopy(nets.state_dict()), v)
            presets = ", ".join(f"{k} {f:.0f}" for k, f in nets.presets().items())
            log(
                f"[artist] it {it}/{total} loss {history['loss'][-1]:.4f} "
                f"train hip {float(hip.detach()):.4f} val {_fmt(v)} presets N: {presets} "
                f"(best {best[0]:.4f} @ {best[1]}) {time.time() - start:.0f}s"
                + ("" if growth is None else f"; sweep growth {growth:.2f}")
                + ("" if worst_line is None else f"; line: farthest / pushed {worst_line:.2f}")
            )
    nets.load_state_dict(best[2])
    history.update(best_iteration=best[1], best=best[3], seconds=time.time() - start,
                   presets_N=nets.presets(), friction_mu=float(nets.mu().detach()))  # fmt: skip
    return nets, history


def _fmt(scores: dict) -> str:
    return "; ".join(
        f"{k} hipADE {v['hip_ade']:.4f} travel {v['travel_pred']:.3f}/{v['travel_true']:.3f} m "
        f"(error {v['travel_error']:.3f}) end speed {v['end_speed']:.3f} m/s"
        for k, v in scores.items()
    )


def add_to_model_set(data_dir, model_dir, cfg: ArtistTrainConfig = ArtistTrainConfig(),
                     log=print, limit_trials: int | None = None,
                     fraction: float = 1.0) -> dict:  # fmt: skip
    """Train the artist stage on the single-person fit trials of the set's data (the share
    ``fraction`` of them, as the data-efficiency set) and add it to the model set in
    ``model_dir`` (``export_ipm.add_artist_stage``). Returns the history (JSON-able)."""
    from dataclasses import asdict

    from ..data import load_trials, resolve_data_dir
    from .export_ipm import add_artist_stage
    from .splits import carve_validation

    data_dir = resolve_data_dir(data_dir)
    fit, val = carve_validation(load_trials(data_dir, "single", "train"), fraction)
    gfit, gval = carve_validation(load_trials(data_dir, "group", "train"), fraction)
    if limit_trials is not None:
        fit, val = fit[:limit_trials], val[:limit_trials]
        gfit, gval = gfit[:limit_trials], gval[:limit_trials]
    log(f"[artist] {len(fit)} + {len(gfit)} fit / {len(val)} + {len(gval)} validation "
        "single + group trials")  # fmt: skip
    nets, history = train_artist(fit, val, cfg, log=log, group_fit=gfit, group_val=gval)
    settings = {k: v for k, v in asdict(cfg).items() if k != "physics"}
    add_artist_stage(Path(model_dir), nets, settings, cfg.physics)
    log(f"[artist] added to {model_dir}: presets N {nets.presets()}")
    return {k: v for k, v in history.items() if k != "loss"}


@one_line_errors("train_artist")
def main(argv=None) -> int:
    """``python -m ldp_core.training.train_artist --model-dir DIR``: train the artist stage
    and add it to an existing model set (the set's manifest is rewritten)."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m ldp_core.training.train_artist",
        description="Train the artist self-force (the learned reaction of artist scenes) and "
        "add it to an existing model folder.",
    )
    parser.add_argument("--model-dir", required=True, help="model folder to extend (ldp.json)")
    parser.add_argument("--data", default=None, help="FZJ Push folder (default: LDP_DATA or "
                        "../shared/data/fzj_push)")  # fmt: skip
    parser.add_argument("--iterations", type=int, default=ArtistTrainConfig.iterations,
                        help="optimisation steps (default %(default)s)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--fraction", type=float, default=1.0,
                        help="share of the fit trials (0.25 for models/fraction_25)")  # fmt: skip
    parser.add_argument("--from-set", metavar="DIR",
                        help="train nothing: carry the artist stage of the model set DIR "
                        "into --model-dir unchanged (its outputs are checked)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.from_set:
        from .export_ipm import carry_artist_stage

        carry_artist_stage(Path(args.from_set), Path(args.model_dir))
        print(f"[artist] carried the artist stage of {args.from_set} into {args.model_dir}")
        return 0
    torch.set_num_threads(args.threads)
    cfg = ArtistTrainConfig(iterations=args.iterations, seed=args.seed)
    add_to_model_set(args.data, args.model_dir, cfg, fraction=args.fraction)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
