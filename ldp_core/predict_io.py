"""Write a ``Prediction`` to a folder, safely: BVHs, forces.npz, summary.json, pictures.

``write_outputs(prediction, out_dir, overwrite=False, plot=False, progress=None)``;
``progress(stage, done, total)`` is called after every file written (stage ``"write"``: the
BVHs, forces.npz, summary.json) and after every stage of each picture (stage
``"forces.png"`` / ``"preview.png"``, ``ldp_core.plots``), so a long write is never silent.
Nothing of the user's is ever lost:

* ``out_dir`` is validated before any work (``reserve_output``): it must name a folder of
  its own (not ``.``, ``..``, a root, the working folder or one above it), and an existing
  non-empty folder is replaced only with ``overwrite`` *and* only if it is an earlier ldp
  output: it carries the marker file ``.ldp-output.json`` that every output folder gets,
  and holds nothing but the files that marker lists.
* Everything is written into a temporary folder beside ``out_dir``
  (``.<name>.tmp-<pid>-<random>``) and moved into place at the end: the old folder is
  renamed to ``.<name>.old-<pid>``, the new one to ``out_dir``, then the old one is removed;
  if the second rename fails the first is undone. Signals are held back during the two
  renames. A failed or interrupted run removes its temporary folder and any parent folders
  it created.
* One writer per ``out_dir`` at a time: a lock beside it (``.<name>.ldp-lock``, removed at
  the end); a second run on the same ``out_dir`` is refused with one line naming the first.
  The lock holder also cleans the leftovers of dead runs (a killed process cannot clean up):
  their temporary folders are removed, and a stranded ``.<name>.old-<pid>`` is renamed back
  to ``out_dir`` when ``out_dir`` is missing, else removed.
* ``check_prediction`` refuses a prediction whose motion is not finite or not bounded,
  naming the person, before anything is written (``write_outputs`` checks each person
  before their BVH, in the temporary folder, so the check reports progress too).

Also ``scene_from_trial`` (a dataset trial as a scene with ``generalized`` pushes).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import signal
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .bvh import write_bvh
from .errors import LDPError
from .predict import Prediction

MARKER = ".ldp-output.json"
#: The output guard: no joint more than this under the floor (m), no hip faster (m/s).
FLOOR_TOLERANCE_M = 0.01
MAX_HIP_SPEED_M_S = 10.0

try:  # POSIX: an advisory lock that dies with its process
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None


def _pid_alive(pid: int) -> bool:
    """True unless the process ``pid`` of this machine is known to be gone."""
    if pid == os.getpid():
        return True
    if os.name == "nt":  # pragma: no cover - os.kill(pid, 0) is not a probe on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _read_marker(folder: Path) -> list[str] | None:
    """The files an ldp output folder lists in its marker, or None if it is not one."""
    try:
        data = json.loads((folder / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict):  # a marker of someone else's (a list, a number …)
        return None
    files = data.get("files")
    if data.get("tool") != "ldp predict" or not isinstance(files, list):
        return None
    if not all(isinstance(f, str) and f and "/" not in f and "\\" not in f for f in files):
        return None
    return [f for f in files if f not in (".", "..")]


def check_out_path(out_dir: Path) -> Path:
    """``out_dir`` as an absolute path, if it can be an output folder of its own."""
    text = os.fspath(out_dir)
    last = text.replace("\\", "/").rstrip("/").rsplit("/", 1)[-1]
    if not text or last in ("", ".", ".."):
        raise LDPError(
            f"--out {text!r}: give a folder of its own, e.g. --out out/shot "
            "(not '.', '..' or a root)"
        )
    absolute = Path(os.path.abspath(out_dir))
    cwd = Path(os.getcwd())
    if absolute == cwd or absolute in cwd.parents:
        raise LDPError(f"--out {text}: is the working folder or one above it; give a new folder")
    if absolute.is_symlink():
        raise LDPError(f"--out {text}: is a symbolic link; give the folder itself")
    return absolute


def _check_target(out_dir: Path, overwrite: bool) -> None:
    """Refuse an ``out_dir`` that cannot be written or replaced (module docstring)."""
    check_out_path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise LDPError(f"--out {out_dir} exists and is not a folder")
    if not out_dir.is_dir():
        return
    entries = sorted(p.name for p in out_dir.iterdir())
    if not entries:
        return
    if not overwrite:
        raise LDPError(f"--out {out_dir} exists and is not empty (use --overwrite to replace it)")
    own = _read_marker(out_dir)
    if own is None:
        raise LDPError(
            f"--out {out_dir}: not an ldp output folder (no {MARKER} written by ldp predict); "
            "--overwrite replaces only those, so nothing was changed"
        )
    foreign = [name for name in entries if name not in own and name != MARKER]
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise LDPError(
            f"--out {out_dir}: holds files ldp did not write ({shown}); move them away or "
            "choose another --out (nothing was changed)"
        )


class OutputReservation:
    """The right to write one ``out_dir`` (see ``reserve_output``)."""

    def __init__(self, out_dir: Path, overwrite: bool):
        self.out_dir = out_dir
        self.overwrite = overwrite
        self.created: list[Path] = []  # parent folders this run made, deepest last
        self._lock_path = out_dir.with_name(f".{out_dir.name}.ldp-lock")
        self._lock_fd: int | None = None

    def acquire(self) -> None:
        """Create missing parents, take the lock, clean dead runs' leftovers, validate."""
        missing = []
        for folder in [self.out_dir.parent, *self.out_dir.parent.parents]:
            if folder.exists():
                break
            missing.append(folder)
        for folder in reversed(missing):
            try:
                folder.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise LDPError(f"--out {self.out_dir}: cannot create {folder}: {exc}") from None
            self.created.append(folder)
        if not self.out_dir.parent.is_dir():
            raise LDPError(f"--out {self.out_dir}: {self.out_dir.parent} is not a folder")
        self._lock()
        self._clean_leftovers()
        _check_target(self.out_dir, self.overwrite)

    def _lock(self) -> None:
        path = self._lock_path
        for _ in range(10):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | (0 if fcntl else os.O_EXCL), 0o644)
            except FileExistsError:  # pragma: no cover - Windows: a lock file of its own
                raise LDPError(self._busy(path.read_text(errors="replace"))) from None
            except OSError as exc:
                raise LDPError(f"--out {self.out_dir}: cannot lock {path}: {exc}") from None
            if fcntl is None:  # pragma: no cover
                os.write(fd, str(os.getpid()).encode())
                self._lock_fd = fd
                return
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 32, 0).decode(errors="replace")
                os.close(fd)
                raise LDPError(self._busy(holder)) from None
            try:  # the lock file may have been removed by its last holder meanwhile
                same = os.path.samestat(os.fstat(fd), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, str(os.getpid()).encode(), 0)
                self._lock_fd = fd
                return
            os.close(fd)
        raise LDPError(f"--out {self.out_dir}: cannot lock {path}: it keeps changing")

    def _busy(self, holder: str) -> str:
        who = f"process {holder.strip()}" if holder.strip().isdigit() else "another process"
        return (
            f"--out {self.out_dir}: {who} is writing it right now (ldp predict); "
            "wait for it to finish or choose another --out"
        )

    def _clean_leftovers(self) -> None:
        """Remove dead runs' temporary folders; restore or remove their stranded backups."""
        name = re.escape(self.out_dir.name)
        tmp = re.compile(rf"\.{name}\.tmp-(\d+)-[0-9a-f]+")
        old = re.compile(rf"\.{name}\.old-(\d+)")
        for entry in sorted(self.out_dir.parent.iterdir()):
            match = tmp.fullmatch(entry.name) or old.fullmatch(entry.name)
            if not match or not entry.is_dir() or entry.is_symlink():
                continue
            if _pid_alive(int(match.group(1))):
                continue
            if match.re is old and not self.out_dir.exists() and _read_marker(entry) is not None:
                entry.rename(self.out_dir)  # a run died between its two renames
            elif match.re is tmp or _read_marker(entry) is not None:
                shutil.rmtree(entry, ignore_errors=True)

    def release(self, failed: bool) -> None:
        """Drop the lock; after a failure also remove the parent folders this run made."""
        if self._lock_fd is not None:
            with contextlib.suppress(OSError):
                self._lock_path.unlink()
            os.close(self._lock_fd)
            self._lock_fd = None
        if failed:
            for folder in reversed(self.created):
                with contextlib.suppress(OSError):
                    folder.rmdir()  # only if still empty
            self.created = []


