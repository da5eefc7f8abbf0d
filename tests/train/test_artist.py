"""The artist stage: the balance-frame self-force in torch and onnxruntime, its training
and its place in a model set."""

import json
from dataclasses import replace

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from ldp_core.errors import ModelError  # noqa: E402
from ldp_core.physics.rollout import RolloutInput, rollout  # noqa: E402
from ldp_core.runtime.ipm_forces import OnnxLearnedForces  # noqa: E402
from ldp_core.runtime.model_set import read_model_set  # noqa: E402
from ldp_core.training.export_ipm import export_artist  # noqa: E402
from ldp_core.training.ipm_model import ArtistNets, TorchArtistForces  # noqa: E402
from ldp_core.training.train_artist import ARTIST_PHYSICS  # noqa: E402

pytestmark = [pytest.mark.torch]


PUSH_PHYSICS = replace(ARTIST_PHYSICS, push_input=True)


def random_artist(seed=0, hidden=16, features=9):
    torch.manual_seed(seed)
    nets = ArtistNets(hidden, features=features)
    for p in nets.self_force.parameters():
        torch.nn.init.normal_(p, std=0.2)
    return nets


def artist_input(lib, steps=90, push=True, n=1):
    q0 = np.zeros((1, n, 4))
    q0[..., 0] = -0.6 * np.arange(n)
    q0[..., 2] = 0.05
    force = np.zeros((1, n, steps, 3))
    if push:
        force[:, 0, :10] = [200.0, 80.0, 0.0]
    arrays = dict(q0=q0, qd0=0 * q0, rod0=np.full((1, n), 0.95), mass=np.full((1, n), 75.0),
                  push=np.zeros((1, n, steps, 4)), replace=np.zeros((1, n, steps)),
                  present=np.ones((1, n)), push_force=force,
                  push_distance=np.full((1, n, steps), 0.4))  # fmt: skip
    if lib == "torch":
        arrays = {k: torch.tensor(v, dtype=torch.float64) for k, v in arrays.items()}
    return RolloutInput(**arrays)


def test_unpushed_person_stays_exactly_still_with_any_network():
    nets = random_artist().double()
    with torch.no_grad():
        out = rollout(artist_input("torch", push=False), 90, TorchArtistForces(nets),
                      ARTIST_PHYSICS)  # fmt: skip
    q0 = torch.tensor(artist_input("numpy", push=False).q0)
    assert float((out.q - q0[:, :, None]).abs().max()) < 1e-12
    assert float((out.rod - 0.95).abs().max()) < 1e-12


