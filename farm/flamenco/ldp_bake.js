// Flamenco job type "ldp-bake": bake LDP scene files into .blend files, one task per scene.
//
// Install: copy this file into the `scripts/` folder next to the `flamenco-manager`
// executable and restart the Manager (the job type name comes from the file name).
// Submit with `ldp farm submit --manager URL --job-type ldp-bake SCENES... --out DIR`
// (see docs/FARM.md). Each task runs the LDP Push extension's command line (the workers need
// only Blender with the extension installed, no checkout):
//   {blender} {blenderArgs} -b --command ldp_bake
//       --scene <scene_dir>/<scene>.json --out <out_dir>/<scene>.blend [--blend IN] [--frame-start F]
// or, with runner "blender-script", {blender} ... -b --python-exit-code 1 -P
// <ldp_root>/scripts/bake_blend.py -- <the same arguments>, and with runner "python" that
// script through a Python that has the `bpy` module.
// A simulation is never split by frame range: every scene is one task with one bake command.
// Tasks are idempotent because the bake writes its output atomically (temporary file, then
// rename) and inference is deterministic, so a retry on another worker rewrites the same
// motion and a half-written .blend is never visible.

const JOB_TYPE = {
    label: "LDP Bake",
    description: "Predict pushed people with LDP and bake each scene file into its own .blend",
    settings: [
        { key: "scene_dir", type: "string", subtype: "dir_path", required: true,
          description: "Folder on shared storage that holds the scene JSON files" },
        { key: "scenes", type: "string", required: true,
          description: "JSON list of scene files relative to scene_dir, e.g. [\"shot_010.json\", \"crowd/a.json\"]" },
        { key: "out_dir", type: "string", subtype: "dir_path", required: true,
          description: "Folder on shared storage for the baked .blend files (one per scene, same relative path)" },
        { key: "ldp_root", type: "string", subtype: "dir_path", required: false,
          default: "{ldp_root}",
          description: "With runner blender-script or python: the ldp-push checkout as the workers see it (holds scripts/bake_blend.py)" },
        { key: "blend", type: "string", subtype: "file_path", required: false, default: "",
          description: "Optional .blend that every bake starts from; empty for a new file" },
        { key: "frame_start", type: "int32", required: false,
          description: "Blender frame of scene frame 0; leave it out to keep bake_blend.py's default" },
        { key: "runner", type: "string", required: true, default: "blender",
          choices: ["blender", "blender-script", "python"],
          description: "blender: {blender} -b --command ldp_bake (the installed extension); blender-script: {blender} runs ldp_root's scripts/bake_blend.py; python: python_exe with the bpy module runs it" },
        { key: "python_exe", type: "string", required: false, default: "{ldp_python}",
          description: "With runner python: the Python that has bpy and ldp_core installed" },
    ],
};

const RUNNERS = ["blender", "blender-script", "python"];
// The command the LDP Push extension registers (bpy.utils.register_cli_command).
const BAKE_COMMAND = "ldp_bake";

function compileJob(job) {
    const settings = job.settings;
    const scenes = parseSceneList(settings.scenes);
    const sceneDir = requireSetting(settings, "scene_dir");
    const outDir = requireSetting(settings, "out_dir");
    const blend = settings.blend || "";
    const runner = settings.runner || "blender";
    if (RUNNERS.indexOf(runner) < 0) {
        throw `ldp-bake: runner must be one of ${JSON.stringify(RUNNERS)}, got "${runner}"`;
    }
    // Only the script runners need a checkout; the extension's command needs none.
    const bakeScript = runner === "blender" ? "" :
        path.join(requireSetting(settings, "ldp_root"), "scripts", "bake_blend.py");

    const seenOutputs = {};
    for (const relative of scenes) {
        const scenePath = path.join(sceneDir, relative);
        const outPath = path.join(outDir, path.dirname(relative), path.stem(relative) + ".blend");
        if (seenOutputs[outPath]) {
            throw `ldp-bake: scenes "${seenOutputs[outPath]}" and "${relative}" would both bake to ${outPath}`;
        }
        if (blend && outPath === path.join(blend)) {
            throw `ldp-bake: scene "${relative}" would bake over its input blend ${blend}`;
        }
        seenOutputs[outPath] = relative;

        const bakeArgs = ["--scene", scenePath, "--out", outPath];
        if (blend) {
            bakeArgs.push("--blend", blend);
        }
        if (settings.frame_start !== undefined && settings.frame_start !== null) {
            bakeArgs.push("--frame-start", String(settings.frame_start));
        }

        const task = author.Task(taskName(relative), "blender");
        // make-directory is a no-op when the folder exists, so a retried task is unaffected.
        task.addCommand(author.Command("make-directory", { path: path.dirname(outPath) }));
        task.addCommand(bakeCommand(runner, settings.python_exe, bakeScript, bakeArgs));
        job.addTask(task);
    }
}

// The task name doubles as the scene's label in the Manager's web interface and in the
// submitter's report of failed tasks.
function taskName(relative) {
    return "bake-" + path.join(path.dirname(relative), path.stem(relative));
}

function bakeCommand(runner, pythonExe, bakeScript, bakeArgs) {
    if (runner === "python") {
        if (!pythonExe) {
            throw "ldp-bake: runner \"python\" needs the python_exe setting";
        }
        return author.Command("exec", { exe: pythonExe, args: [bakeScript].concat(bakeArgs) });
    }
    // -b is repeated here so that a {blenderArgs} without it still runs headless. --command
    // takes every argument after it and its return value is Blender's exit status.
    if (runner === "blender") {
        return author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: ["-b"],
            blendfile: "",
            args: ["--command", BAKE_COMMAND].concat(bakeArgs),
        });
    }
    // --python-exit-code turns a Python exception in the script into a failed task.
    return author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: ["-b", "--python-exit-code", "1"],
        blendfile: "",
        args: ["-P", bakeScript, "--"].concat(bakeArgs),
    });
}

function requireSetting(settings, key) {
    const value = settings[key];
    if (typeof value !== "string" || value.trim() === "") {
        throw `ldp-bake: setting "${key}" must be a non-empty path, got ${JSON.stringify(value)}`;
    }
    return value;
}

function parseSceneList(text) {
    let scenes;
    try {
        scenes = JSON.parse(text);
    } catch (error) {
        throw `ldp-bake: setting "scenes" must be a JSON list of file names, got ${JSON.stringify(text)}`;
    }
    if (!Array.isArray(scenes) || scenes.length === 0) {
        throw `ldp-bake: setting "scenes" must be a non-empty JSON list, got ${JSON.stringify(text)}`;
    }
    for (const relative of scenes) {
        const valid = typeof relative === "string" && relative.endsWith(".json") &&
            !/^([\\/]|[A-Za-z]:)/.test(relative) && relative.split(/[\\/]/).indexOf("..") < 0;
        if (!valid) {
            throw `ldp-bake: scene ${JSON.stringify(relative)} must be a relative path ending in .json inside scene_dir`;
        }
    }
    return scenes;
}
