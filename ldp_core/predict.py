"""Predict an artist scene: IPM rollout in each person's own frame, restoration, resampling.

``Predictor(model_dir).predict(scene, progress=None) -> Prediction`` (numpy + onnxruntime).

Two regimes, chosen per scene:

* **Artist scenes** (Cartesian or preset pushes only). Everyone is simulated in their own
  frame (``physics.frames``: the heading of their first pose), so a rotated scene gives the
  rotated motion. A push ``F`` at ``height_m`` above the floor acts as ``J(q_t)ᵀF`` on the
  pendulum, re-evaluated every step and *added* to the other forces (an external push is
  a force like any other). The self-force is the gravity-compensated PD balance alone:
  the learned LSTM correction, trained on ~1 s windows whose push rows replace all other
  forces, has a walk attractor (above ~100 N for 1/6 s people walk off at ~2 m/s and never
  stop; see ``docs/SCENES.md``, "Dynamics"), so it is not used here; nor is the learned
  interaction MLP, which injects momentum down a line (the front of a 10-person line
  walked 2.4 m away from a push that moved the pushed person 0.2 m). Kept learned parts:
  friction μ (unless the scene overrides it) and the rod-length MLP; the analytic
  interaction is made momentum-conserving (repulsion gated on relative speed), plus body
  contact between hips and torques gated by relative speed, so nobody passes through
  anybody and people at rest never push each other. A person whose pendulum has
  not moved yet keeps their first pose exactly (restoration starts when it first moves).
* **Dataset protocol** (any ``generalized`` push rows): world axes for everyone, the push
  rows replace the other forces, the learned LSTM correction is on — exactly
  ``ldp evaluate``, so ``ldp scene-from-trial`` scenes reproduce its predictions.

The model steps at 60 Hz; outputs are sampled at the scene's fps (frame k at k / fps s;
between 60 Hz steps, root positions are interpolated linearly and rotations spherically).
Units: m, s, kg, N, rad; +z up.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .bvh import Motion
from .errors import LDPError, SceneError
from .kinematics import motion_positions
from .physics.frames import heading_from_pose, rotate_xy, state_in_frame
from .physics.mapping import pendulum_to_hip, skeleton_to_pendulum
from .physics.rollout import COMPONENTS, RolloutInput, rollout
from .rotations import interpolate_rotations
from .runtime.foot_contact import FootContactConfig, clean_foot_contacts
from .runtime.predictor import LDPPredictor
from .scene import Push, Scene
from .skeleton import FPS, HIP

REST_SPEED = 0.05  # m/s: below this hip speed a person is at rest
PRESETS_FILE = Path(__file__).resolve().parent / "assets" / "presets.json"
DEFAULT_MODELS = Path(__file__).resolve().parent.parent / "models"


#: The physics switches of artist scenes on top of the manifest's (module docstring;
#: the alternatives tried, with their numbers, are in docs/SCENES.md, "Dynamics").
ARTIST_SWITCHES = {
    "learned_self_force": False,
    "learned_interaction": False,
    "symmetric_repulsion": True,
    "gate_torques": True,
    "contact": True,
}


#: Foot-contact cleanup of artist scenes: the IK may stretch a leg fully (the default
#: 0.999 bends a straight standing leg by ~1 cm, so bystanders' knees would move).
ARTIST_FOOT_CONTACT = FootContactConfig(max_reach=1.0)


class Cancelled(LDPError):
    """The progress callback asked to stop; nothing was written."""


def default_model_dir() -> Path:
    """The repository's ``models/`` folder (the shipped model set)."""
    return DEFAULT_MODELS