@contextlib.contextmanager
def reserve_output(out_dir, overwrite: bool = False):
    """Validate ``out_dir`` and hold it for one writer while the body runs (module
    docstring). Raises ``LDPError`` (one line) when it cannot be written or replaced."""
    reservation = OutputReservation(check_out_path(Path(out_dir)), overwrite)
    failed = True
    try:
        reservation.acquire()
        yield reservation
        failed = False
    finally:
        reservation.release(failed)


def check_prediction(prediction: Prediction) -> None:
    """Refuse a prediction whose motion is not finite or not bounded (no joint more than
    ``FLOOR_TOLERANCE_M`` under the floor, hip speed ≤ ``MAX_HIP_SPEED_M_S``), naming the
    first such person. The scene limits (``scene.LIMITS``) are meant to make this never
    happen; it is the last line of defence before anything is written (``write_outputs``
    checks each person just before their BVH, into its temporary folder)."""
    for name in prediction.names:
        check_person(prediction, name)


def check_person(prediction: Prediction, name: str) -> None:
    """``check_prediction`` of one person (their forward kinematics: about 1 ms per 100
    frames). Raises ``LDPError`` naming them."""
    fps = prediction.scene.fps
    pos = prediction.positions(name)
    problem = None
    if not np.all(np.isfinite(pos)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(pos), axis=(1, 2)))[0])
        problem = f"its motion is not finite from frame {frame}"
    else:
        low = pos[..., 2].min(axis=1)
        speed = np.linalg.norm(np.diff(pos[:, 0], axis=0), axis=-1) * fps
        if low.min() < -FLOOR_TOLERANCE_M:
            frame = int(np.argmin(low))
            problem = f"a joint is {-low[frame]:.3f} m under the floor at frame {frame}"
        elif speed.size and speed.max() > MAX_HIP_SPEED_M_S:
            frame = int(np.argmax(speed)) + 1
            problem = (
                f"the hip moves at {speed.max():.3g} m/s at frame {frame} "
                f"(a person reaches at most {MAX_HIP_SPEED_M_S:g} m/s)"
            )
    if problem:
        raise LDPError(
            f"prediction of {name!r}: {problem}; the scene asks more than the physics "
            'can honour (softer pushes, more space; docs/SCENES.md "Limits"); '
            "nothing was written"
        )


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


