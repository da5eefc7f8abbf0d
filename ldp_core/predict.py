"""Predict an artist scene: IPM rollout in each person's own frame, restoration, resampling.

``ScenePredictor(model_dir).predict(scene, progress=None) -> Prediction`` (numpy + onnxruntime).

Two regimes, chosen per scene:

* **Artist scenes** (Cartesian or preset pushes only). Everyone is simulated in their own
  frame (``physics.frames``: the heading of their first pose), so a rotated scene gives the
  rotated motion. A push ``F`` at ``height_m`` above the floor acts as ``J(q_t)ᵀF`` on the
  pendulum, re-evaluated every step and *added* to the other forces (an external push is
  a force like any other); a preset is the model set's learned force level held for the
  push's duration. With a model set's artist stage (``training.train_artist``) everybody's
  reaction is its learned balance-frame self-force (``physics.self_frame``) on top of the
  PD balance, and people touch through body contact only, with exactly the physics it was
  trained with (the manifest's ``artist`` entry). A set without it falls back to the
  dataset scenario's networks with the learned parts off (``ARTIST_SWITCHES``): the
  dataset LSTM, trained on ~1 s windows whose push rows replace all other forces, has a
  walk attractor (docs/SCENES.md, "Dynamics").
* **Dataset protocol** (any ``generalized`` push rows): world axes for everyone, the push
  rows replace the other forces, the learned LSTM correction is on — exactly
  ``ldp evaluate``, so ``ldp scene-from-trial`` scenes reproduce its predictions.

The model steps at 60 Hz; outputs are sampled at the scene's fps (frame k at k / fps s;
between 60 Hz steps, root positions are interpolated linearly and rotations spherically).
Units: m, s, kg, N, rad; +z up.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .bvh import Motion
from .errors import LDPError, SceneError
from .kinematics import motion_positions
from .physics.frames import heading_from_pose, rotate_xy, state_in_frame
from .physics.mapping import pendulum_to_hip, skeleton_to_pendulum
from .physics.rollout import COMPONENTS, RolloutInput, rollout
from .runtime.body_stage import BodyConfig, BodyInput, BodyStage, moving
from .runtime.clearance import clear_upper_bodies, clearance_units
from .runtime.predictor import LDPTrialPredictor
from .scene import Limits, Push, Scene, check_push_limits
from .skeleton import FPS

REST_SPEED = 0.05  # m/s: below this hip speed a person is at rest
PRESETS_FILE = Path(__file__).resolve().parent / "assets" / "presets.json"
DEFAULT_MODELS = Path(__file__).resolve().parent.parent / "models"


#: The physics switches of artist scenes for a set without an artist stage (module docstring;
#: the alternatives tried, with their numbers, are in docs/SCENES.md, "Dynamics").
ARTIST_SWITCHES = {
    "learned_self_force": False,
    "learned_interaction": False,
    "symmetric_repulsion": True,
    "gate_torques": True,
    "contact": True,
}

#: Added to the physics an artist stage was trained with: the network sees the standing
#: lean along the fall whatever the push's side (``self_frame.lean_aligned``; unchanged for
#: a push from straight behind, the training data's; docs/SCENES.md, "Dynamics").
ARTIST_STAGE_VIEW = {"lean_aligned": True}


class Cancelled(LDPError):
    """The progress callback asked to stop; nothing was written."""


def default_model_dir() -> Path:
    """The repository's ``models/`` folder (the shipped model set)."""
    return DEFAULT_MODELS


def load_presets() -> dict:
    """The calibrated push presets (``scripts/studies/calibrate_presets.py``): label → impulse N·s.
    Read once and kept until the file changes (``scene.read_presets``); returns a copy."""
    from .scene import read_presets

    return copy.deepcopy(read_presets(PRESETS_FILE))


