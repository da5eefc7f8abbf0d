// A stand-in for the JavaScript environment in which Flamenco Manager runs job compiler
// scripts, written from Flamenco's documentation of that environment:
//   - globals `author` (Task(name, type), Command(name, parameters, totalStepCount)),
//     `path` (basename, dirname, join, stem; Go `path` semantics after turning every
//     backslash into a slash), `print`, `alert`, `frameChunker`, `frameCount`,
//     `formatTimestampLocal`, `shellSplit`;
//   - `JOB_TYPE` read after the script has run, `compileJob(job)` called with a job that has
//     `settings`, `name`, `priority`, `jobID`, `created`, `addTask(task)`;
//   - tasks have `addCommand`, `addDependency`; a thrown value fails the compilation.
//
// Usage: node flamenco_sandbox.js SCRIPT.js < request.json
//   request: {"name": ..., "priority": 50, "settings": {...}}  (omit "settings" to only
//   read JOB_TYPE)
// Prints one JSON object: {"job_type", "tasks", "frame_chunker_calls", "printed"} on
// success; {"error": "..."} and exit status 3 when compileJob throws.
"use strict";

const fs = require("fs");
const vm = require("vm");

// Go's path.Clean: lexical clean-up of a slash-separated path.
function goClean(p) {
    if (p === "") {
        return ".";
    }
    const rooted = p.startsWith("/");
    const out = [];
    for (const part of p.split("/")) {
        if (part === "" || part === ".") {
            continue;
        }
        if (part === "..") {
            if (out.length > 0 && out[out.length - 1] !== "..") {
                out.pop();
            } else if (!rooted) {
                out.push("..");
            }
            continue;
        }
        out.push(part);
    }
    const joined = (rooted ? "/" : "") + out.join("/");
    return joined === "" ? "." : joined;
}

const toSlash = (p) => String(p).replace(/\\/g, "/");

const pathModule = {
    join: (...elements) => {
        const nonEmpty = elements.map(String).filter((e) => e !== "");
        return nonEmpty.length === 0 ? "" : toSlash(goClean(nonEmpty.join("/")));
    },
    basename: (p) => {
        const s = toSlash(p).replace(/\/+$/, "");
        if (p === "") {
            return ".";
        }
        if (s === "") {
            return "/";
        }
        return s.slice(s.lastIndexOf("/") + 1);
    },
    dirname: (p) => {
        if (p === "") {
            return ".";
        }
        const s = toSlash(p);
        const cut = s.lastIndexOf("/");
        if (cut < 0) {
            return ".";
        }
        const dir = s.slice(0, cut + 1);
        return dir.length > 1 ? dir.slice(0, -1) : dir;
    },
    stem: (p) => {
        const base = pathModule.basename(p);
        const dot = base.lastIndexOf(".");
        return dot < 0 ? base : base.slice(0, dot);
    },
};

function makeTask(name, type) {
    name = String(name).trim();
    type = String(type).trim();
    if (name === "") {
        throw new Error("author.Task(name, type): name is required");
    }
    if (type === "") {
        throw new Error("author.Task(name, type): type is required");
    }
    const task = { name, type, priority: 50, commands: [], dependencies: [] };
    task.addCommand = (command) => task.commands.push(command);
    task.addDependency = (other) => task.dependencies.push(other.name);
    return task;
}

function main() {
    const scriptPath = process.argv[2];
    const request = JSON.parse(fs.readFileSync(0, "utf8") || "{}");
    const printed = [];
    let chunkerCalls = 0;
    const sandbox = {
        author: {
            Task: makeTask,
            Command: (name, parameters, totalStepCount) => ({
                name,
                parameters,
                total_step_count: totalStepCount || 0,
            }),
        },
        path: pathModule,
        print: (...args) => printed.push(args.map(String).join(" ")),
        alert: (...args) => printed.push(args.map(String).join(" ")),
        frameChunker: () => {
            chunkerCalls += 1;
            throw new Error("frameChunker is not part of this stand-in");
        },
        frameCount: () => {
            throw new Error("frameCount is not part of this stand-in");
        },
        formatTimestampLocal: (t) => String(t),
        shellSplit: (s) => String(s).split(/\s+/).filter((w) => w !== ""),
    };
    vm.createContext(sandbox);
    vm.runInContext(fs.readFileSync(scriptPath, "utf8"), sandbox, { filename: scriptPath });
    // Top-level `const` bindings are not properties of the context object.
    const jobType = vm.runInContext("typeof JOB_TYPE === 'undefined' ? null : JOB_TYPE", sandbox);
    const result = { job_type: jobType, tasks: [], frame_chunker_calls: 0, printed };
    if (request.settings !== undefined) {
        const job = {
            name: request.name || "job",
            priority: request.priority === undefined ? 50 : request.priority,
            jobID: "00000000-0000-0000-0000-000000000000",
            created: "2024-01-01T00:00:00Z",
            settings: request.settings,
            tasks: [],
        };
        job.addTask = (task) => job.tasks.push(task);
        const compile = vm.runInContext("compileJob", sandbox);
        try {
            compile(job);
        } catch (error) {
            process.stdout.write(JSON.stringify({ error: String(error && error.message ? error.message : error) }));
            process.exitCode = 3;
            return;
        }
        result.tasks = job.tasks.map(({ name, type, priority, commands, dependencies }) => ({
            name, type, priority, commands, dependencies,
        }));
    }
    result.frame_chunker_calls = chunkerCalls;
    process.stdout.write(JSON.stringify(result));
}

main();