def test_gradients_reach_the_network_and_are_finite():
    nets = random_artist().double()
    out = rollout(artist_input("torch"), 90, TorchArtistForces(nets), ARTIST_PHYSICS)
    out.q[..., -1, :2].sum().backward()
    grads = [p.grad for p in nets.self_force.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 1e-6


def test_gradients_are_finite_with_people_at_rest_in_contact_range():
    """A line of three, only the back one pushed: the others stand exactly at rest until
    touched (the wake weight and the contact must not give NaN gradients there)."""
    nets = random_artist(2).double()
    inp = artist_input("torch", steps=60, n=3)
    inp = inp._replace(q0=inp.q0 * torch.tensor([0.5, 1, 1, 1], dtype=torch.float64))
    out = rollout(inp, 60, TorchArtistForces(nets), ARTIST_PHYSICS)
    out.q[..., -1, :2].sum().backward()
    grads = [p.grad for p in nets.self_force.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


def test_onnx_rollout_matches_torch(tmp_path):
    nets = random_artist(1)
    export_artist(nets, tmp_path, {"data_hash": "test"})
    sidecar = json.loads((tmp_path / "ipm_artist_self_force.json").read_text())
    assert set(sidecar["meta"]["presets_N"]) == {"weak", "medium", "strong"}
    mu = float(nets.mu().detach())
    forces = OnnxLearnedForces.load(tmp_path, "ipm_artist", mu, ("self_force",))
    ours = rollout(artist_input("numpy"), 90, forces, ARTIST_PHYSICS)
    with torch.no_grad():
        ref = rollout(artist_input("torch"), 90, TorchArtistForces(nets.double()), ARTIST_PHYSICS)
    gap = np.abs(ours.q[..., :2] - ref.q[..., :2].numpy()).max()
    assert gap < 1e-3
    assert np.abs(ours.q[0, 0, -1, :2]).max() > 0.01  # the push moved the person


def test_the_push_input_keeps_rest_exact_and_runs_in_onnx(tmp_path):
    """With the push's size as a 10th input: an unpushed person still stays exactly still,
    the exported graph takes 10 features and its rollout matches torch's, and the input
    changes the reaction (the same push, another answer than the 9-feature network's)."""
    nets = random_artist(1, features=10)
    with torch.no_grad():
        still = rollout(artist_input("torch", push=False), 90,
                        TorchArtistForces(nets.double()), PUSH_PHYSICS)  # fmt: skip
    q0 = torch.tensor(artist_input("numpy", push=False).q0)
    assert float((still.q - q0[:, :, None]).abs().max()) < 1e-12
    export_artist(nets.float(), tmp_path, {"data_hash": "test"})
    sidecar = json.loads((tmp_path / "ipm_artist_self_force.json").read_text())
    assert sidecar["inputs"][0]["shape"] == ["batch", 10]
    forces = OnnxLearnedForces.load(tmp_path, "ipm_artist", float(nets.mu().detach()),
                                    ("self_force",))  # fmt: skip
    ours = rollout(artist_input("numpy"), 90, forces, PUSH_PHYSICS)
    with torch.no_grad():
        ref = rollout(artist_input("torch"), 90, TorchArtistForces(nets.double()), PUSH_PHYSICS)
        blind = nets.double()
        blind.self_force.cell.weight_ih.data[:, 9] = 0.0  # the push's size ignored
        other = rollout(artist_input("torch"), 90, TorchArtistForces(blind), PUSH_PHYSICS)
    assert np.abs(ours.q[..., :2] - ref.q[..., :2].numpy()).max() < 1e-3
    assert float((ref.q[..., :2] - other.q[..., :2]).abs().max()) > 1e-5  # exactly 0 if unused


def test_gradients_are_finite_with_the_push_input():
    nets = random_artist(3, features=10).double()
    out = rollout(artist_input("torch", n=2), 60, TorchArtistForces(nets), PUSH_PHYSICS)
    out.q[..., -1, :2].sum().backward()
    grads = [p.grad for p in nets.self_force.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)


def test_model_set_with_artist_stage_is_checked(tmp_path, data_dir):
    """A set extended by the artist stage loads; edited presets are refused."""
    import shutil

    from ldp_core.predict import ScenePredictor
    from ldp_core.training.train_artist import ArtistTrainConfig, add_to_model_set

    shutil.copytree("models", tmp_path / "m", ignore=shutil.ignore_patterns("fraction_25"))
    add_to_model_set(data_dir, tmp_path / "m", ArtistTrainConfig.smoke(), log=lambda m: None,
                     limit_trials=2)  # fmt: skip
    predictor = ScenePredictor(tmp_path / "m")
    assert predictor.has_artist_stage and set(predictor.presets()["force_N"]) == {
        "weak", "medium", "strong"}  # fmt: skip
    manifest_path = tmp_path / "m" / "ldp.json"
    manifest = json.loads(manifest_path.read_text())
    manifest["ipm"]["artist"]["presets_N"]["strong"] = 9999.0
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(ModelError, match="changed after it was written"):
        read_model_set(tmp_path / "m")


def test_the_no_cliff_penalty_counts_jumps_and_drops_only():
    """``cliff_penalty``: travels that grow by at most 1.8× (+3 cm) per ×1.5 push cost
    nothing; a jump costs its excess, a drop its size."""
    from ldp_core.training.train_artist import cliff_penalty

    smooth = torch.tensor([[0.02, 0.04, 0.07, 0.12, 0.2]])
    loss, worst = cliff_penalty(smooth, 1.8)
    assert float(loss) == 0.0 and worst <= 1.8
    cliff = torch.tensor([[0.1, 0.15, 0.6]])
    loss, worst = cliff_penalty(cliff, 1.8)
    assert float(loss) == pytest.approx(0.6 - 1.8 * 0.15 - 0.03)
    assert worst == pytest.approx((0.6 - 0.03) / 0.15)
    drop = torch.tensor([[0.3, 0.25]])
    assert float(cliff_penalty(drop, 1.8)[0]) == pytest.approx(0.05)


def test_the_sway_and_cap_bounds_cost_only_their_excess():
    """``bound_penalty``: a nudge within the sway bound and pushes within the cap cost
    nothing; beyond them each costs its excess; None turns a bound off."""
    from ldp_core.training.train_artist import bound_penalty

    within = torch.tensor([[0.01, 0.3, 1.5], [0.02, 0.5, 1.9]])
    assert float(bound_penalty(within, 0.02, 2.0)) == 0.0
    beyond = torch.tensor([[0.05, 0.4, 2.5], [0.01, 2.2, 3.0]])
    expected = (0.03 + 0.0) / 2 + (0.5 + (0.2 + 1.0)) / 2
    assert float(bound_penalty(beyond, 0.02, 2.0)) == pytest.approx(expected)
    assert float(bound_penalty(beyond, None, None)) == 0.0
    assert float(bound_penalty(beyond, 0.02, None)) == pytest.approx(0.015)


def test_the_sweep_term_reaches_the_network(data_dir):
    """``sweep_loss`` on the first poses of two fit trials: finite, differentiable in the
    network's weights."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import ArtistTrainConfig, SweepBatch, sweep_loss

    trials = load_trials(data_dir, "single", "train")[:2]
    cfg = replace(ArtistTrainConfig(), sweep_steps=40)
    nets = random_artist(hidden=8)
    sweep = SweepBatch(trials, cfg.sweep_impulses, cfg.sweep_steps)
    loss, worst = sweep_loss(nets, sweep, cfg)
    loss.backward()
    grads = [p.grad for p in nets.self_force.parameters() if p.grad is not None]
    assert np.isfinite(float(loss.detach())) and np.isfinite(worst) and grads
    assert all(torch.isfinite(g).all() for g in grads)


def test_the_presets_own_pushes_are_capped_with_their_gradient(data_dir):
    """``sweep_cap_presets``: each sweep person is also pushed at the three learned preset
    levels; their travels beyond ``sweep_cap_m`` add to the loss and reach ``log_preset``
    (the fixed impulses alone never do); under a cap nobody reaches, nothing is added."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import (
        ArtistTrainConfig,
        SweepBatch,
        _with_preset_rows,
        sweep_loss,
    )

    trials = load_trials(data_dir, "single", "train")[:2]
    nets = random_artist(hidden=8)
    with torch.no_grad():
        nets.log_preset.fill_(float(np.log(2000.0)))  # far beyond any cap
    base = replace(ArtistTrainConfig(), sweep_steps=40, sweep_impulses=(3.0, 4.5))
    sweep = SweepBatch(trials, base.sweep_impulses, base.sweep_steps)
    q0, _, mass, _, force = _with_preset_rows(nets, sweep)
    assert q0.shape[0] == 2 * (2 + 3) and force.shape[0] == 10
    torch.testing.assert_close(q0[4:7], q0[:1].repeat(3, 1, 1))  # person 0 at every preset
    torch.testing.assert_close(mass[7:], mass[2:3].repeat(3, 1))  # person 1
    tight = replace(base, sweep_cap_m=0.001, sweep_cap_presets=True)
    loss, _ = sweep_loss(nets, sweep, tight)
    loss.backward()
    assert nets.log_preset.grad is not None and float(nets.log_preset.grad.abs().sum()) > 0
    plain, _ = sweep_loss(nets, sweep, replace(tight, sweep_cap_presets=False))
    assert float(loss.detach()) > float(plain.detach())
    loose = replace(tight, sweep_cap_m=1e6)
    same, _ = sweep_loss(nets, sweep, loose)
    ref, _ = sweep_loss(nets, sweep, replace(loose, sweep_cap_presets=False))
    assert float(same.detach()) == pytest.approx(float(ref.detach()))


def test_the_line_prior_builds_lines_and_reaches_the_network(data_dir):
    """``LineBatch``: fit poses standing along +x at each spacing, the back one pushed with
    each preset; ``line_loss`` is finite and differentiable, and it is zero exactly when
    nobody in front travels farther than the pushed person."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import ArtistTrainConfig, LineBatch, line_loss

    trials = load_trials(data_dir, "single", "train")[:3]
    cfg = replace(ArtistTrainConfig(), line_people=3, line_spacings=(0.4,), line_steps=40)
    lines = LineBatch(trials, 3, (0.4,), 12, 40)
    assert lines.q0.shape == (3, 3, 4) and lines.label.tolist() == [0, 1, 2]
    np.testing.assert_allclose(lines.q0[0, :, 0].numpy(), [0.0, 0.4, 0.8], atol=1e-6)
    assert float(lines.active[:, 0, :12].min()) == 1.0 and float(lines.active[:, 1:].max()) == 0
    nets = random_artist(hidden=8)
    loss, worst = line_loss(nets, lines, cfg)
    assert np.isfinite(float(loss.detach())) and np.isfinite(worst)
    assert (float(loss.detach()) == 0.0) == (worst <= 1.0)
    if float(loss.detach()) > 0:
        loss.backward()
        grads = [p.grad for p in nets.self_force.parameters() if p.grad is not None]
        assert grads and all(torch.isfinite(g).all() for g in grads)
    with pytest.raises(ValueError, match="needs 5 fit trials"):
        LineBatch(trials, 5, (0.4,), 12, 40)


def test_the_friction_start_and_the_travel_checkpoint_score(data_dir):
    """``friction_init`` sets the learned μ the stage starts from; the checkpoint score adds
    ``checkpoint_travel_weight`` × the mean end-travel error of the pushed people."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import (
        ArtistBatch,
        ArtistTrainConfig,
        artist_validation,
    )

    assert float(ArtistNets(8, friction_init=30.0).mu().detach()) == pytest.approx(30.0)
    trials = load_trials(data_dir, "single", "train")[:2]
    batch = ArtistBatch(trials, 60)
    nets = random_artist(hidden=8)
    plain = artist_validation(nets, batch, ArtistTrainConfig())
    weighted = artist_validation(nets, batch, replace(ArtistTrainConfig(),
                                                      checkpoint_travel_weight=2.0))  # fmt: skip
    assert plain["travel_error"] > 0
    assert plain["score"] == pytest.approx(plain["hip_ade"] + plain["end_speed"])
    assert weighted["score"] == pytest.approx(plain["score"] + 2.0 * plain["travel_error"])


