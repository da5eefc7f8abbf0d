"""Write a ``Prediction`` to a folder, atomically: BVHs, forces.npz, summary.json, pictures.

``write_outputs(prediction, out_dir, overwrite=False, plot=False)``: everything is written
into a temporary folder beside ``out_dir`` and renamed into place at the end, so a failed
run creates nothing and never touches an existing ``out_dir``; an existing non-empty
``out_dir`` is replaced only with ``overwrite``. Also ``scene_from_trial`` (a dataset trial
as a scene with ``generalized`` pushes).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .bvh import write_bvh
from .errors import LDPError
from .predict import Prediction


def _check_target(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise LDPError(f"--out {out_dir} exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise LDPError(f"--out {out_dir} exists and is not empty (use --overwrite to replace it)")


def forces_arrays(prediction: Prediction) -> dict:
    """The arrays of ``forces.npz`` (see ``docs/SCENES.md``)."""
    arrays = {
        "names": np.array(prediction.names),
        "heading_rad": prediction.heading,
        "q_world": prediction.q,
        "qd_world": prediction.qd,
        "rod_m": prediction.rod,
        "cart_height_m": prediction.cart_height,
        "dt_s": np.array(1.0 / 60.0),
    }
    for name, value in prediction.forces.items():
        arrays[f"force_{name}"] = value
    return arrays


def write_outputs(prediction: Prediction, out_dir, overwrite: bool = False, plot: bool = False):
    """Write ``<name>.bvh`` per person, ``forces.npz``, ``summary.json`` (and with ``plot``
    ``forces.png`` and ``preview.png``) into ``out_dir``, atomically. Returns the folder."""
    out_dir = Path(out_dir)
    _check_target(out_dir, overwrite)
    if plot:
        from .plots import require_matplotlib

        require_matplotlib()
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    try:
        for name in prediction.names:
            write_bvh(tmp / f"{name}.bvh", prediction.motions[name])
        np.savez_compressed(tmp / "forces.npz", **forces_arrays(prediction))
        (tmp / "summary.json").write_text(json.dumps(prediction.summary(), indent=1) + "\n")
        if plot:
            from .plots import plot_forces, plot_preview

            plot_forces(prediction, tmp / "forces.png")
            plot_preview(prediction, tmp / "preview.png")
        mode = 0o777 & ~_umask()
        os.chmod(tmp, mode)
        backup = None
        if out_dir.exists():
            backup = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
            out_dir.rename(backup)
        tmp.rename(out_dir)
        if backup is not None:
            shutil.rmtree(backup, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def scene_from_trial(trial, data_dir, scene_path) -> dict:
    """A dataset trial as a scene dict: every person's frame 0 from their BVH (paths relative
    to the scene file), the recorded masses, the trial's push rows as ``generalized`` rows
    on person 0 from frame 0, 60 fps and the recorded length."""
    scene_dir = Path(scene_path).resolve().parent
    people = []
    for i, f in enumerate(trial.files):
        bvh = (Path(data_dir) / f).resolve()
        try:
            ref = os.path.relpath(bvh, scene_dir)
        except ValueError:
            ref = str(bvh)
        people.append(
            {"name": f"p{i}", "mass_kg": float(trial.masses[i]), "pose": {"bvh": ref, "frame": 0}}
        )
    return {
        "version": 1,
        "description": f"FZJ Push trial {trial.name} (dataset protocol)",
        "fps": 60,
        "frames": int(trial.num_frames),
        "seed": 0,
        "friction": None,
        "people": people,
        "pushes": [
            {"person": "p0", "start_frame": 0, "generalized": np.asarray(trial.push).tolist()}
        ],
    }
