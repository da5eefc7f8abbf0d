"""The LDP rollout: IPMs stepped forward under balance, friction, push and interaction.

This is the only place where the net force is assembled and the IPMs are stepped,
for physics-only prediction, onnxruntime inference and torch training alike
(``learned`` supplies the networks; ``None`` = physics only). ``rollout_init(inp) ->
(RolloutParams, RolloutState)`` and ``rollout_step(params, state, step_input(inp, t)) ->
(RolloutState, StepOutput)`` are the step-level API, on plain arrays (a spatially split
simulation, ``ldp_core.distributed``, steps its tiles with them); ``rollout`` is their loop.

Shapes: B scenes × N people; T frames (60 Hz). Units as in ``dynamics``.
``F_net = F_pd + F_self-nn + f + F_push + F_inta`` (spec §5) outside push-replace
windows; inside them (dataset pushes derived by inverse dynamics, which already hold
the person's own reaction) ``F_net = F_push (+ f if keep_friction)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from ..errors import SimulationError
from ..skeleton import DT
from . import constants as K
from .backend import namespace
from .dynamics import step
from .forces import (
    contact,
    friction,
    interaction_features_pairs,
    interaction_torques_pairs,
    neighbours,
    pair_states,
    pd_balance,
    push_to_generalized,
    repulsion_pairs,
)
from .frames import rotate_xy, state_in_frame
from .mapping import LeanTrig, lean_trig
from .neighbours import find_neighbours
from .self_frame import (
    MIRROR_FEATURES,
    MIRROR_FEATURES_PUSH,
    MIRROR_OUTPUTS,
    balance_features,
    balance_force,
    balance_frame,
    lean_aligned,
    mirror,
    rod_kinematics,
    standing_rod,
    with_push,
)


class RolloutInput(NamedTuple):
    """Initial state and pushes of B scenes with N people.

    q0, qd0: (B, N, 4); rod0, mass: (B, N) m, kg; push: (B, N, T−1, 4) generalized
    force per step (row t acts in step t → t+1); replace: (B, N, T−1) 1 where the push
    row replaces the other forces, else 0 (the push is then added); present: (B, N)
    1 for real people, 0 for padding (padding never interacts).

    Artist scenes add: push_force (B, N, T−1, 3) Cartesian push (N) in each person's own
    frame, applied at push_distance (B, N, T−1) m up the rod — its generalized force
    ``J(q_t)ᵀ F`` is re-evaluated every step and added to the other forces; heading
    (B, N) ψ (rad) of each person's own frame (``frames``): q, qd are then local to it.
    group: (B, N) int, people of different groups never interact (several scenes in one
    batch row, ``ScenePredictor.predict_many``); None = one group per batch row.
    """

    q0: Any
    qd0: Any
    rod0: Any
    mass: Any
    push: Any
    replace: Any
    present: Any
    push_force: Any = None
    push_distance: Any = None
    heading: Any = None
    group: Any = None


class RolloutOutput(NamedTuple):
    """q, qd: (B, N, T, 4); rod: (B, N, T); force: (B, N, T−1, 4) net force of each step;
    components: with ``record_components``, each part of the force per step (B, N, T−1, 4):
    ``pd, self_nn, friction, push, interaction`` (``COMPONENTS``), else None."""

    q: Any
    qd: Any
    rod: Any
    force: Any
    components: Any = None


COMPONENTS = ("pd", "self_nn", "friction", "push", "interaction")


class LearnedForces(Protocol):
    """The learned parts of LDP, shared by all people (torch modules or ONNX sessions)."""

    def initial_hidden(self, like, batch: tuple[int, ...]) -> Any: ...

    def self_force(self, features, hidden) -> tuple[Any, Any]:
        """features (..., 7) = [θ, φ, ẋ, ẏ, θ̇, φ̇, M] → (force (..., 4), hidden)."""

    def rod_delta(self, features) -> Any:
        """features (..., 13) = [θ, φ, ẋ, ẏ, θ̇, φ̇, F_self(4), M, l, l₀] → Δl (B, N) m."""

    def interaction(self, features) -> Any:
        """features (B, N, N, 10) raw pair features → correction force (B, N, N, 4)."""

    def friction_coefficient(self) -> Any: ...


@dataclass(frozen=True)
class PhysicsConfig:
    """Switches of the force model (defaults = the project's validated choices for the
    dataset protocol; artist scenes use ``ARTIST_PHYSICS`` of ``ldp_core.predict``).

    learned_self_force: add the LSTM correction to the PD balance; gate_torques: scale the
    sign-table torques by the relative-speed gate (people at rest never twist each other);
    contact: hip spring-damper contact between neighbours; friction_override: μ (N·s/m)
    instead of the learned one; symmetric_repulsion: gate the repulsion on relative speed
    (equal and opposite pair forces); learned_interaction: add the interaction MLP;
    balance_frame: the artist self-force (``self_frame``); balance_relative: its rod-vector
    features relative to the standing pose (``p − p₀``: a push from the front meets the
    same standing lean as one from behind); lean_aligned: the artist network sees its rod
    with the standing lean turned onto the fall's direction (``self_frame.lean_aligned``:
    a push from the front or the side meets the lean a push from behind meets);
    push_input: the artist network also sees the size of the push acting on the person
    (``self_frame.with_push``), so that a push can start a reaction that a neighbour's bump
    through the body contact does not.
    """

    keep_friction_in_window: bool = False
    use_pd: bool = True
    use_repulsion: bool = True
    use_torques: bool = True
    gated_repulsion: bool = True
    friction: float = K.FRICTION
    dt: float = DT
    learned_self_force: bool = True
    gate_torques: bool = False
    contact: bool = False
    friction_override: float | None = None
    symmetric_repulsion: bool = False
    learned_interaction: bool = True
    balance_frame: bool = False
    balance_relative: bool = False
    lean_aligned: bool = False
    push_input: bool = False


INTERACTION_GATE_SPEED = 0.2  # m/s
#: Size of the balance frame (``self_frame.balance_frame``, 0 at rest, → 1) at which the
#: artist LSTM's state moves fully (``_balance_lstm``)
WAKE_FRAME = 0.5


def self_features(q, qd, mass):
    """LSTM inputs [θ, φ, ẋ, ẏ, θ̇, φ̇, M]: (B, N, 4) → (B, N, 7)."""
    xp = namespace(q, qd)
    return xp.stack(
        [q[..., 2], q[..., 3], qd[..., 0], qd[..., 1], qd[..., 2], qd[..., 3], mass], axis=-1
    )


def rod_features(q, qd, f_self, mass, rod, rod0):
    """Rod-length MLP inputs [θ, φ, ẋ, ẏ, θ̇, φ̇, F_self(4), M, l, l₀]: (B, N, 13)."""
    xp = namespace(q, f_self)
    state = self_features(q, qd, mass)[..., :6]
    return xp.concat([state, f_self, mass[..., None], rod[..., None], rod0[..., None]], axis=-1)


def _interaction(q, qd, rod, inp, pair_present, learned, config, gate_all):
    """Interaction force on every person (B, N, 4), in each person's own frame, from the
    dense (B, N, N) pair arrays: the torch (training) path, and the oracle of the sparse
    numpy path in the tests. inp: the heading, group and present fields (``RolloutParams``)."""
    if inp.heading is None:
        q_n, qd_n, q_j, qd_j = pair_states(q, qd)
        world = q
        psi_n = None
    else:
        psi_n = inp.heading[..., :, None]
        q_j, qd_j = state_in_frame(
            q[..., None, :, :], qd[..., None, :, :], inp.heading[..., None, :], psi_n
        )
        q_n, qd_n = q[..., :, None, :], qd[..., :, None, :]
        world = rotate_xy(q, inp.heading)
    mask = neighbours(world) * pair_present
    if inp.group is not None:
        mask = mask * (inp.group[..., :, None] == inp.group[..., None, :])
    rod_n, rod_j = rod[..., :, None], rod[..., None, :]
    return _pair_forces(q_n, qd_n, rod_n, q_j, qd_j, rod_j, mask, None, learned, config, gate_all)


def _interaction_sparse(q, qd, rod, inp, learned, config, gate_all, trig: LeanTrig | None = None):
    """``_interaction`` on neighbour lists (numpy): the same pair terms for the pairs
    within the radius only, summed per person in the same order (``neighbours``); trig:
    q's ``mapping.lean_trig`` where the caller has it."""
    shape = q.shape
    m = math.prod(shape[:-1])
    qf, qdf, rodf = q.reshape(m, 4), qd.reshape(m, 4), rod.reshape(m)
    trig = LeanTrig(*(x.reshape(m) for x in (lean_trig(q) if trig is None else trig)))
    scene = np.repeat(np.arange(m // shape[-2]), shape[-2])
    if inp.group is not None:
        groups = np.asarray(inp.group, dtype=np.int64).reshape(m)
        groups = groups - groups.min()
        scene = scene * (int(groups.max()) + 1) + groups
    group = np.where(inp.present.reshape(m) > 0, scene, -1)
    heading = None if inp.heading is None else inp.heading.reshape(m)
    world = qf if heading is None else rotate_xy(qf, heading)
    lists = find_neighbours(world[:, :2], group, K.NEIGHBOUR_RADIUS)
    if lists.width == 0:
        return 0 * q
    idx = lists.index
    q_n, qd_n = qf[:, None, :], qdf[:, None, :]
    if heading is None:
        q_j, qd_j = qf[idx], qdf[idx]
    else:
        trig_j = LeanTrig(*(x[idx] for x in trig))
        q_j, qd_j = state_in_frame(qf[idx], qdf[idx], heading[idx], heading[:, None], trig_j)
    f = _pair_forces(
        q_n, qd_n, rodf[:, None], q_j, qd_j, rodf[idx], lists.valid, lists, learned, config,
        gate_all, LeanTrig(*(x[:, None] for x in trig)),
    )  # fmt: skip
    return f.reshape(shape)


def _pair_forces(
    q_n, qd_n, rod_n, q_j, qd_j, rod_j, mask, lists, learned, config, gate_all, trig_n=None
):
    """Sum of the interaction terms over the j axis of pair states (``forces.pair_states``
    layout, dense (…, N, N) or neighbour lists (M, K)); mask: 1 for pairs that interact.
    With ``lists`` the interaction MLP runs on the real pairs only. trig_n: q_n's
    ``mapping.lean_trig`` where the caller has it."""
    xp = namespace(q_n, qd_n)
    f = 0 * q_n[..., 0, :]
    gate = relative_speed_gate_pairs(qd_n, qd_j) if (gate_all or learned is not None) else None
    if config.use_repulsion:
        f = f + repulsion_pairs(
            q_n,
            qd_n,
            q_j,
            qd_j,
            mask,
            config.dt,
            gated=config.gated_repulsion,
            symmetric=config.symmetric_repulsion,
        )
    if config.use_torques:
        f = f + interaction_torques_pairs(q_n, q_j, mask * gate if config.gate_torques else mask)
    if config.contact:
        f = f + contact(q_n, qd_n, rod_n, q_j, qd_j, rod_j, mask, gate, trig_n=trig_n)
    if learned is not None and config.learned_interaction:
        features = interaction_features_pairs(q_n, qd_n, q_j, qd_j)
        if lists is None:
            corr = learned.interaction(features)
        else:
            n, slot = lists.pairs[:, 0], lists.slot
            corr = np.zeros((*features.shape[:-1], 4))
            if n.size:
                corr[n, slot] = learned.interaction(features[n, slot])
        f = f + xp.sum((mask * gate)[..., None] * corr, axis=-2)
    return f


def relative_speed_gate_pairs(qd_n, qd_j, speed=INTERACTION_GATE_SPEED):
    """min(1, |ṙ_j − ṙ_n| / speed) per pair (..., N, N) of pair states (see
    ``forces.pair_states``): the learned interaction and the gated terms vanish between
    people at rest relative to each other."""
    xp = namespace(qd_n, qd_j)
    rel = qd_j[..., :2] - qd_n[..., :2]
    # sqrt(·+ε) − sqrt(ε): smooth, and exactly 0 at rest
    norm = xp.sqrt(xp.sum(rel * rel, axis=-1) + 1e-12) - 1e-6
    return xp.clip(norm / speed, None, 1.0)


class RolloutParams(NamedTuple):
    """What stays fixed during a rollout (``rollout_init``); per person (B, N, ...).

    rod0, mass, present, heading, group: as in ``RolloutInput``; target: (B, N, 4) the PD
    target ``[0, 0, θ₀, φ₀]``; rest_self: (B, N, 7) LSTM features of each person at rest in
    the initial pose, rest_rod: (B, N) m the rod MLP's Δl there (both None without
    ``learned`` and with the artist stage's ``balance_frame``); mu: friction coefficient
    (N·s/m, a scalar); dense: pair terms on dense (B, N, N) arrays with pair_present
    (B, N, N), else on neighbour lists (pair_present None).
    """

    rod0: Any
    mass: Any
    present: Any
    heading: Any
    group: Any
    target: Any
    rest_self: Any
    rest_rod: Any
    mu: Any
    dense: bool
    pair_present: Any = None


class RolloutState(NamedTuple):
    """The state stepped by ``rollout_step``: q, qd (B, N, 4); rod (B, N) m; s_prev (B, N, 4)
    ``[ẋ, ẏ, θ, φ]`` one step before (the PD's difference term); hidden: the LSTM state in
    ``learned.initial_hidden``'s layout, or None when the LSTM is off."""

    q: Any
    qd: Any
    rod: Any
    s_prev: Any
    hidden: Any = None


class StepInput(NamedTuple):
    """The pushes of one step t → t+1: push (B, N, 4), replace (B, N), push_force (B, N, 3)
    and push_distance (B, N) or None (the rows t of the ``RolloutInput`` fields)."""

    push: Any
    replace: Any
    push_force: Any = None
    push_distance: Any = None


class StepOutput(NamedTuple):
    """force: (B, N, 4) net force of the step; components: with ``record_components``, the
    parts ``COMPONENTS`` (each (B, N, 4), zero inside push-replace windows but the push)."""

    force: Any
    components: Any = None


def step_input(inp: RolloutInput, t: int) -> StepInput:
    """The pushes of step t of ``inp``."""
    force = None if inp.push_force is None else inp.push_force[..., t, :]
    distance = None if inp.push_distance is None else inp.push_distance[..., t]
    return StepInput(inp.push[..., t, :], inp.replace[..., t], force, distance)


def rollout_init(
    inp: RolloutInput,
    learned: LearnedForces | None = None,
    config: PhysicsConfig = PhysicsConfig(),
    dense_pairs: bool | None = None,
) -> tuple[RolloutParams, RolloutState]:
    """Parameters and state at frame 0 of ``inp`` (see ``rollout``)."""
    xp = namespace(inp.q0, inp.push)
    dense = xp.name != "numpy" if dense_pairs is None else dense_pairs
    q, qd, rod = inp.q0, inp.qd0, inp.rod0
    zero = xp.zeros_like(q[..., 0])
    s_prev = xp.stack([qd[..., 0], qd[..., 1], q[..., 2], q[..., 3]], axis=-1)
    target = xp.stack([zero, zero, inp.q0[..., 2], inp.q0[..., 3]], axis=-1)
    pair_present = inp.present[..., :, None] * inp.present[..., None, :] if dense else None
    use_lstm = learned is not None and config.learned_self_force
    rest_self = rest_rod = hidden = None
    if learned is not None and config.balance_frame:
        # four LSTM streams: the state, the rest twin, and their mirror images
        hidden = learned.initial_hidden(q, (4, *q.shape[:-1])) if use_lstm else None
    elif learned is not None:
        at_rest = 0 * inp.q0
        rest_self = self_features(inp.q0, at_rest, inp.mass)
        rest_force = pd_balance(target, target, target, inp.rod0, inp.mass) if config.use_pd else 0
        rest_rod = learned.rod_delta(
            rod_features(inp.q0, at_rest, rest_force + at_rest, inp.mass, inp.rod0, inp.rod0)
        )
        hidden = learned.initial_hidden(q, (2, *q.shape[:-1])) if use_lstm else None
    if config.friction_override is not None:
        mu = config.friction_override
    else:
        mu = learned.friction_coefficient() if learned is not None else config.friction
    params = RolloutParams(
        inp.rod0, inp.mass, inp.present, inp.heading, inp.group, target, rest_self, rest_rod,
        mu, dense, pair_present,
    )  # fmt: skip
    return params, RolloutState(q, qd, rod, s_prev, hidden)


def rollout_step(
    params: RolloutParams,
    state: RolloutState,
    push: StepInput,
    learned: LearnedForces | None = None,
    config: PhysicsConfig = PhysicsConfig(),
    record_components: bool = False,
) -> tuple[RolloutState, StepOutput]:
    """One step t → t+1: the net force on every person from ``state`` (frame t) and the
    step's pushes, the rod update, and the IPM step. The only place where forces are
    assembled. A person's step depends on their own rows and, through the pair terms, on
    the q, qd, rod and heading of the people within the interaction radius only."""
    xp = namespace(state.q, push.push)
    q, qd, rod, hidden = state.q, state.qd, state.rod, state.hidden
    trig = lean_trig(q)  # the lean angles' sines and cosines, for every term below
    use_lstm = learned is not None and config.learned_self_force
    s = xp.stack([qd[..., 0], qd[..., 1], q[..., 2], q[..., 3]], axis=-1)
    f_pd = pd_balance(s, state.s_prev, params.target, rod, params.mass) if config.use_pd else 0 * q
    f_nn = 0 * q
    delta_nn = None
    if use_lstm and config.balance_frame:
        kinematics = rod_kinematics(q, qd, rod, trig)
        trig_rest = lean_trig(params.target)
        p_rest = standing_rod(params.target, params.rod0, trig_rest)
        frame = balance_frame(q, qd, rod, params.target, params.rod0, kinematics, p_rest)
        stand = (params.target, params.rod0) if config.balance_relative else None
        at_rest = rod_kinematics(params.target, 0 * qd, params.rod0, trig_rest)
        if config.lean_aligned:
            kinematics = lean_aligned(kinematics, p_rest, frame)
            at_rest = lean_aligned(at_rest, p_rest, frame)
        now = balance_features(q, qd, rod, params.mass, frame, stand, kinematics, p_rest)
        rest = balance_features(params.target, 0 * qd, params.rod0, params.mass, frame, stand,
                                at_rest, p_rest)  # fmt: skip
        signs = MIRROR_FEATURES
        if config.push_input:
            now, rest = with_push(now, push.push_force), with_push(rest, None)
            signs = MIRROR_FEATURES_PUSH
        streams = [now, rest, mirror(now, signs), mirror(rest, signs)]
        out_nn, hidden = _balance_lstm(learned, xp.stack(streams, axis=0), hidden, frame)
        out = 0.5 * (out_nn[0] - out_nn[1] + mirror(out_nn[2] - out_nn[3], MIRROR_OUTPUTS))
        f_nn, delta_nn = balance_force(out, frame, q, rod, trig)
    elif use_lstm:
        both = xp.stack([self_features(q, qd, params.mass), params.rest_self], axis=0)
        out_nn, hidden = learned.self_force(both, hidden)
        f_nn = out_nn[0] - out_nn[1]
    f_self = f_pd + f_nn
    f_fric = friction(qd, params.mu)
    f_inta = 0 * q
    if q.shape[-2] > 1:
        gate_all = config.contact
        if params.dense:
            f_inta = _interaction(
                q, qd, rod, params, params.pair_present, learned, config, gate_all
            )  # fmt: skip
        else:
            f_inta = _interaction_sparse(q, qd, rod, params, learned, config, gate_all, trig)
    f_push = push.push
    if push.push_force is not None:
        f_push = f_push + push_to_generalized(push.push_force, push.push_distance, q, trig)
    rep = push.replace[..., None]
    kept = f_fric if config.keep_friction_in_window else 0 * f_fric
    f_net = (1 - rep) * (f_self + f_fric + f_inta) + rep * kept + f_push
    if delta_nn is not None:
        rod = xp.clip(rod + delta_nn, K.ROD_MIN, K.ROD_MAX)
    elif learned is not None and not config.balance_frame:
        delta = learned.rod_delta(rod_features(q, qd, f_self, params.mass, rod, params.rod0))
        rod = xp.clip(rod + delta - params.rest_rod, K.ROD_MIN, K.ROD_MAX)
    components = None
    if record_components:
        keep = 1 - rep
        components = tuple(
            value if name == "push" else keep * value
            for name, value in zip(COMPONENTS, (f_pd, f_nn, f_fric, f_push, f_inta), strict=True)
        )
    q_next, qd_next = step(q, qd, rod, params.mass, f_net, config.dt, trig)
    return RolloutState(q_next, qd_next, rod, s, hidden), StepOutput(f_net, components)


def _balance_lstm(learned, streams, hidden, frame):
    """One step of the balance-frame LSTM on its four streams (4, B, N, 9) → outputs
    (4, B, N, 6) and the next hidden state (rows in (4, B, N) order).

    The hidden state moves by ``w = min(1, (|frame| / WAKE_FRAME)²)`` of its step: a person
    exactly at rest (balance frame exactly zero: never pushed, never touched) keeps the
    initial state — their streams are identical, so the learned force is zero anyway — and
    the LSTM wakes smoothly as they start to move (fully at a capture-point offset of about
    1.2 cm, within a step or two of a push). So the reaction does not depend on how long
    somebody stood before the push (training starts every trial at the push), and no hard
    gate decides when the network starts."""
    xp = namespace(streams, frame)
    out, new = learned.self_force(streams, hidden)
    # squared: smooth, and a finite gradient at rest (a square root's is not)
    wake = xp.clip(xp.sum(frame * frame, axis=-1) / WAKE_FRAME**2, None, 1.0).reshape(-1)
    wake = xp.concat([wake] * 4, axis=0)[:, None]
    return out, tuple(b + wake * (a - b) for a, b in zip(new, hidden, strict=True))


def check_finite(q, qd, rod, t: int, people=None) -> None:
    """Raise ``SimulationError`` if step t left anybody's q, q̇ (..., N, 4) or rod (..., N)
    non-finite (numpy only). The scene limits keep this from happening; this keeps a scene
    or a model beyond them from failing later with an unrelated error. people: a name or
    id per row N."""
    if not isinstance(q, np.ndarray):
        return
    ok = np.isfinite(q).all(axis=-1) & np.isfinite(qd).all(axis=-1) & np.isfinite(rod)
    if ok.all():
        return
    rows = np.flatnonzero(~ok.reshape(-1, ok.shape[-1]).all(axis=0))
    who = [str(people[r]) if people is not None else str(r) for r in rows[:5]]
    more = f" and {len(rows) - 5} more" if len(rows) > 5 else ""
    raise SimulationError(
        f"the simulation left the finite numbers at step {t + 1} ({(t + 1) * DT:.3f} s) for "
        f"{'person' if len(rows) == 1 else 'people'} {', '.join(who)}{more}: the scene is "
        "beyond what the physics can integrate (weaker pushes, heavier people or more room "
        "between them)"
    )


def rollout(
    inp: RolloutInput,
    steps: int,
    learned: LearnedForces | None = None,
    config: PhysicsConfig = PhysicsConfig(),
    record_components: bool = False,
    on_step=None,
    dense_pairs: bool | None = None,
    people=None,
) -> RolloutOutput:
    """Simulate ``steps`` steps from ``inp``; frame 0 is the input state: ``rollout_init``,
    then ``rollout_step`` per step.

    The learned self-force and rod change are taken relative to their value for the
    person standing still in the initial pose (a twin LSTM state fed the rest state),
    and the learned interaction is gated by relative speed, so that an unpushed
    person stays exactly still whatever the networks learned. ``on_step(t)`` is called
    after every step (progress; it may raise to stop).

    Interactions: on numpy, between the pairs of neighbour lists built every step
    (``neighbours``; work and memory grow with the pairs that interact); on torch, or with
    ``dense_pairs=True``, on dense (B, N, N) pair arrays (the tests' oracle). Both give
    the same forces (``tests/core/test_sparse.py``). A step that leaves anybody's state
    non-finite raises ``SimulationError`` naming them (``people``: a label per person row).
    """
    xp = namespace(inp.q0, inp.push)
    params, state = rollout_init(inp, learned, config, dense_pairs)
    qs, qds, rods, forces = [state.q], [state.qd], [state.rod], []
    parts = {name: [] for name in COMPONENTS} if record_components else None
    for t in range(steps):
        state, out = rollout_step(
            params, state, step_input(inp, t), learned, config, record_components
        )  # fmt: skip
        check_finite(state.q, state.qd, state.rod, t, people)
        if parts is not None:
            for name, value in zip(COMPONENTS, out.components, strict=True):
                parts[name].append(value)
        qs.append(state.q)
        qds.append(state.qd)
        rods.append(state.rod)
        forces.append(out.force)
        if on_step is not None:
            on_step(t)
    components = None
    if parts is not None and forces:
        components = {name: xp.stack(v, axis=-2) for name, v in parts.items()}
    return RolloutOutput(
        q=xp.stack(qs, axis=-2),
        qd=xp.stack(qds, axis=-2),
        rod=xp.stack(rods, axis=-1),
        force=xp.stack(forces, axis=-2) if forces else None,
        components=components,
    )
