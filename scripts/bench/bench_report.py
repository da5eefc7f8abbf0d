"""Tables, docs/PERFORMANCE.md and the plot from a ``scripts/bench/bench.py`` report (a dict).

``render_markdown(report, old_page)`` rewrites every section of the page except
"## Blender bake", which ``scripts/bench/bench_bake.py``'s owner keeps (it is carried over from
``old_page`` unchanged).
"""

from __future__ import annotations

import re
import statistics

from ldp_core.provenance import machine_line

KEPT_SECTION = "## Blender bake"
PAPER_MS_13 = 190.0
GIB = 1024.0

COLUMNS = (
    ("whole", "whole"),
    ("physics", "physics"),
    ("rod_length", "rod MLP"),
    ("lower_sampler", "lower samp."),
    ("lower_decoder", "lower dec."),
    ("upper_sampler", "upper samp."),
    ("upper_decoder", "upper dec."),
    ("restoration", "restoration"),
    ("foot_contact", "foot contact"),
    ("other", "other"),
    ("read", "read scene"),
    ("write", "write"),
)


def _fmt(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "—"
    if value >= 100:
        return f"{value:.0f}"
    return f"{value:.{digits}f}"


def split_rows(report: dict) -> list[list[str]]:
    """One row per N: people, ms/frame [min–max], the split, peak MiB, repeats."""
    rows = []
    for result in report["results"]:
        s = report["summary"][str(result["people"])]
        whole = f"{_fmt(s['whole'])} [{_fmt(s['min'])}–{_fmt(s['max'])}]"
        parts = [_fmt(s[key]) for key, _ in COLUMNS[1:]]
        rows.append([str(result["people"]), whole, *parts, f"{result['peak_mib']:.0f}",
                     str(result["repeats"])])  # fmt: skip
    return rows


def table(report: dict) -> str:
    """The per-N table as fixed-width text (ms per frame, medians)."""
    head = ["people", "ms/frame [min–max]", *[label for _, label in COLUMNS[1:]], "peak MiB", "n"]
    rows = [head, *split_rows(report)]
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines) + "\n" + "\n".join(_target_lines(report))


