"""The Ray engine on a real local cluster (127.0.0.1, 2 CPUs): the same prediction and the
same files as the local engine, with people crossing tile borders and a push travelling
across one; a dying actor or a model an actor cannot load is one clear error and leaves no
output folder; ``ldp predict --engine ray`` starts and stops its own loopback cluster."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from ray_support import crowd, is_loopback, listening_sockets, tile_history

import ldp_core.predict_cli as predict_cli
from ldp_core.cli import main
from ldp_core.distributed.engine import ACTOR_PREFIX, predict_ray
from ldp_core.distributed.tiles import plan_tiles
from ldp_core.errors import LDPError
from ldp_core.predict import ScenePredictor, default_model_dir
from ldp_core.scene import load_scene

REPO = Path(__file__).resolve().parents[2]
SMALL = REPO / "examples" / "diamond13.json"


@pytest.fixture(scope="module")
def scene():
    return load_scene(crowd(frames=120))


@pytest.fixture(scope="module")
def local(scene):
    return ScenePredictor().predict(scene)


def assert_same_prediction(a, b) -> None:
    """Bit for bit but the sign of zero interaction forces (see ``test_tiled_rollout``)."""
    assert a.names == b.names and a.protocol == b.protocol and a.model_id == b.model_id
    for key in ("q", "qd", "rod", "heading", "cart_height"):
        assert getattr(a, key).tobytes() == getattr(b, key).tobytes(), key
    assert list(a.forces) == list(b.forces)
    for key, value in a.forces.items():
        np.testing.assert_array_equal(value, b.forces[key])
    assert a.forces["net"].tobytes() == b.forces["net"].tobytes()
    for name in a.names:
        ma, mb = a.motions[name], b.motions[name]
        assert ma.rotations.tobytes() == mb.rotations.tobytes()
        assert ma.root_positions.tobytes() == mb.root_positions.tobytes()
        assert ma.offsets.tobytes() == mb.offsets.tobytes() and ma.frame_time == mb.frame_time
    assert a.summary() == b.summary()


@pytest.mark.parametrize("tiles", [2, 4])
def test_ray_engine_equals_the_local_engine(ray_cluster, scene, local, tiles):
    ray, before = ray_cluster
    seen = {}

    def probe(done, total):
        seen.setdefault("reports", []).append((done, total))
        if done == 10:  # the actors are up: every socket the cluster opened is loopback
            seen["new"] = listening_sockets() - before
            seen["actors"] = [n for n in ray.util.list_named_actors() if n.startswith(ACTOR_PREFIX)]

    info = []
    got = predict_ray(scene, tiles=tiles, progress=probe, run_info=info)
    assert_same_prediction(local, got)
    done = [d for d, _ in seen["reports"]]  # steps, then the restore batches as they go
    assert done == sorted(done) and done[-1] == seen["reports"][-1][1]
    assert len(seen["actors"]) == tiles
    assert seen["new"] and all(is_loopback(*s) for s in seen["new"]), seen["new"]
    run = info[0]
    assert run.tiles == tiles and len(run.stats) == tiles
    assert all(max(s["ghosts"]) > 0 and max(s["sent_bytes"]) > 0 for s in run.stats)
    # the scene does what the test is about: people change tiles, the push crosses a border
    tiling = plan_tiles(local.q[:, 0, :2], tiles)
    history = tile_history(local.q, np.zeros(len(local.names)), tiling)
    assert (history != history[:, :1]).any(axis=1).sum() >= 1
    pushed = {scene.names.index(p.person) for p in scene.pushes}
    pushed_tiles = {history[p, 0] for p in pushed}
    travel = np.linalg.norm(local.q[:, -1, :2] - local.q[:, 0, :2], axis=1)
    assert (
        max(travel[i] for i in range(len(scene.names)) if history[i, 0] not in pushed_tiles) > 0.05
    )
    deadline = time.monotonic() + 20.0  # ray.kill is asynchronous
    while ray.util.list_named_actors() and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not ray.util.list_named_actors(), "actors left behind"


def _outputs_equal(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:
        if name.endswith((".bvh", ".json")):
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    with np.load(a / "forces.npz") as fa, np.load(b / "forces.npz") as fb:
        assert sorted(fa.files) == sorted(fb.files)
        for key in fa.files:
            np.testing.assert_array_equal(fa[key], fb[key])


def test_cli_ray_writes_the_files_of_the_local_engine(ray_cluster, tmp_path, capsys):
    assert main(["predict", str(SMALL), "--out", str(tmp_path / "local")]) == 0
    argv = ["predict", str(SMALL), "--out", str(tmp_path / "ray"), "--engine", "ray"]
    assert main([*argv, "--tiles", "2"]) == 0
    _outputs_equal(tmp_path / "local", tmp_path / "ray")
    assert "wrote" in capsys.readouterr().err


def test_a_dying_actor_is_one_error_and_no_output(ray_cluster, tmp_path, capsys, monkeypatch):
    ray, _ = ray_cluster

    class KillOne(predict_cli._Progress):
        def __call__(self, done, total):
            if done == 15:
                names = sorted(n for n in ray.util.list_named_actors() if n.endswith("tile-1"))
                ray.kill(ray.get_actor(names[0]))
            return True

    monkeypatch.setattr(predict_cli, "_Progress", KillOne)
    out = tmp_path / "out"
    argv = ["predict", str(SMALL), "--out", str(out), "--engine", "ray", "--tiles", "2"]
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("[")]
    assert err == ["ldp: error: ray engine: tile 1 failed: ActorDiedError: The actor died "
                   "unexpectedly before finishing this task."]  # fmt: skip
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_model_an_actor_cannot_load_is_one_error(ray_cluster, tmp_path, capsys):
    models = tmp_path / "models"
    shutil.copytree(default_model_dir(), models, ignore=shutil.ignore_patterns("fraction_25"))
    broken = models / "restore_lower_decoder.onnx"
    data = bytearray(broken.read_bytes())
    data[len(data) // 2] ^= 0xFF
    broken.write_bytes(bytes(data))
    out = tmp_path / "out"
    argv = ["predict", str(SMALL), "--out", str(out), "--engine", "ray", "--model", str(models)]
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("[")]
    # the driver checks the set (it reads its push presets) before any actor starts
    assert len(err) == 1 and err[0].startswith("ldp: error: ")
    assert "restore_lower_decoder.onnx does not belong to this model set" in err[0]
    assert not out.exists()
    with pytest.raises(LDPError, match="--tiles 9: 3 tiles along"):
        predict_ray(load_scene(SMALL), tiles=9)


def test_ldp_predict_starts_and_stops_its_own_loopback_cluster(tmp_path):
    """A fresh process: its own cluster on 127.0.0.1, nothing in the home folder, no
    session files left behind."""
    pytest.importorskip("ray", reason="ray is not installed (pip install -e '.[ray]')")
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["HOME"] = str(home)
    temp_before = {p.name for p in Path(tempfile.gettempdir()).glob("ldp_ray_*")}
    ldp = Path(sys.executable).parent / "ldp"
    out = tmp_path / "ray"
    done = subprocess.run(
        [str(ldp), "predict", str(SMALL), "--out", str(out), "--engine", "ray", "--tiles", "2",
         "--ray-cpus", "2"], capture_output=True, text=True, env=env, timeout=180,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["people"]
    assert not (home / ".ray").exists()
    assert {p.name for p in Path(tempfile.gettempdir()).glob("ldp_ray_*")} <= temp_before
    assert main(["predict", str(SMALL), "--out", str(tmp_path / "local")]) == 0
    _outputs_equal(tmp_path / "local", out)