def preset_force(push: Push, fps: int, presets: dict | None = None) -> np.ndarray:
    """World force (3,) N of a preset push along its ``direction_deg``.

    ``presets`` with ``force_N`` (the model set's artist presets, learned with the artist
    self-force): a force **level**, held for the push's duration — a longer push carries
    a larger impulse, as in the recordings, where travel grows with the push's duration far
    more than with its label. Otherwise (a set without the artist stage) the calibrated
    impulse of ``presets.json`` (``impulse_Ns``) spread over the duration."""
    if not presets:
        from .scene import read_presets

        presets = read_presets(PRESETS_FILE)  # cached, not copied: only read here
    if "force_N" in presets:
        magnitude = float(presets["force_N"][push.preset])
    else:
        impulse = float(presets["impulse_Ns"][push.preset])
        magnitude = impulse / (push.duration_frames / fps)
    angle = math.radians(push.direction_deg)
    return np.array([magnitude * math.cos(angle), magnitude * math.sin(angle), 0.0])


def model_presets(manifest: dict) -> dict:
    """The push presets of a model set's manifest (``ldp.json``): the artist stage's force
    levels ``{"force_N": {label: N}}``, or for a set without it the impulses of
    ``presets.json``."""
    artist = manifest["ipm"].get("artist")
    if artist is not None:
        return {"force_N": dict(artist["presets_N"])}
    return load_presets()


