"""The LDP rollout: IPMs stepped forward under balance, friction, push and interaction.

This is the only place where the net force is assembled and the IPMs are stepped,
for physics-only prediction, onnxruntime inference and torch training alike
(``learned`` supplies the networks; ``None`` = physics only).

Shapes: B scenes × N people; T frames (60 Hz). Units as in ``dynamics``.
``F_net = F_pd + F_self-nn + f + F_push + F_inta`` (spec §5) outside push-replace
windows; inside them (dataset pushes derived by inverse dynamics, which already hold
the person's own reaction) ``F_net = F_push (+ f if keep_friction)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

from ..skeleton import DT
from . import constants as K
from .backend import namespace
from .dynamics import step
from .forces import (
    friction,
    interaction_features,
    interaction_torques,
    neighbours,
    pairwise,
    pd_balance,
    repulsion,
)


class RolloutInput(NamedTuple):
    """Initial state and pushes of B scenes with N people.

    q0, qd0: (B, N, 4); rod0, mass: (B, N) m, kg; push: (B, N, T−1, 4) generalized
    force per step (row t acts in step t → t+1); replace: (B, N, T−1) 1 where the push
    row replaces the other forces, else 0 (the push is then added); present: (B, N)
    1 for real people, 0 for padding (padding never interacts).
    """

    q0: Any
    qd0: Any
    rod0: Any
    mass: Any
    push: Any
    replace: Any
    present: Any


class RolloutOutput(NamedTuple):
    """q, qd: (B, N, T, 4); rod: (B, N, T); force: (B, N, T−1, 4) net force of each step."""

    q: Any
    qd: Any
    rod: Any
    force: Any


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
    """Switches of the force model (defaults = the project's validated choices)."""

    keep_friction_in_window: bool = False
    use_pd: bool = True
    use_repulsion: bool = True
    use_torques: bool = True
    gated_repulsion: bool = True
    friction: float = K.FRICTION
    dt: float = DT


INTERACTION_GATE_SPEED = 0.2  # m/s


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


def relative_speed_gate(qd, speed=INTERACTION_GATE_SPEED):
    """min(1, |ṙ_j − ṙ_n| / speed) per pair (B, N, N): the learned interaction correction
    vanishes between people at rest relative to each other."""
    xp = namespace(qd)
    rel = -pairwise(qd[..., :2])  # ṙ_j − ṙ_n
    # sqrt(·+ε) − sqrt(ε): smooth, and exactly 0 at rest
    norm = xp.sqrt(xp.sum(rel * rel, axis=-1) + 1e-12) - 1e-6
    return xp.clip(norm / speed, None, 1.0)


def rollout(inp: RolloutInput, steps: int, learned: LearnedForces | None = None,
            config: PhysicsConfig = PhysicsConfig()) -> RolloutOutput:  # fmt: skip
    """Simulate ``steps`` steps from ``inp``; frame 0 is the input state.

    The learned self-force and rod change are taken relative to their value for the
    person standing still in the initial pose (a twin LSTM state fed the rest state),
    and the learned interaction is gated by relative speed, so that an unpushed
    person stays exactly still whatever the networks learned.
    """
    xp = namespace(inp.q0, inp.push)
    q, qd, rod = inp.q0, inp.qd0, inp.rod0
    zero = xp.zeros_like(q[..., 0])
    s_prev = xp.stack([qd[..., 0], qd[..., 1], q[..., 2], q[..., 3]], axis=-1)
    target = xp.stack([zero, zero, inp.q0[..., 2], inp.q0[..., 3]], axis=-1)
    pair_present = inp.present[..., :, None] * inp.present[..., None, :]
    if learned is not None:
        at_rest = 0 * inp.q0
        rest_self = self_features(inp.q0, at_rest, inp.mass)
        rest_force = pd_balance(target, target, target, inp.rod0, inp.mass) if config.use_pd else 0
        rest_rod = learned.rod_delta(
            rod_features(inp.q0, at_rest, rest_force + at_rest, inp.mass, inp.rod0, inp.rod0)
        )
        hidden = learned.initial_hidden(q, (2, *q.shape[:-1]))
    mu = learned.friction_coefficient() if learned is not None else config.friction
    qs, qds, rods, forces = [q], [qd], [rod], []
    for t in range(steps):
        s = xp.stack([qd[..., 0], qd[..., 1], q[..., 2], q[..., 3]], axis=-1)
        f_self = pd_balance(s, s_prev, target, rod, inp.mass) if config.use_pd else 0 * q
        if learned is not None:
            both = xp.stack([self_features(q, qd, inp.mass), rest_self], axis=0)
            f_nn, hidden = learned.self_force(both, hidden)
            f_self = f_self + (f_nn[0] - f_nn[1])
        f_fric = friction(qd, mu)
        f_inta = 0 * q
        if q.shape[-2] > 1:
            mask = neighbours(q) * pair_present
            if config.use_repulsion:
                f_inta = f_inta + repulsion(q, qd, mask, config.dt, gated=config.gated_repulsion)
            if config.use_torques:
                f_inta = f_inta + interaction_torques(q, mask)
            if learned is not None:
                corr = learned.interaction(interaction_features(q, qd))
                weight = mask * relative_speed_gate(qd)
                f_inta = f_inta + xp.sum(weight[..., None] * corr, axis=-2)
        push = inp.push[..., t, :]
        rep = inp.replace[..., t][..., None]
        kept = f_fric if config.keep_friction_in_window else 0 * f_fric
        f_net = (1 - rep) * (f_self + f_fric + f_inta) + rep * kept + push
        if learned is not None:
            delta = learned.rod_delta(rod_features(q, qd, f_self, inp.mass, rod, inp.rod0))
            rod = xp.clip(rod + delta - rest_rod, K.ROD_MIN, K.ROD_MAX)
        s_prev = s
        q, qd = step(q, qd, rod, inp.mass, f_net, config.dt)
        qs.append(q)
        qds.append(qd)
        rods.append(rod)
        forces.append(f_net)
    return RolloutOutput(
        q=xp.stack(qs, axis=-2),
        qd=xp.stack(qds, axis=-2),
        rod=xp.stack(rods, axis=-1),
        force=xp.stack(forces, axis=-2) if forces else None,
    )