def write_outputs(
    prediction: Prediction,
    out_dir,
    overwrite: bool = False,
    plot: bool = False,
    reservation: OutputReservation | None = None,
    progress: Callable[[str, int, int], object] | None = None,
):
    """Write ``<name>.bvh`` per person, ``forces.npz``, ``summary.json`` (and with ``plot``
    ``forces.png`` and ``preview.png``) and the marker into ``out_dir`` (module docstring).
    ``reservation``: from ``reserve_output`` when the caller holds ``out_dir`` already.
    ``progress(stage, done, total)``: optional, after every file and picture stage (module
    docstring). Returns the folder."""
    if reservation is None:
        with reserve_output(out_dir, overwrite) as held:
            return write_outputs(prediction, out_dir, overwrite, plot, held, progress)
    out_dir = reservation.out_dir
    if plot:
        from .plots import require_matplotlib

        require_matplotlib()
    tmp = out_dir.with_name(f".{out_dir.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}")
    tmp.mkdir(mode=0o700)

    def report(stage: str):
        return None if progress is None else lambda done, total: progress(stage, done, total)

    written = report("write") or (lambda done, total: None)
    try:
        files = [f"{name}.bvh" for name in prediction.names]
        count = len(files) + 2
        for k, name in enumerate(prediction.names, 1):
            check_person(prediction, name)  # a refusal removes tmp: nothing is written
            write_bvh(tmp / f"{name}.bvh", prediction.motions[name])
            written(k, count)
        np.savez_compressed(tmp / "forces.npz", **forces_arrays(prediction))
        written(count - 1, count)
        (tmp / "summary.json").write_text(json.dumps(prediction.summary(), indent=1) + "\n")
        written(count, count)
        files += ["forces.npz", "summary.json"]
        if plot:
            from .plots import plot_forces, plot_preview

            plot_forces(prediction, tmp / "forces.png", progress=report("forces.png"))
            plot_preview(prediction, tmp / "preview.png", progress=report("preview.png"))
            files += ["forces.png", "preview.png"]
        marker = {"tool": "ldp predict", "files": files, "model": prediction.model_id}
        (tmp / MARKER).write_text(json.dumps(marker, indent=1) + "\n", encoding="utf-8")
        os.chmod(tmp, 0o777 & ~_umask())
        _check_target(out_dir, reservation.overwrite)  # again: files may have appeared
        with _signals_held():
            _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def _swap_into_place(tmp: Path, out_dir: Path) -> None:
    """old → ``.<name>.old-<pid>``, new → ``out_dir``; undo the first if the second fails."""
    backup = None
    if out_dir.exists():
        backup = out_dir.with_name(f".{out_dir.name}.old-{os.getpid()}")
        out_dir.rename(backup)
    try:
        tmp.rename(out_dir)
    except BaseException:
        if backup is not None:
            backup.rename(out_dir)
        raise
    if backup is not None:
        shutil.rmtree(backup, ignore_errors=True)


@contextlib.contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM back while the body runs (main thread, POSIX); they are
    delivered when it ends."""
    held = {signal.SIGINT, signal.SIGTERM}
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not (
        threading.main_thread()
    ):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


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