def test_the_line_ladder_pushes_the_lines_harder_and_penalises_cliffs(data_dir):
    """``line_ladder``: after the preset rows, one row per (spacing, factor) pushed at the
    weak level × the factor (the level detached); the ladder's cliff term adds to the line
    loss only with its weight, and the worst ratio reads the preset rows alone."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import ArtistTrainConfig, LineBatch, line_loss

    trials = load_trials(data_dir, "single", "train")[:3]
    cfg = replace(ArtistTrainConfig(), line_people=3, line_spacings=(0.4, 0.6), line_steps=40,
                  line_ladder=(1.0, 2.0, 4.0))  # fmt: skip
    lines = LineBatch(trials, 3, (0.4, 0.6), 12, 40, cfg.line_ladder)
    assert lines.q0.shape == (12, 3, 4) and lines.preset_rows == 6
    assert lines.label[6:].tolist() == [0] * 6  # the weak preset
    np.testing.assert_allclose(lines.scale.numpy(), [1] * 6 + [1, 2, 4, 1, 2, 4])
    np.testing.assert_allclose(lines.q0[9, :, 0].numpy(), [0.0, 0.6, 1.2], atol=1e-6)
    plain_lines = LineBatch(trials, 3, (0.4, 0.6), 12, 40)
    nets = random_artist(hidden=8)
    off, worst_off = line_loss(nets, lines, cfg)
    plain, worst_plain = line_loss(nets, plain_lines, cfg)
    assert float(off.detach()) == pytest.approx(float(plain.detach()), abs=1e-6)
    assert worst_off == pytest.approx(worst_plain)
    on, _ = line_loss(nets, lines, replace(cfg, line_ladder_weight=1.0, sweep_growth=0.5))
    assert float(on.detach()) > float(off.detach())  # growth 0.5: a harder push is a cliff
    nets.zero_grad()
    (on - off).backward()  # the ladder's part alone: it moves the network, no preset
    assert float(nets.log_preset.grad.abs().max()) == pytest.approx(0.0, abs=1e-6)
    grads = [p.grad for p in nets.self_force.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)


def test_the_lurch_error_enters_the_loss_and_the_checkpoint_score(data_dir):
    """The travel 0.25 s after the onset against the recorded: ``lurch_error`` is that mean
    absolute difference; ``lurch_weight`` adds it to the loss, ``checkpoint_lurch_weight``
    to the score."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import (
        LURCH_STEPS,
        ArtistBatch,
        ArtistTrainConfig,
        artist_loss,
        artist_validation,
        lurch_error,
    )

    hip = torch.zeros((2, 1, LURCH_STEPS + 1, 3))
    hip_t = hip.clone()
    hip[0, 0, LURCH_STEPS, 0] = 0.1
    hip_t[1, 0, LURCH_STEPS, 1] = 0.3
    assert float(lurch_error(hip, hip_t)) == pytest.approx((0.1 + 0.3) / 2)
    trials = load_trials(data_dir, "single", "train")[:2]
    batch = ArtistBatch(trials, 20)
    nets = random_artist(hidden=8)
    cfg = ArtistTrainConfig()
    plain = artist_validation(nets, batch, cfg)
    weighted = artist_validation(nets, batch, replace(cfg, checkpoint_lurch_weight=2.0))
    assert plain["lurch_error"] > 0
    assert weighted["score"] == pytest.approx(plain["score"] + 2.0 * plain["lurch_error"])
    base, _ = artist_loss(nets, batch, 10_000, cfg)
    more, _ = artist_loss(nets, batch, 10_000, replace(cfg, lurch_weight=1.0))
    assert float(more.detach()) == pytest.approx(float(base.detach()) + plain["lurch_error"],
                                                 rel=1e-4)  # fmt: skip


