"""The Flamenco job type ``farm/flamenco/ldp_bake.js`` under Node, in a stand-in of
Flamenco's job compiler environment (``flamenco_sandbox.js``)."""

from __future__ import annotations

import json
import shlex

import pytest
from fake_manager import LDP_BAKE_SETTINGS

from ldp_core.farm.bake_tasks import BakeOptions, BakeTask, bake_argv

SETTING_TYPES = {"string", "int32", "float", "bool"}
SUBTYPES = {"file_path", "dir_path", "file_name", "hashed_file_path"}
VISIBILITY = {"visible", "hidden", "submission", "web"}


def settings_for(scenes: list[str], **extra) -> dict:
    """Job settings as ``ldp farm submit`` sends them (runner blender: no ``ldp_root``)."""
    settings = {
        "scene_dir": "/mnt/farm/scenes",
        "scenes": json.dumps(scenes),
        "out_dir": "/mnt/farm/out",
        "runner": "blender",
    }
    settings.update(extra)
    return settings


def command_line(command: dict) -> list[str]:
    """The argv a Flamenco Worker builds for ``blender-render`` (Flamenco's documented
    ``{exe} {exeArgs} {argsBefore} {blendfile} {args}``, empty blendfile left out)."""
    params = command["parameters"]
    argv = [params["exe"], *shlex.split(params["exeArgs"]), *params["argsBefore"]]
    if params["blendfile"]:
        argv.append(params["blendfile"])
    return argv + params["args"]


def test_job_type_declares_valid_settings(compile_job):
    job_type = compile_job(None)["job_type"]
    assert job_type["label"] and job_type["description"]
    keys = [setting["key"] for setting in job_type["settings"]]
    assert len(keys) == len(set(keys))
    for setting in job_type["settings"]:
        assert setting["type"] in SETTING_TYPES, setting
        assert setting.get("subtype", "file_path") in SUBTYPES, setting
        assert setting.get("visible", "visible") in VISIBILITY, setting
        assert "choices" not in setting or setting["type"] == "string", setting
        assert setting.get("description"), setting
    declared = [
        {k: s[k] for k in ("key", "type", "subtype", "required") if k in s}
        for s in job_type["settings"]
    ]
    stand_in = [{"required": False} | s for s in LDP_BAKE_SETTINGS]
    assert [{"required": False} | s for s in declared] == stand_in


@pytest.mark.parametrize("count", [1, 3, 40])
def test_one_task_per_scene_without_frame_chunks(compile_job, count):
    scenes = [f"shot_{i:03d}.json" for i in range(count)]
    result = compile_job(settings_for(scenes))
    assert result["frame_chunker_calls"] == 0
    assert [task["name"] for task in result["tasks"]] == [
        f"bake-shot_{i:03d}" for i in range(count)
    ]
    for i, task in enumerate(result["tasks"]):
        assert task["type"] == "blender" and task["dependencies"] == []
        assert [c["name"] for c in task["commands"]] == ["make-directory", "blender-render"]
        assert task["commands"][0]["parameters"] == {"path": "/mnt/farm/out"}
        bake = task["commands"][1]
        assert bake["total_step_count"] == 0
        assert bake["parameters"]["exe"] == "{blender}"
        assert bake["parameters"]["exeArgs"] == "{blenderArgs}"
        assert bake["parameters"]["argsBefore"] == ["-b"]
        assert bake["parameters"]["blendfile"] == ""
        # The installed extension's command line: nothing of a checkout on the worker.
        assert bake["parameters"]["args"] == [
            "--command",
            "ldp_bake",
            "--scene",
            f"/mnt/farm/scenes/shot_{i:03d}.json",
            "--out",
            f"/mnt/farm/out/shot_{i:03d}.blend",
        ]
        # The whole shot in one run: no frame range reaches Blender.
        assert not {"-f", "-s", "-e", "-a", "--render-frame"} & set(bake["parameters"]["args"])


def test_subfolders_blend_frame_start_and_variables(compile_job):
    settings = settings_for(
        ["crowd/night/a.json", "b.json"], blend="{shared}/set.blend", frame_start=101
    )
    tasks = compile_job(settings)["tasks"]
    assert [t["name"] for t in tasks] == ["bake-crowd/night/a", "bake-b"]
    first = tasks[0]["commands"]
    assert first[0]["parameters"]["path"] == "/mnt/farm/out/crowd/night"
    assert first[1]["parameters"]["args"] == [
        "--command",
        "ldp_bake",
        "--scene",
        "/mnt/farm/scenes/crowd/night/a.json",
        "--out",
        "/mnt/farm/out/crowd/night/a.blend",
        "--blend",
        "{shared}/set.blend",
        "--frame-start",
        "101",
    ]