def _md_table(head: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    return out + ["| " + " | ".join(r) + " |" for r in rows]


#: the whole ``ldp predict`` process of N people × 300 frames (issue 14's speed targets)
PROCESS_TARGETS_S = {13: 3.0, 100: 8.0, 1000: 60.0}


def _processes(report: dict) -> list[dict]:
    """The timed ``ldp predict`` processes: a list (older reports: one dict)."""
    proc = report["process"]
    return [proc] if isinstance(proc, dict) else list(proc)


def targets(report: dict) -> list[tuple[str, str, str, bool | None]]:
    """(what, target, measured, met) for the issue's targets that this run measured."""
    summary, out = report["summary"], []
    if "13" in summary:
        ms = summary["13"]["whole"]
        out.append(("13 people, whole prediction per frame", "≤ 2 ms",
                    f"{ms:.2f} ms ({PAPER_MS_13 / ms:.0f}× the paper's 190 ms GPU figure)",
                    ms <= 2.0))  # fmt: skip
    for proc in _processes(report):
        bound = PROCESS_TARGETS_S.get(proc["people"])
        if bound is not None and report["frames"] == 300:
            sec = statistics.median(proc["seconds"])
            out.append((f"`ldp predict` of {proc['people']} people × 300 frames, whole process",
                        f"≤ {bound:g} s", f"{sec:.2f} s", sec <= bound))  # fmt: skip
    if "1000" in summary:
        ms = summary["1000"]["whole"]
        out.append(("1000 people, per frame", "≤ 150 ms", f"{ms:.0f} ms", ms <= 150.0))
    if "100" in summary and "1000" in summary:
        ratio = summary["1000"]["whole"] / summary["100"]["whole"]
        out.append(("growth from 100 to 1000 people", "≤ 12× (linear)", f"{ratio:.1f}×",
                    ratio <= 12.0))  # fmt: skip
    big = [r for r in report["results"] if r["people"] == 10000]
    if big:
        r = big[0]
        total = statistics.median(x["whole"] for x in r["runs"])
        gib = r["peak_mib"] / GIB
        out.append(("10,000 people × 300 frames", "runs, peak memory ≤ 8 GiB, time reported",
                    f"runs: {total:.0f} s ({1e3 * total / r['frames']:.0f} ms/frame), "
                    f"peak {gib:.2f} GiB", gib <= 8.0))  # fmt: skip
    two = [r for r in report["results"] if "threads2" in r]
    if two:
        r = two[0]
        one = statistics.median(x["whole"] for x in r["runs"])
        both = statistics.median(r["threads2"]["whole"])
        same = r["threads2"]["identical"]
        got = (f"{one / both:.2f}× ({1e3 * one / r['frames']:.0f} → "
               f"{1e3 * both / r['frames']:.0f} ms/frame), output "
               f"{'identical' if same else 'DIFFERENT'}")  # fmt: skip
        out.append((f"two threads, {r['people']} people", "≥ 1.6× faster, identical output",
                    got, one / both >= 1.6 and same))  # fmt: skip
    return out


def _target_lines(report: dict) -> list[str]:
    lines = []
    for what, goal, got, met in targets(report):
        lines.append(f"{what}: target {goal}; measured {got}; {'met' if met else 'missed'}")
    return lines


def _bounds(report: dict) -> list[str]:
    """What bounds the per-frame time, from the measured split."""
    out = []
    for key in ("13", "1000"):
        s = report["summary"].get(key)
        if s is None:
            continue
        nets = sum(s[k] for k in ("rod_length", "lower_sampler", "lower_decoder",
                                   "upper_sampler", "upper_decoder"))  # fmt: skip
        out.append(
            f"* {key} people: the five networks take {nets:.2f} of the {s['whole']:.2f} ms "
            f"per frame ({100 * nets / s['whole']:.0f} %; the two restoration decoders "
            f"{s['lower_decoder'] + s['upper_decoder']:.2f} ms), the physics "
            f"{s['physics']:.2f} ms, the restoration's numpy part {s['restoration']:.2f} ms, "
            f"foot contact {s['foot_contact']:.2f} ms, the rest {s['other']:.2f} ms."
        )
    return out


def render_markdown(report: dict, old_page: str = "") -> str:
    head = ["people", "ms/frame [min–max]", *[label for _, label in COLUMNS[1:]], "peak MiB",
            "repeats"]  # fmt: skip
    lines = [
        "# Performance",
        "",
        "Artist-scene prediction (`ScenePredictor.predict`, numpy + onnxruntime, one thread) "
        "against the number of people. Generated by `scripts/bench/bench.py`; do not edit by "
        'hand (the "Blender bake" section below has its own command).',
        "",
        f"* command: `{report['command']}`",
        f"* date: {report['date']}, git commit {report['commit']}",
        f"* machine: {machine_line(report['machine'])}",
        "* load average (1, 5, 15 min) before and after the run: "
        + ", ".join(f"{x:.2f}" for x in report.get("load_average", [])[:3])
        + " / "
        + ", ".join(f"{x:.2f}" for x in report.get("load_average", [])[3:])
        + " (the machine is shared; above ~1 another job ran on the second core)",
        "* scenes: the crowd of `ldp_core.crowd.crowd_scene` (rows 0.4 m × 0.55 m, one person "
        f"in 40 pushed), {report['frames']} frames at 60 fps",
        "",
        "## Targets",
        "",
        *_md_table(
            ["what", "target", "measured", "met"],
            [[a, b, c, "yes" if d else "**no**"] for a, b, c, d in targets(report)],
        ),
        "",
        "What bounds the time per frame (medians of the split below):",
        "",
        *_bounds(report),
        "",
        "## Time per frame and its split",
        "",
        "Median ms per frame (whole prediction ÷ frames) over the repeats; the parts are "
        "medians too, so they need not add up exactly. *physics*: the IPM rollout without "
        "its network; the network columns: onnxruntime `run` time; *restoration*: its numpy "
        "part; *other*: scene → rollout input, frames, resampling; *read scene* and *write* "
        "(BVH files, forces.npz, summary.json) are outside the prediction. Artist scenes run "
        "neither the LSTM self-force nor the interaction MLP (`ARTIST_SWITCHES`).",
        "",
        *_md_table(head, split_rows(report)),
        "",
        "![ms per frame against people](img/performance.png)",
        "",
        "## Neighbour search",
        "",
        "Median ms of one search on the benchmark formation (radius 0.5 m): the cell grid of "
        "`ldp_core/physics/neighbours.py` (used), the dense all-pairs pass it replaced, and "
        "scipy's k-d tree (`cKDTree.query_pairs` plus sorting into the same lists; "
        '"—" where scipy is not installed — it is no dependency of the runtime, which must '
        "run on Blender's bundled numpy).",
        "",
        *_md_table(
            ["people", "pairs", "grid ms", "dense ms", "k-d tree ms"],
            [
                [
                    str(r["people"]),
                    str(r["pairs"]),
                    _fmt(r["grid"], 3),
                    _fmt(r["dense"], 3),
                    _fmt(r["kdtree"], 3),
                ]
                for r in report["neighbour_search"]
            ],
        ),  # fmt: skip
        "",
        "## Whole process",
        "",
        "`ldp predict` of the crowd (start-up, model checks, scene load, prediction, writing "
        "the outputs), wall seconds of each run:",
        "",
        *(
            f"* {p['people']} people × {report['frames']} frames: "
            + ", ".join(f"{t:.2f}" for t in p["seconds"])
            for p in _processes(report)
        ),
        "",
    ]
    kept = _kept_section(old_page)
    if kept:
        lines += [kept.rstrip(), ""]
    return "\n".join(lines)


def _kept_section(page: str) -> str:
    match = re.search(rf"^{re.escape(KEPT_SECTION)}.*?(?=^## |\Z)", page, re.M | re.S)
    return match.group(0) if match else ""


def render_plot(report: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    people = [r["people"] for r in report["results"]]
    ms = [report["summary"][str(n)]["whole"] for n in people]
    fig, ax = plt.subplots(figsize=(6, 4.2), dpi=110)
    ax.loglog(people, ms, "o-", label="whole prediction, 1 thread")
    two = [r for r in report["results"] if "threads2" in r]
    for r in two:
        t = 1e3 * statistics.median(r["threads2"]["whole"]) / r["frames"]
        ax.loglog([r["people"]], [t], "s", label=f"2 threads ({r['people']} people)")
    if len(people) > 1:
        ref = ms[people.index(max(people))] / max(people)
        ax.loglog(people, [ref * n for n in people], "--", color="grey", label="linear in N")
    ax.loglog([13], [PAPER_MS_13], "x", color="red", label="paper, GPU, 13 people")
    ax.set_xlabel("people")
    ax.set_ylabel("ms per frame (median)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
