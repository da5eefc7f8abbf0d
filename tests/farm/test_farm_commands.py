"""``ldp farm commands``: one self-contained shell line per scene, run here by ``xargs -P``
with a stand-in Blender (conftest.py) whose "installed extension" (``--command ldp_bake``)
or checkout script (``-P bake_blend.py``) is the stand-in bake."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from ldp_core.cli import main
from ldp_core.errors import SceneError
from ldp_core.farm.bake_tasks import BakeOptions, bake_argv, plan_bake_tasks

pytestmark = pytest.mark.skipif(shutil.which("xargs") is None, reason="needs xargs and sh")


def command_lines(capsys, scenes, out, blender, *extra) -> list[str]:
    argv = ["farm", "commands", *scenes, "--out", str(out)]
    status = main([*argv, "--blender", str(blender), *extra])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return captured.out.splitlines()


def run_with_xargs(lines: list[str], parallel: int = 2) -> int:
    """The documented way: NUL-separated lines, one ``sh -c`` per line, P at a time."""
    done = subprocess.run(
        ["xargs", "-0", "-P", str(parallel), "-n", "1", "sh", "-c"],
        input="\0".join(lines),
        capture_output=True,
        text=True,
        timeout=120,
    )
    return done.returncode


def blender_calls(tmp_path: Path) -> list[list[str]]:
    log = tmp_path / "blender_calls.jsonl"
    return [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []


@pytest.mark.parametrize("runner", ["blender", "blender-script"])
def test_each_line_bakes_its_scene(write_scenes, ldp_root, fake_blender, tmp_path, capsys, runner):
    names = ["shot 1.json", "crowd/it's.json", "crowd/night/c.json"]
    scenes = write_scenes(names)
    out = tmp_path / "baked out"
    extra = ["--frame-start", "7"]
    if runner == "blender-script":
        extra += ["--runner", runner, "--ldp-root", str(ldp_root)]
    lines = command_lines(capsys, scenes, out, fake_blender, *extra)
    assert len(lines) == 3
    assert run_with_xargs(lines) == 0
    for name, scene in zip(names, scenes, strict=True):
        baked = json.loads((out / name).with_suffix(".blend").read_text())
        assert baked == {"scene": scene, "blend": None, "frame_start": 7}
    plan = plan_bake_tasks(scenes, out)
    root = str(ldp_root) if runner == "blender-script" else ""
    options = BakeOptions(root, runner=runner, blender=str(fake_blender), frame_start=7)
    expected = sorted(bake_argv(task, options)[1:] for task in plan.tasks)
    assert sorted(blender_calls(tmp_path)) == expected
    if runner == "blender":  # the extension's command: no checkout, no script
        assert all(call[:3] == ["-b", "--command", "ldp_bake"] for call in expected)
        assert str(ldp_root) not in "".join(lines) and "bake_blend" not in "".join(lines)


def test_the_default_line_is_the_extension_command(write_scenes, tmp_path, capsys):
    (scene,) = write_scenes(["a.json"])
    blend = tmp_path / "set.blend"
    blend.write_bytes(b"BLENDER")
    argv = ["farm", "commands", scene, "--out", str(tmp_path / "o"), "--blend", str(blend)]
    assert main(argv) == 0
    (line,) = capsys.readouterr().out.splitlines()
    mkdir, bake = line.split(" && ")
    assert shlex.split(bake) == [
        "blender", "-b", "--command", "ldp_bake", "--scene", scene,
        "--out", str(tmp_path / "o" / "a.blend"), "--blend", str(blend),
    ]  # fmt: skip


def test_a_failing_bake_fails_the_batch(write_scenes, fake_blender, tmp_path, capsys):
    scenes = write_scenes(["good.json", "broken.json"])
    out = tmp_path / "out"
    lines = command_lines(capsys, scenes, out, fake_blender)
    assert run_with_xargs(lines) != 0  # xargs reports 123 when any command failed
    assert (out / "good.blend").is_file()
    assert not list(out.glob("broken*"))  # no partial output of the failed bake


def test_skip_existing_reruns_only_stale_scenes(write_scenes, fake_blender, tmp_path, capsys):
    scenes = write_scenes(["a.json", "b.json"])
    out = tmp_path / "out"
    lines = command_lines(capsys, scenes, out, fake_blender, "--skip-existing")
    assert run_with_xargs(lines) == 0
    assert len(blender_calls(tmp_path)) == 2
    assert run_with_xargs(lines) == 0
    assert len(blender_calls(tmp_path)) == 2  # both outputs are newer than their scenes
    newer = (out / "b.blend").stat().st_mtime + 10
    os.utime(scenes[1], (newer, newer))
    assert run_with_xargs(lines) == 0
    calls = blender_calls(tmp_path)
    assert len(calls) == 3 and calls[-1][calls[-1].index("--scene") + 1] == scenes[1]


def test_python_runner_line(write_scenes, ldp_root, tmp_path, capsys, monkeypatch):
    scenes = write_scenes(["a.json"])
    monkeypatch.chdir(ldp_root.parent)  # a relative --ldp-root becomes absolute in the line
    argv = ["farm", "commands", *scenes, "--out", str(tmp_path / "o"), "--ldp-root", ldp_root.name]
    assert main([*argv, "--runner", "python", "--python", "/opt/bpy/bin/python"]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    mkdir, bake = line.split(" && ")
    assert shlex.split(mkdir) == ["mkdir", "-p", str(tmp_path / "o")]
    assert shlex.split(bake) == [
        "/opt/bpy/bin/python",
        str(ldp_root / "scripts" / "bake_blend.py"),
        "--scene",
        scenes[0],
        "--out",
        str(tmp_path / "o" / "a.blend"),
    ]


def test_plan_errors(write_scenes, tmp_path):
    (scene,) = write_scenes(["a.json"])
    with pytest.raises(SceneError, match="no scene files"):
        plan_bake_tasks([], tmp_path / "out")
    with pytest.raises(SceneError, match="scene file not found: 'nope.json'"):
        plan_bake_tasks(["nope.json"], tmp_path / "out")
    with pytest.raises(SceneError, match="must end in .json"):
        plan_bake_tasks([str(tmp_path)], tmp_path / "out")
    with pytest.raises(SceneError, match="would both bake to"):
        plan_bake_tasks([scene, scene], tmp_path / "out")
    with pytest.raises(SceneError, match="over its input blend"):
        plan_bake_tasks([scene], tmp_path / "out", blend=str(tmp_path / "out" / "a.blend"))


def test_cli_refuses_bad_input_before_anything_runs(write_scenes, ldp_root, tmp_path, capsys):
    (scene,) = write_scenes(["a.json"])
    bad = tmp_path / "scenes" / "bad.json"
    bad.write_text(json.dumps({"version": 1, "fps": 60, "frames": 30, "people": []}))
    out = tmp_path / "out"
    argv = ["farm", "commands", scene, str(bad), "--out", str(out)]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"ldp: error: scene file {bad}: ")
    assert not out.exists()
    script = ["farm", "commands", scene, "--out", str(out), "--runner", "blender-script"]
    assert main([*script, "--ldp-root", str(tmp_path)]) == 2
    assert "bake script not found" in capsys.readouterr().err
    good = ["farm", "commands", scene, "--out", str(out)]
    assert main([*good, "--blend", str(tmp_path / "missing.blend")]) == 2
    assert "--blend file not found: " in capsys.readouterr().err
    assert main([*script, "--ldp-root", "{ldp_root}"]) == 2
    assert "only work with ldp farm submit" in capsys.readouterr().err
    assert main([*good, "--ldp-root", str(ldp_root)]) == 2
    assert "--ldp-root is only for --runner blender-script or python" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("verb", ["submit", "commands"])
def test_help_says_what_an_absent_option_does(verb, capsys):
    """Options without a value of their own say what happens without them (issue 16:
    ``--help`` texts with their defaults)."""
    with pytest.raises(SystemExit):
        main(["farm", verb, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "scene frame 0 (default: 1" in text
    assert "submitting" not in text if verb == "commands" else "before submitting" in text
    if verb == "submit":
        assert "seconds (default: follow until the job ends)" in text