def test_the_line_twin_costs_only_a_jump_beyond_the_smooth_growth(data_dir):
    """``line_twin``: the preset rows rolled again with the push (1 + twin)× as hard; the
    term is 0 unless a travel changes by more than 3·ln(1 + twin)·travel + 5 mm (a flip
    from standing to walking), and the ratio still reads the preset rows only."""
    import math
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import (
        ArtistTrainConfig,
        LineBatch,
        line_loss,
        twin_penalty,
    )

    base = torch.tensor([[0.50, 0.10, 0.00]])
    smooth = base * 1.01**3  # travel growing like the push³: free
    assert float(twin_penalty(base, smooth, 0.01)) == 0.0
    flip = torch.tensor([[0.50, 0.10, 0.40]])  # the front person starts walking
    slack = 3 * math.log1p(0.01) * 0.40 + 0.005
    assert float(twin_penalty(base, flip, 0.01)) == pytest.approx(0.40 - slack, rel=1e-5)
    trials = load_trials(data_dir, "single", "train")[:3]
    cfg = replace(ArtistTrainConfig(), line_people=3, line_spacings=(0.4,), line_steps=60,
                  line_ladder=(1.0, 1.5))  # fmt: skip
    lines = LineBatch(trials, 3, (0.4,), 12, 60, cfg.line_ladder)
    nets = random_artist(hidden=8)
    off, worst = line_loss(nets, lines, cfg)
    on, worst_on = line_loss(nets, lines, replace(cfg, line_twin=0.01, line_twin_weight=1.0))
    assert worst_on == pytest.approx(worst)
    assert float(on.detach()) >= float(off.detach()) and np.isfinite(float(on.detach()))