@dataclasses.dataclass(frozen=True, eq=False)
class Prediction:
    """What ``ScenePredictor.predict`` returns.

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


def is_protocol(scene: Scene) -> bool:
    """Whether a scene is in the dataset protocol (it has ``generalized`` push rows)."""
    return any(p.generalized is not None for p in scene.pushes)


def build_inputs(scene: Scene, presets: dict | None = None):
    """Rollout input (B = 1) of a scene, with each person's heading and cart height.

    Returns (RolloutInput, heading (N,), cart_height (N,), protocol flag).
    """
    n = len(scene.people)
    steps = num_steps(scene)
    protocol = is_protocol(scene)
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


class ScenePredictor:
    """Loads a model set once and predicts scenes (see the module docstring).

    model_dir: a folder with ``ldp.json`` (None = the shipped ``models/``); foot_contact:
    the feet of the body stage (artist scenes: capture-point steps and settling; dataset
    protocol: the contact cleanup; on by default); threads: worker threads for the body
    stage (``runtime.body_stage``: restoration, feet, settling, resampling) of groups of
    people (1 = all in the calling thread). The output does not depend on ``threads``: each
    person's body depends on their own pendulum only, and the networks' rows on their own
    inputs.
    limits: what ``predict`` checks the pushes against with this model set's presets
    (``scene.check_push_limits``; None = ``scene.LIMITS``, ``Limits.unbounded()`` for the
    sweeps of ``scripts/studies/derive_limits.py``).
    ``last_timings`` holds the seconds spent per stage by the last prediction.
    """

    def __init__(
        self,
        model_dir=None,
        foot_contact: bool = True,
        threads: int = 1,
        limits: Limits | None = None,
    ):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise LDPError(f"threads must be an integer >= 1, got {threads!r}")
        self.limits = limits
        self.model_dir = Path(model_dir) if model_dir is not None else default_model_dir()
        self.core = LDPTrialPredictor(self.model_dir, foot_contact=foot_contact)
        self.foot_contact = bool(foot_contact)
        self.threads = threads
        self.body = BodyStage(self.core.restorer, BodyConfig(feet=self.foot_contact), threads)
        self.last_timings: dict[str, float] = {}
        manifest = json.dumps(self.core.manifest, sort_keys=True).encode()
        self.model_id = hashlib.sha256(manifest).hexdigest()[:16]

    @property
    def has_artist_stage(self) -> bool:
        """Whether the model set has the learned artist self-force (``train_artist``)."""
        return "artist" in self.core.forces

    def presets(self) -> dict:
        """The push presets of this model set: ``{"force_N": {label: N}}`` from the artist
        stage, else the calibrated impulses of ``presets.json``."""
        return model_presets(self.core.manifest)

    def regime(self, scenario: str, protocol: bool):
        """(learned forces, manifest physics) of a scene: the dataset scenario's networks
        in the dataset protocol, the artist self-force in artist scenes where the set has
        it (else the dataset scenario's networks with the learned parts switched off)."""
        if not protocol and self.has_artist_stage:
            return self.core.forces["artist"], self.core.physics("artist")
        return self.core.forces[scenario], self.core.physics(scenario)

    def physics(self, scenario: str, protocol: bool, friction: float | None):
        """Physics settings: the manifest's for the regime, plus the artist switches."""
        config = self.regime(scenario, protocol)[1]
        if protocol:
            return config
        if self.has_artist_stage:  # the physics it was trained with (train_artist)
            return dataclasses.replace(config, **ARTIST_STAGE_VIEW, friction_override=friction)
        return dataclasses.replace(config, **ARTIST_SWITCHES, friction_override=friction)

    def simulate(self, scene: Scene, on_step=None):
        """IPM rollout of a scene (no restoration) → (RolloutOutput local to each person's
        frame, heading (N,), cart height (N,), protocol flag)."""
        inp, heading, height, protocol = build_inputs(scene, self.presets())
        steps = inp.push.shape[2]
        scenario = "single" if len(scene.people) == 1 else "group"
        config = self.physics(scenario, protocol, scene.friction)
        forces = self.regime(scenario, protocol)[0]
        out = rollout(inp, steps, forces, config, record_components=True, on_step=on_step,
                      people=[repr(name) for name in scene.names])  # fmt: skip
        return out, heading, height, protocol

    def predict(self, scene: Scene, progress: Callable[[int, int], object] | None = None):
        """Predict every person of ``scene`` → ``Prediction``.

        progress(done, total) is called while working; returning False raises ``Cancelled``.
        """
        return self.predict_many([scene], progress)[0]

    def predict_many(
        self, scenes: Sequence[Scene], progress: Callable[[int, int], object] | None = None
    ) -> list[Prediction]:
        """Predict several scenes in one batch → one ``Prediction`` per scene, each the same
        as ``predict`` of that scene alone.

        Scenes that share networks and physics settings (scenario, protocol, friction) are
        simulated together, their people side by side in one rollout that never lets two
        scenes interact, so each network runs once per step for all of them; the bodies of
        all people are then restored together. progress as in ``predict``.
        """
        scenes = list(scenes)
        if not scenes:
            return []
        timings = dict.fromkeys(("build", "rollout", "body"), 0.0)
        clock = time.perf_counter()
        presets = self.presets()
        for scene in scenes:  # the push limits with this model set's presets (scene.py)
            check_push_limits(scene, presets, self.limits)
        batches: dict[tuple, list[int]] = {}
        for i, scene in enumerate(scenes):  # as build_inputs will see them (protocol, steps)
            protocol = is_protocol(scene)
            scenario = "single" if len(scene.people) == 1 else "group"
            key = (scenario, protocol, None if protocol else scene.friction)
            batches.setdefault(key, []).append(i)
        steps = [num_steps(scene) for scene in scenes]
        chunks = [world_chunks(len(scene.people)) for scene in scenes]
        clearing = [0 if is_protocol(scene) else clearance_units(len(scene.people))
                    for scene in scenes]  # fmt: skip
        total = sum(max(steps[i] for i in b) for b in batches.values()) + sum(chunks)
        total += max(steps) + sum(clearing) + 1
        done = 0

        def report(count: int) -> None:
            if progress is not None and progress(count, total) is False:
                raise Cancelled("prediction cancelled")

        report(0)  # before the inputs are built (a crowd's take a while)
        inputs = [build_inputs(scene, presets) for scene in scenes]
        timings["build"] += time.perf_counter() - clock
        outs: list = [None] * len(scenes)
        for (scenario, protocol, friction), members in batches.items():
            clock = time.perf_counter()
            inp, span = _join_inputs([inputs[i][0] for i in members])
            config = self.physics(scenario, protocol, friction)
            out = rollout(
                inp,
                inp.push.shape[2],
                self.regime(scenario, protocol)[0],
                config,
                record_components=True,
                on_step=lambda t, start=done: report(start + t + 1),
                people=[
                    _label(i, name, len(scenes)) for i in members for name in scenes[i].names
                ],  # fmt: skip
            )
            done += inp.push.shape[2]
            for i, (a, b) in zip(members, span, strict=True):  # world axes, as they go
                outs[i] = _scene_output(
                    out, a, b, steps[i], inputs[i][1], lambda k, start=done: report(start + k)
                )
                done += chunks[i]
            timings["rollout"] += time.perf_counter() - clock
        clock = time.perf_counter()
        body_end = done + max(steps)
        motions = self._bodies(scenes, inputs, outs, lambda frac: report(done + frac),
                               report_clear=lambda k: report(body_end + k))  # fmt: skip
        timings["body"] += time.perf_counter() - clock
        report(total)
        self.last_timings = timings
        predictions = []
        for scene, (_, heading, height, protocol), out, bodies in zip(
            scenes, inputs, outs, motions, strict=True
        ):
            _, _, rod, forces, q, qd = out
            sampled = dict(zip(scene.names, bodies, strict=True))
            predictions.append(
                Prediction(
                    scene, sampled, heading, q, qd, rod, height, forces, protocol, self.model_id
                )  # fmt: skip
            )
        return predictions

    def restore_people(
        self, scene, q_local, qd_local, rod, q_world, cart_height, protocol, progress=None
    ):
        """The bodies of ``scene``'s people from their pendulums, exactly as ``predict`` makes
        them (``runtime.body_stage``): q_local, qd_local (N, S+1, 4) in each person's own
        frame (unused: the stage works in world axes), rod (N, S+1) m, q_world (N, S+1, 4),
        cart_height (N,) m → one ``Motion`` per person. A scene that holds only some of the
        people restores those (a body depends on its own pendulum only; the Ray engine
        restores in batches), without the clearance between people (``clear_bodies`` on
        everybody's, afterwards). ``progress(fraction)``: optional, as the body stage
        goes."""
        built = (None, None, cart_height, protocol)
        out = (q_local, qd_local, rod, None, q_world, None)
        steps = max(np.shape(q_local)[1] - 1, 1)
        report = (lambda k: progress(k / steps)) if progress is not None else (lambda _: None)
        return self._bodies([scene], [built], [out], report, clear=False)[0]

    @staticmethod
    def clear_bodies(motions, q_world, rod, protocol, progress=None):
        """Everybody's ``Motion`` of one scene with the upper bodies of an artist scene
        leant apart (``runtime.clearance``); q_world (N, S+1, 4), rod (N, S+1);
        ``progress(done, total)`` as ``clear_upper_bodies`` reports it."""
        if protocol:
            return list(motions)
        return clear_upper_bodies(motions, moving(q_world, rod), progress)

    def _bodies(
        self, scenes, inputs, outs, report_fraction, clear=True, report_clear=None
    ) -> list[list[Motion]]:
        """The body stage of every person of every scene; ``report_fraction(k)`` with k in
        [0, frames − 1] as it goes (every restored frame of a group). ``clear``: then the
        upper bodies of artist scenes are leant apart (``runtime.clearance``; it needs
        everybody of a scene, so batches of people leave it to their caller), reported by
        ``report_clear(k)``, k in [0, Σ ``clearance_units`` of the artist scenes]."""
        people = [
            BodyInput(
                person.pose,
                out[4][k],
                out[2][k],
                built[2][k],
                built[3],
                scene.fps,
                scene.frames,
                (scene.seed, person.name) if scene.seed and not built[3] else None,
            )
            for scene, built, out in zip(scenes, inputs, outs, strict=True)
            for k, person in enumerate(scene.people)
        ]
        frames = max(out[0].shape[1] for out in outs)
        motions = self.body.run(people, lambda f: report_fraction(int((frames - 1) * f)))
        result, start, cleared = [], 0, 0
        for scene, built, out in zip(scenes, inputs, outs, strict=True):
            part = motions[start : start + len(scene.people)]
            start += len(scene.people)
            if not clear:
                result.append(part)
                continue
            progress = None
            if report_clear is not None:  # the clearance's units after the scenes before
                progress = lambda done, _, base=cleared: report_clear(base + done)  # noqa: E731
            result.append(self.clear_bodies(part, out[4], out[2], built[3], progress))
            cleared += 0 if built[3] else clearance_units(len(scene.people))
        return result


def _label(index: int, name: str, scenes: int) -> str:
    """A person's name in messages, with the scene's number where several are predicted
    together."""
    return f"{name!r} of scene {index + 1}" if scenes > 1 else repr(name)


def _join_inputs(parts: list[RolloutInput]) -> tuple[RolloutInput, list[tuple[int, int]]]:
    """Scenes (B = 1 each) side by side as one batch row, pushes padded to the longest;
    ``group`` keeps them apart. Returns the input and each scene's person range."""
    if len(parts) == 1:
        n = parts[0].q0.shape[1]
        return parts[0], [(0, n)]
    steps = max(p.push.shape[2] for p in parts)

    def pad(x):
        extra = steps - x.shape[2]
        return np.concatenate([x, np.zeros((*x.shape[:2], extra, *x.shape[3:]))], axis=2)

    fields = {}
    for name in ("q0", "qd0", "rod0", "mass", "present", "heading"):
        fields[name] = np.concatenate([getattr(p, name) for p in parts], axis=1)
    for name in ("push", "replace", "push_force", "push_distance"):
        fields[name] = np.concatenate([pad(getattr(p, name)) for p in parts], axis=1)
    sizes = [p.q0.shape[1] for p in parts]
    fields["group"] = np.repeat(np.arange(len(parts)), sizes)[None]
    ends = np.cumsum(sizes)
    return RolloutInput(**fields), [(int(e - s), int(e)) for s, e in zip(sizes, ends, strict=True)]


def world_states(q_local, qd_local, heading, on_chunk=None):
    """IPM states local to each person's frame → world axes: q_local, qd_local (N, T, 4),
    heading (N,) rad → q, qd (N, T, 4). The same bits as ``state_in_frame`` on the whole
    arrays (it works element by element, with exact transcendental functions: about 1 µs
    per value, so 1000 people × 10 s take seconds): a person whose state never changes is
    turned once and held, the others ``WORLD_CHUNK`` people at a time, ``on_chunk(k)``
    after the k-th of ``world_chunks(N)`` (progress; it may raise to stop)."""
    q_local, qd_local = np.asarray(q_local), np.asarray(qd_local)
    psi = np.asarray(heading, dtype=np.float64)[:, None]
    q, qd = np.empty(q_local.shape), np.empty(qd_local.shape)
    same = (q_local == q_local[:, :1]) & (qd_local == qd_local[:, :1])
    still = same.all(axis=(1, 2))
    if still.any():
        first = state_in_frame(q_local[still, :1], qd_local[still, :1], psi[still], 0 * psi[still])
        q[still], qd[still] = first
    movers = np.flatnonzero(~still)
    for k in range(world_chunks(len(q_local))):
        rows = movers[k * WORLD_CHUNK : (k + 1) * WORLD_CHUNK]
        if rows.size:
            part = q_local[rows]
            q[rows], qd[rows] = state_in_frame(
                part, qd_local[rows], psi[rows] + 0 * part[..., 0], 0 * psi[rows]
            )
        if on_chunk is not None:
            on_chunk(k + 1)
    return q, qd


#: People turned into world axes at once by ``world_states`` (one progress report each).
WORLD_CHUNK = 16


def world_chunks(people: int) -> int:
    """How many progress reports ``world_states`` gives for ``people`` people (≥ 1)."""
    return max(1, -(-people // WORLD_CHUNK))


def _scene_output(out, a: int, b: int, steps: int, heading: np.ndarray, on_chunk=None):
    """One scene's part of a joined rollout: (q, qd (N, S+1, 4) local to each person's
    frame, rod (N, S+1), forces, q, qd in world axes); ``on_chunk`` as in ``world_states``."""
    n = b - a
    q_local, qd_local = out.q[0, a:b, : steps + 1], out.qd[0, a:b, : steps + 1]
    q, qd = world_states(q_local, qd_local, heading, on_chunk)
    forces = {k: v[0, a:b, :steps] for k, v in (out.components or {}).items()}
    forces["net"] = out.force[0, a:b, :steps] if out.force is not None else np.zeros((n, 0, 4))
    for name in COMPONENTS:
        forces.setdefault(name, np.zeros((n, 0, 4)))
    return q_local, qd_local, out.rod[0, a:b, : steps + 1], forces, q, qd