def load_presets() -> dict:
    """The calibrated push presets (``scripts/calibrate_presets.py``): label → impulse N·s."""
    try:
        return json.loads(PRESETS_FILE.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SceneError(f"push presets {PRESETS_FILE} cannot be read: {exc}") from None


def preset_force(push: Push, fps: int, presets: dict | None = None) -> np.ndarray:
    """World force (3,) N of a preset push: its impulse spread over the push's duration."""
    presets = presets or load_presets()
    impulse = float(presets["impulse_Ns"][push.preset])
    magnitude = impulse / (push.duration_frames / fps)
    angle = math.radians(push.direction_deg)
    return np.array([magnitude * math.cos(angle), magnitude * math.sin(angle), 0.0])


@dataclasses.dataclass(frozen=True, eq=False)
class Prediction:
    """What ``Predictor.predict`` returns.

    motions: name → Motion (``scene.frames`` frames at 1/fps s, frame 0 = the placed pose);
    heading: (N,) rad, each person's own frame; q, qd: (N, S+1, 4) IPM states per 60 Hz step
    in world axes; rod: (N, S+1) m; cart_height: (N,) m; forces: component → (N, S, 4)
    generalized force per step in each person's own frame (x forward), components ``pd,
    self_nn, friction, push, interaction, net``; protocol: True for dataset-protocol scenes.
    """

    scene: Scene
    motions: dict
    heading: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    rod: np.ndarray
    cart_height: np.ndarray
    forces: dict
    protocol: bool
    model_id: str

    @property
    def names(self) -> tuple[str, ...]:
        return self.scene.names

    def positions(self, name: str) -> np.ndarray:
        """World joint positions (frames, 22, 3) m of one person."""
        return motion_positions(self.motions[name])

    def step_index(self) -> np.ndarray:
        """60 Hz step (floor) of every scene frame: (frames,)."""
        k = np.arange(self.scene.frames)
        return (k * FPS) // self.scene.fps

    def net_force(self, name: str) -> np.ndarray:
        """Net generalized force (frames, 4) ``[F_x N, F_y N, τ_θ N·m, τ_φ N·m]`` in the
        person's own frame, sampled at scene frames (the step that starts at or before)."""
        n = self.names.index(name)
        net = self.forces["net"][n]
        if net.shape[0] == 0:
            return np.zeros((self.scene.frames, 4))
        return net[np.clip(self.step_index(), 0, net.shape[0] - 1)]

    def hip_path(self) -> np.ndarray:
        """IPM hip point (N, S+1, 3) m per 60 Hz step, world axes."""
        return pendulum_to_hip(self.q, self.rod, self.cart_height[:, None])

    def summary(self) -> dict:
        """Per person: travel (m), peak hip speed (m/s), time to rest after the last push
        (s; None if still moving at the end), number of pushes; plus model and scene ids."""
        hips = self.hip_path()
        speed = np.linalg.norm(np.diff(hips[..., :2], axis=1), axis=-1) * FPS
        people = {}
        for n, name in enumerate(self.names):
            pushes = [p for p in self.scene.pushes if p.person == name]
            last = max((_push_end_step(p, self.scene.fps) for p in pushes), default=0)
            moving = np.flatnonzero(speed[n] >= REST_SPEED)
            if moving.size == 0:
                rest = 0.0
            elif moving[-1] >= speed.shape[1] - 1:
                rest = None
            else:
                rest = max(0.0, (moving[-1] + 1 - last) / FPS)
            travel = hips[n, -1, :2] - hips[n, 0, :2]
            people[name] = {
                "travel_m": round(float(np.linalg.norm(travel)), 4),
                "travel_xy_m": [round(float(v), 4) for v in travel],
                "peak_speed_m_s": round(float(speed[n].max()) if speed.size else 0.0, 4),
                "time_to_rest_s": None if rest is None else round(rest, 4),
                "pushes": len(pushes),
                "heading_deg": round(math.degrees(float(self.heading[n])), 4),
            }
        return {
            "people": people,
            "fps": self.scene.fps,
            "frames": self.scene.frames,
            "protocol": "dataset" if self.protocol else "artist",
            "model": self.model_id,
            "scene_sha256": scene_hash(self.scene),
        }


def _push_end_step(push: Push, fps: int) -> int:
    if push.generalized is not None:
        return push.start_frame * FPS // fps + push.duration_frames
    return -(-(push.start_frame + push.duration_frames) * FPS // fps)


def scene_hash(scene: Scene) -> str:
    """SHA-256 of a scene's content (settings, poses, masses, pushes)."""
    h = hashlib.sha256()
    h.update(json.dumps([scene.fps, scene.frames, scene.seed, scene.friction]).encode())
    for p in scene.people:
        h.update(p.name.encode() + np.float64(p.mass_kg).tobytes())
        for arr in (p.pose.offsets, p.pose.root_positions, p.pose.rotations):
            h.update(np.ascontiguousarray(arr).tobytes())
    for push in scene.pushes:
        h.update(
            json.dumps(
                [
                    push.person,
                    push.start_frame,
                    push.duration_frames,
                    push.preset,
                    push.direction_deg,
                    push.height_m,
                ]
            ).encode()
        )
        for arr in (push.force_N, push.generalized):
            if arr is not None:
                h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.hexdigest()


def num_steps(scene: Scene) -> int:
    """60 Hz steps that cover the scene's frames: ceil((frames − 1) · 60 / fps)."""
    return -(-(scene.frames - 1) * FPS // scene.fps)


def build_inputs(scene: Scene, presets: dict | None = None):
    """Rollout input (B = 1) of a scene, with each person's heading and cart height.

    Returns (RolloutInput, heading (N,), cart_height (N,), protocol flag).
    """
    n = len(scene.people)
    steps = num_steps(scene)
    protocol = any(p.generalized is not None for p in scene.pushes)
    positions = np.stack([motion_positions(p.pose)[0] for p in scene.people])  # (N, 22, 3)
    pend = skeleton_to_pendulum(positions[:, None])
    q_world, rod0, height = pend.q[:, 0], pend.rod_length[:, 0], pend.cart_height
    heading = np.zeros(n) if protocol else heading_from_pose(positions)
    q0, _ = state_in_frame(q_world, 0 * q_world, 0 * heading, heading)
    push = np.zeros((n, steps, 4))
    replace = np.zeros((n, steps))
    force = np.zeros((n, steps, 3))
    distance = np.zeros((n, steps))
    index = {name: i for i, name in enumerate(scene.names)}
    t = np.arange(steps)
    for k, p in enumerate(scene.pushes):
        i = index[p.person]
        if p.generalized is not None:
            if (p.start_frame * FPS) % scene.fps:
                raise SceneError(
                    f"scene: pushes[{k}].start_frame: generalized rows start on a 60 Hz step; "
                    f"frame {p.start_frame} at {scene.fps} fps does not"
                )
            t0 = p.start_frame * FPS // scene.fps
            rows = p.generalized[: max(0, steps - t0)]
            push[i, t0 : t0 + len(rows)] += rows
            replace[i, t0 : t0 + len(rows)] = 1.0
            continue
        world = p.force_N if p.force_N is not None else preset_force(p, scene.fps, presets)
        active = (t * scene.fps >= p.start_frame * FPS) & (
            t * scene.fps < (p.start_frame + p.duration_frames) * FPS
        )
        local = rotate_xy(world[None], -heading[i : i + 1])[0]
        force[i, active] += local
        distance[i, active] = max(p.height_m - float(height[i]), 0.05)
    inp = RolloutInput(
        q0=q0[None],
        qd0=np.zeros((1, n, 4)),
        rod0=rod0[None],
        mass=np.array([[p.mass_kg for p in scene.people]]),
        push=push[None],
        replace=replace[None],
        present=np.ones((1, n)),
        push_force=force[None],
        push_distance=distance[None],
        heading=heading[None],
    )
    return inp, heading, height, protocol


class Predictor:
    """Loads a model set once and predicts scenes (see the module docstring).

    model_dir: a folder with ``ldp.json`` (None = the shipped ``models/``); foot_contact:
    plant the feet during ground contacts after restoration (on by default).
    """

    def __init__(self, model_dir=None, foot_contact: bool = True):
        self.model_dir = Path(model_dir) if model_dir is not None else default_model_dir()
        self.core = LDPPredictor(self.model_dir, foot_contact=foot_contact)
        self.foot_contact = bool(foot_contact)
        manifest = json.dumps(self.core.manifest, sort_keys=True).encode()
        self.model_id = hashlib.sha256(manifest).hexdigest()[:16]

    def physics(self, scenario: str, protocol: bool, friction: float | None):
        """Physics settings: the manifest's for ``scenario``, plus the artist switches."""
        config = self.core.physics(scenario)
        if protocol:
            return config
        return dataclasses.replace(config, **ARTIST_SWITCHES, friction_override=friction)

    def simulate(self, scene: Scene, on_step=None):
        """IPM rollout of a scene (no restoration) → (RolloutOutput local to each person's
        frame, heading (N,), cart height (N,), protocol flag)."""
        inp, heading, height, protocol = build_inputs(scene)
        steps = inp.push.shape[2]
        scenario = "single" if len(scene.people) == 1 else "group"
        config = self.physics(scenario, protocol, scene.friction)
        out = rollout(
            inp, steps, self.core.forces[scenario], config, record_components=True, on_step=on_step
        )
        return out, heading, height, protocol

    def predict(self, scene: Scene, progress: Callable[[int, int], object] | None = None):
        """Predict every person of ``scene`` → ``Prediction``.

        progress(done, total) is called while working; returning False raises ``Cancelled``.
        """
        n = len(scene.people)
        steps = num_steps(scene)
        total = 2 * steps + 1

        def report(done: int) -> None:
            if progress is not None and progress(done, total) is False:
                raise Cancelled("prediction cancelled")

        report(0)
        out, heading, height, protocol = self.simulate(scene, on_step=lambda t: report(t + 1))
        q_local, qd_local, rod = out.q[0], out.qd[0], out.rod[0]
        psi = heading[:, None]
        q, qd = state_in_frame(q_local, qd_local, psi + 0 * q_local[..., 0], 0 * psi)
        forces = {k: v[0] for k, v in (out.components or {}).items()}
        forces["net"] = out.force[0] if out.force is not None else np.zeros((n, 0, 4))
        for name in COMPONENTS:
            forces.setdefault(name, np.zeros((n, 0, 4)))
        activity = None if protocol else body_activity(q_local, qd_local, rod)
        first = [p.pose for p in scene.people]
        motions = self.core.restorer.restore(first, q, rod, height, activity=activity)
        report(2 * steps)
        if self.foot_contact:
            motions = clean_foot_contacts(motions, None if protocol else ARTIST_FOOT_CONTACT)
        sampled = {
            p.name: resample(m, scene.fps, scene.frames)
            for p, m in zip(scene.people, motions, strict=True)
        }
        report(total)
        return Prediction(
            scene, sampled, heading, q, qd, rod, height, forces, protocol, self.model_id
        )


#: Pendulum speeds at which the restored body moves fully (artist scenes): cart speed m/s,
#: lean rate rad/s. Below them the body's own motion fades out, so a person at rest stands.
ACTIVE_CART_SPEED = 0.15
ACTIVE_LEAN_RATE = 0.3


def body_activity(q, qd, rod) -> np.ndarray:
    """How much the restored body may move per 60 Hz frame (N, T) in [0, 1], from the
    pendulum: 0 before the pendulum first moves (the first pose is kept exactly), then
    ``min(1, max(|cart velocity| / 0.15 m/s, |lean rate| / 0.3 rad/s))``."""
    cart_v = np.linalg.norm(qd[..., :2], axis=-1)
    lean = np.max(np.abs(qd[..., 2:]), axis=-1)
    act = np.clip(np.maximum(cart_v / ACTIVE_CART_SPEED, lean / ACTIVE_LEAN_RATE), 0.0, 1.0)
    moved = np.any(np.abs(q - q[:, :1]) > 1e-9, axis=-1) | (np.abs(rod - rod[:, :1]) > 1e-9)
    act[~np.logical_or.accumulate(moved, axis=1)] = 0.0
    return act


def resample(motion: Motion, fps: int, frames: int) -> Motion:
    """A 60 Hz motion sampled at ``fps`` for ``frames`` frames (frame k at k / fps s)."""
    pos = np.arange(frames) * FPS / fps
    lo = np.floor(pos + 1e-9).astype(int)
    lo = np.clip(lo, 0, motion.num_frames - 1)
    hi = np.clip(lo + 1, 0, motion.num_frames - 1)
    w = np.clip(pos - lo, 0.0, 1.0)
    exact = w < 1e-9
    root = np.where(exact[:, None], motion.root_positions[lo],
                    (1 - w[:, None]) * motion.root_positions[lo] + w[:, None] * motion.root_positions[hi])  # fmt: skip # noqa: E501
    rot = motion.rotations[lo].copy()
    if not exact.all():
        idx = np.flatnonzero(~exact)
        rot[idx] = interpolate_rotations(
            motion.rotations[lo[idx]],
            motion.rotations[hi[idx]],
            np.broadcast_to(w[idx, None], (idx.size, rot.shape[1])),
        )
    return Motion(motion.offsets, root, rot, frame_time=1.0 / fps)


def hip_positions(prediction: Prediction) -> dict:
    """name → world hip positions (frames, 3) m."""
    return {name: prediction.positions(name)[:, HIP] for name in prediction.names}