def test_the_line_shift_costs_only_a_path_change_beyond_its_gain(data_dir):
    """``line_shift``: the preset rows rolled again with person 1 moved aside; the term is
    0 while every hip path moves by ≤ gain × the shift (person 1's own shift taken out),
    and it adds to the twin's rows without disturbing them."""
    from dataclasses import replace

    from ldp_core.data import load_trials
    from ldp_core.training.train_artist import (
        ArtistTrainConfig,
        LineBatch,
        line_loss,
        shift_penalty,
    )

    hip = torch.zeros((1, 3, 4, 3))
    moved = hip.clone()
    moved[:, 1, :, 1] = 0.002  # person 1 carried by their own 2 mm shift: free
    moved[:, 2, 2, 0] = 0.015  # the front person 1.5 cm ahead at one frame
    assert float(shift_penalty(hip, moved, 0.002, 10.0)) == 0.0
    moved[:, 2, 3, 0] = 0.300  # ... and a step flipped at the end: 30 cm
    assert float(shift_penalty(hip, moved, 0.002, 10.0)) == pytest.approx(0.28, rel=1e-4)
    moved[:, 0, 3, 1] = 0.05  # the pushed person 5 cm aside at the end
    assert float(shift_penalty(hip, moved, 0.002, 10.0)) == pytest.approx(0.31, rel=1e-4)

    trials = load_trials(data_dir, "single", "train")[:3]
    cfg = replace(ArtistTrainConfig(), line_people=3, line_spacings=(0.4,), line_steps=60)
    lines = LineBatch(trials, 3, (0.4,), 12, 60)
    nets = random_artist(hidden=8)
    twin = replace(cfg, line_twin=0.01, line_twin_weight=1.0)
    off, worst = line_loss(nets, lines, twin)
    on, worst_on = line_loss(nets, lines, replace(twin, line_shift=0.002, line_shift_weight=1.0))
    assert worst_on == pytest.approx(worst)
    assert float(on.detach()) >= float(off.detach()) and np.isfinite(float(on.detach()))
    zero_gain = replace(twin, line_shift=0.002, line_shift_weight=1.0, line_shift_gain=0.0)
    strict, _ = line_loss(nets, lines, zero_gain)  # every path change costs: > 0
    assert float(strict.detach()) > float(off.detach())
    strict.backward()
    grads = [p.grad for p in nets.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
