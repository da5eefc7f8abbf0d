"""``ScenePredictor.predict`` on scenes and ``ldp predict``: frame rates, the dataset protocol,
outputs written atomically, cancellation, forces."""

import json
from pathlib import Path

import numpy as np
import pytest

from ldp_core.bvh import read_bvh
from ldp_core.cli import main
from ldp_core.kinematics import motion_positions
from ldp_core.predict import Cancelled, ScenePredictor
from ldp_core.predict_io import write_outputs
from ldp_core.scene import load_scene

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="module")
def predictor():
    return ScenePredictor()


def two_people(fps=60, frames=120, start=10, duration=12):
    return {"version": 1, "fps": fps, "frames": frames,
            "people": [{"name": "a", "mass_kg": 80, "pose": "default"},
                       {"name": "b", "mass_kg": 60, "pose": "default", "position_m": [0.45, 0.02],
                        "heading_deg": 10}],
            "pushes": [{"person": "a", "start_frame": start, "duration_frames": duration,
                        "force_N": [400, 30, 0], "height_m": 1.3}]}  # fmt: skip


def test_30_and_60_fps_give_the_same_motion_at_the_same_times(predictor):
    p60 = predictor.predict(load_scene(two_people(60, 179, 10, 12)))
    p30 = predictor.predict(load_scene(two_people(30, 90, 5, 6)))
    for name in ("a", "b"):
        a, b = p60.positions(name), p30.positions(name)
        assert a.shape == (179, 22, 3) and b.shape == (90, 22, 3)
        assert np.array_equal(a[::2], b)
    assert np.abs(p60.positions("a")[-1, 0] - p60.positions("a")[0, 0]).max() > 0.05


def test_24_fps_samples_between_60_hz_steps(predictor):
    p60 = predictor.predict(load_scene(two_people(60, 181, 10, 10)))
    p24 = predictor.predict(load_scene(two_people(24, 73, 4, 4)))
    a = p60.positions("a")[::5]  # 60 Hz frames 0, 5, ... are 24 fps frames 0, 2, ...
    b = p24.positions("a")[::2]
    assert np.abs(a - b).max() < 1e-9
    mid = 0.5 * (p60.positions("a")[2] + p60.positions("a")[3])  # 24 fps frame 1 = 2.5 steps
    assert np.abs(p24.positions("a")[1] - mid).max() < 2e-3
    assert p24.motions["a"].frame_time == pytest.approx(1 / 24)


@pytest.mark.data
def test_scene_from_trial_reproduces_ldp_evaluate(data_dir, tmp_path, capsys):
    for trial in ("single/X05/Tue_04_p_02_w_X-05", "group/wait_2/0"):
        scene = tmp_path / f"{trial.replace('/', '_')}.json"
        assert main(["scene-from-trial", "--data", str(data_dir), "--trial", trial,
                     "--out", str(scene)]) == 0  # fmt: skip
        out = tmp_path / f"pred_{scene.stem}"
        assert main(["predict", str(scene), "--out", str(out)]) == 0
        saved = tmp_path / "eval"
        scenario = trial.split("/")[0]
        assert main(["evaluate", "--data", str(data_dir), "--scenario", scenario, "--model",
                     str(MODELS), "--save-predictions", str(saved)]) == 0  # fmt: skip
        single = saved / f"{trial}.bvh"
        files = [single] if single.is_file() else sorted((saved / trial).glob("*.bvh"))
        assert files
        for i, f in enumerate(files):
            ours = motion_positions(read_bvh(out / f"p{i}.bvh"))
            theirs = motion_positions(read_bvh(f))
            assert ours.shape == theirs.shape
            assert np.array_equal(ours, theirs)
    capsys.readouterr()


def test_cancel_raises_and_writes_nothing(predictor, tmp_path):
    calls = []

    def progress(done, total):
        calls.append((done, total))
        return done < 30

    with pytest.raises(Cancelled):
        predictor.predict(load_scene(two_people()), progress=progress)
    assert calls[-1][0] == 30 and calls[0] == (0, calls[0][1])
    assert list(tmp_path.iterdir()) == []


def test_outputs_are_atomic_and_never_replace_without_overwrite(predictor, tmp_path, monkeypatch):
    pred = predictor.predict(load_scene(two_people(frames=30)))
    out = tmp_path / "shot"
    write_outputs(pred, out)
    assert sorted(p.name for p in out.iterdir()) == [".ldp-output.json", "a.bvh", "b.bvh",
                                                      "forces.npz", "summary.json"]  # fmt: skip
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(Exception, match="not empty"):
        write_outputs(pred, out)
    import ldp_core.predict_io as io

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(io.np, "savez_compressed", broken)
    with pytest.raises(OSError):
        write_outputs(pred, out, overwrite=True)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot"]
    with pytest.raises(OSError):
        write_outputs(pred, tmp_path / "new")
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot"]


def test_bvh_outputs_have_the_scene_rate_and_length(tmp_path, capsys):
    scene = tmp_path / "s.json"
    scene.write_text(json.dumps(two_people(fps=25, frames=50, start=3, duration=5)))
    out = tmp_path / "out"
    assert main(["predict", str(scene), "--out", str(out)]) == 0
    motion = read_bvh(out / "a.bvh")
    assert motion.num_frames == 50 and motion.frame_time == pytest.approx(1 / 25, rel=1e-6)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["people"]["a"]["pushes"] == 1 and summary["people"]["b"]["pushes"] == 0
    assert summary["people"]["a"]["travel_m"] > 0.02
    assert len(summary["scene_sha256"]) == 64
    data = np.load(out / "forces.npz")
    assert data["force_net"].shape == (2, 118, 4)  # ceil(49 · 60 / 25) steps
    assert "[predict] 100%" in capsys.readouterr().err


def test_forces_add_up_to_the_net_force_and_the_push_is_j_transpose_f(predictor):
    pred = predictor.predict(load_scene(two_people(frames=60)))
    f = pred.forces
    parts = f["pd"] + f["self_nn"] + f["friction"] + f["push"] + f["interaction"]
    assert np.abs(parts - f["net"]).max() < 1e-9
    push = f["push"][0]
    active = np.flatnonzero(np.abs(push[:, 0]) > 0)
    assert active.tolist() == list(range(10, 22))
    # own frame of 'a' is the world (heading 0): F_x = 400 N, F_y = 30 N, τ_θ ≈ s·F_x
    assert push[active, 0] == pytest.approx(400.0) and push[active, 1] == pytest.approx(30.0)
    s = 1.3 - pred.cart_height[0]
    assert push[active[0], 2] == pytest.approx(s * 400 * np.cos(pred.q[0, 10, 2]), rel=0.05)
    # the learned reaction (artist stage): nothing before the push, acting after it
    assert np.all(f["self_nn"][:, :10] == 0)
    assert np.abs(f["self_nn"][0, 10:]).max() > 1.0


def test_prediction_is_deterministic(predictor):
    a = predictor.predict(load_scene(two_people()))
    b = predictor.predict(load_scene(two_people()))
    for name in a.names:
        assert np.array_equal(a.positions(name), b.positions(name))