def test_blender_script_runner_runs_the_checkouts_script(compile_job):
    settings = settings_for(["a.json"], runner="blender-script", ldp_root="{ldp_root}")
    (task,) = compile_job(settings)["tasks"]
    params = task["commands"][1]["parameters"]
    assert task["commands"][1]["name"] == "blender-render"
    assert params["argsBefore"] == ["-b", "--python-exit-code", "1"]
    assert params["args"] == [
        "-P",
        "{ldp_root}/scripts/bake_blend.py",
        "--",
        "--scene",
        "/mnt/farm/scenes/a.json",
        "--out",
        "/mnt/farm/out/a.blend",
    ]


def test_python_runner_uses_exec(compile_job):
    settings = settings_for(
        ["a.json"], runner="python", python_exe="{ldp_python}", ldp_root="/mnt/farm/ldp-push"
    )
    (task,) = compile_job(settings)["tasks"]
    assert task["commands"][1] == {
        "name": "exec",
        "parameters": {
            "exe": "{ldp_python}",
            "args": [
                "/mnt/farm/ldp-push/scripts/bake_blend.py",
                "--scene",
                "/mnt/farm/scenes/a.json",
                "--out",
                "/mnt/farm/out/a.blend",
            ],
        },
        "total_step_count": 0,
    }


@pytest.mark.parametrize("runner", ["blender", "blender-script"])
def test_same_command_as_the_farm_neutral_generator(compile_job, runner):
    """Twin check: the worker's argv from the job type equals ``bake_argv`` in Python."""
    root = "/mnt/farm/ldp-push" if runner == "blender-script" else ""
    extra = {"ldp_root": root} if root else {}
    settings = settings_for(
        ["x/shot.json"], blend="/mnt/farm/set.blend", frame_start=0, runner=runner, **extra
    )
    (task,) = compile_job(settings)["tasks"]
    options = BakeOptions(root, runner=runner, blend="/mnt/farm/set.blend", frame_start=0)
    bake = BakeTask(
        name="bake-x/shot",
        relative="x/shot.json",
        scene="/mnt/farm/scenes/x/shot.json",
        out="/mnt/farm/out/x/shot.blend",
    )
    worker_argv = command_line(task["commands"][1])
    assert worker_argv[:3] == ["{blender}", "{blenderArgs}", "-b"]
    # With {blender} = blender and {blenderArgs} = "" the worker runs exactly bake_argv.
    assert ["blender"] + worker_argv[2:] == bake_argv(bake, options)


@pytest.mark.parametrize(
    ("scenes", "extra", "expected"),
    [
        ("not json", {}, "must be a JSON list"),
        ("[]", {}, "non-empty JSON list"),
        (json.dumps(["/abs/a.json"]), {}, "relative path"),
        (json.dumps(["C:\\a.json"]), {}, "relative path"),
        (json.dumps(["../a.json"]), {}, "relative path"),
        (json.dumps(["a.txt"]), {}, "ending in .json"),
        (json.dumps([3]), {}, "relative path"),
        (json.dumps(["a.json", "a.json"]), {}, "would both bake to /mnt/farm/out/a.blend"),
        (json.dumps(["a.json"]), {"blend": "/mnt/farm/out/a.blend"}, "over its input blend"),
        (json.dumps(["a.json"]), {"out_dir": ""}, 'setting "out_dir"'),
        (json.dumps(["a.json"]), {"runner": "maya"}, "runner must be"),
        (json.dumps(["a.json"]), {"runner": "python", "python_exe": ""}, 'setting "ldp_root"'),
        (
            json.dumps(["a.json"]),
            {"runner": "python", "python_exe": "", "ldp_root": "/r"},
            "python_exe",
        ),
        (json.dumps(["a.json"]), {"runner": "blender-script"}, 'setting "ldp_root"'),
    ],
)
def test_bad_settings_fail_the_compilation(compile_job, scenes, extra, expected):
    settings = settings_for([], **extra)
    settings["scenes"] = scenes
    assert expected in compile_job(settings, expect_error=True)
