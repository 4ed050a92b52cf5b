"""Reports of a task run: Markdown tables beside the paper's numbers, and PNG plots.

Our numbers are what our trials measured; the paper's stand beside them for comparison only.
"""

from __future__ import annotations

from pathlib import Path

from affordkb.tasks.methods import ABLATIONS, METHODS
from affordkb.tasks.metrics import Summary, overall, summarize, summarize_group
from affordkb.tasks.runner import row_key

# The paper's Table III (cluttered manipulation): success, collision, stability (%).
PAPER_TABLE_III = {
    "geometry": (45, 38, 62),
    "collision": (72, 15, 65),
    "com": (68, 35, 91),
    "full": (95, 2, 98),
}
CLUTTER_TASK = "pick_from_clutter"  # tasks.suite.CLUTTER (not imported: suite needs no report)


def _f(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _conditions(rows: list[dict]) -> str:
    trials = {(r["task"], r["trial"], r["seed"]) for r in rows}
    disturb = sorted({d for r in rows for d in r.get("disturb", [])})
    errors = sum(1 for r in rows if r.get("error"))
    hours = sum(r.get("seconds", 0.0) for r in rows) / 3600
    modes = sorted({r.get("perception", "oracle") for r in rows})
    contact = sorted({r.get("contact", "") or "unrecorded" for r in rows})
    code = sorted({r.get("code") or "unrecorded" for r in rows})
    data = sorted({r.get("params") or "unrecorded" for r in rows})
    versions = sorted({", ".join(f"{k} {v}" for k, v in sorted(r["versions"].items()))
                       for r in rows if r.get("versions")})
    mixed = [f"{len(code)} code versions"] if len(code) > 1 else []
    mixed += [f"{len(data)} params versions"] if len(data) > 1 else []
    mixed += [f"{len(versions)} software version sets"] if len(versions) > 1 else []
    note = f" ({', '.join(mixed)}: the rows are not one experiment)" if mixed else ""
    return (f"{len(rows)} trials ({len(trials)} initial states), perception: {', '.join(modes)}, disturbances: "
            f"{', '.join(disturb) or 'none'}, contact settings {', '.join(contact)}, code {', '.join(code)}, "
            f"params {', '.join(data)}, software {'; '.join(versions) or 'unrecorded'}{note}, "
            f"{errors} trials ended in an error, {hours:.2f} h of worker time.")


def table_iii(rows: list[dict], task: str = CLUTTER_TASK) -> str | None:
    """Table III: the clutter task by geometry-only, collision check, CoM and the full method."""
    s = summarize([r for r in rows if r["task"] == task])
    methods = [m for m in METHODS if (task, m) in s]
    if not methods:
        return None
    lines = [f"Table III: {task} (n trials per method in the n column; paper's numbers in brackets)", "",
             "| Method | n | Success % | Collision % | Stability % | Grip force N | Replans/trial |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for m in methods:
        x = s[(task, m)]
        paper = [f" [{v}]" for v in PAPER_TABLE_III[m]] if m in PAPER_TABLE_III else ["", "", ""]
        lines.append(f"| {METHODS[m].title} | {x.n} | {_f(x.success)}{paper[0]} | {_f(x.collision)}{paper[1]} | "
                     f"{_f(x.stability)}{paper[2]} | {_f(x.grip_force, 1)} | {x.replans:.2f} |")
    return "\n".join(lines)


def _cell(x: Summary | None, attr: str, paper) -> str:
    return f"{_f(getattr(x, attr)) if x else '-'} [{paper}]"


def table_iv(rows: list[dict]) -> str | None:
    """Table IV: every suite task, geometry-only against the full method, pick and place."""
    from affordkb.tasks.suite import SUITE

    s = summarize(rows)
    tasks = [t for t in SUITE.values() if (t.slug, "geometry") in s or (t.slug, "full") in s]
    if not tasks:
        return None
    lines = ["Table IV: the task suite; ours, with the paper's numbers in brackets "
             "(w/o reasoning = geometry-only, w/ reasoning = full)", "",
             "| Task | n | Geom. success % | Full success % | w/o Pick | w/o Place | w/ Pick | w/ Place |",
             "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for t in tasks:
        g, f, p = s.get((t.slug, "geometry")), s.get((t.slug, "full")), t.paper
        n = max(x.n for x in (g, f) if x is not None)
        lines.append(f"| {t.title} | {n} | {_cell(g, 'success', p['geom'])} | {_cell(f, 'success', p['ours'])} | "
                     f"{_cell(g, 'pick', p['pick_wo'])} | {_cell(g, 'place', p['place_wo'])} | "
                     f"{_cell(f, 'pick', p['pick_w'])} | {_cell(f, 'place', p['place_w'])} |")
    suite_rows = [r for r in rows if r["task"] in {t.slug for t in tasks}]
    g = overall(suite_rows, "geometry")
    f = overall(suite_rows, "full")
    lines.append(f"| **all tasks** | {max(g.n, f.n)} | {_f(g.success) if g.n else '-'} | "
                 f"{_f(f.success) if f.n else '-'} | {_f(g.pick) if g.n else '-'} | {_f(g.place) if g.n else '-'} | "
                 f"{_f(f.pick) if f.n else '-'} | {_f(f.place) if f.n else '-'} |")
    return "\n".join(lines)


def method_table(rows: list[dict]) -> str:
    """Every method over every task it ran: the ablations' table."""
    lines = ["| Method | Trials | Success % (95% CI) | Pick % | Place % | Collision % | Stability % | "
             "Grip force N | Replans/trial |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for m in METHODS:
        mine = [r for r in rows if r["method"] == m]
        if not mine:
            continue
        o = overall(mine, m)
        lo, hi = o.success_ci
        lines.append(f"| {METHODS[m].title} | {o.n} | {_f(o.success)} ({lo:.0f}-{hi:.0f}) | {_f(o.pick)} | "
                     f"{_f(o.place)} | {_f(o.collision)} | {_f(o.stability)} | {_f(o.grip_force, 1)} | "
                     f"{o.replans:.2f} |")
    return "\n".join(lines)


ABLATED = ("full", *ABLATIONS.values())  # the full method, then each ablation of it


def ablation_table(rows: list[dict]) -> str | None:
    """The full method against its ablations on the same tasks and trials (those the ablations ran)."""
    keys = {(r["task"], r["trial"], r["seed"], tuple(r.get("disturb", ()))) for r in rows
            if r["method"] in ABLATED[1:]}
    if not keys:
        return None
    same = [r for r in rows if (r["task"], r["trial"], r["seed"], tuple(r.get("disturb", ()))) in keys]
    tasks = sorted({k[0] for k in keys})
    lines = [f"Ablations: the full method with one part switched off, on the same {len(keys)} trials of "
             f"{', '.join(tasks)}", "",
             "| Method | Task | n | Success % | Part held right % | Collision % | Stability % | Grip force N | "
             "Replans/trial |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for m in ABLATED:
        for task in [*tasks, "all"]:
            mine = [r for r in same if r["method"] == m and (task == "all" or r["task"] == task)]
            if not mine:
                continue
            x = summarize_group(task, m, mine)
            part = 100.0 * sum(bool(r.get("part_ok", True)) for r in mine) / len(mine)
            label = f"**{task}**" if task == "all" else task
            lines.append(f"| {METHODS[m].title} | {label} | {x.n} | {_f(x.success)} | {_f(part)} | "
                         f"{_f(x.collision)} | {_f(x.stability)} | {_f(x.grip_force, 1)} | {x.replans:.2f} |")
    return "\n".join(lines)


def holding_table(rows: list[dict]) -> str | None:
    """The least grip force that held each measured pick (sim.holding), per method and per object, beside the
    force the trials commanded; None when no row measured it (``affordkb run --holding-force``)."""
    import numpy as np

    from affordkb.sim.params import default_params

    picks = [(r, h) for r in rows for h in (r.get("holding_force") or [])]
    if not picks:
        return None
    sim = default_params()
    c, high = sim.contact, sim.holding.high
    lines = [f"Least holding force (N per finger): bisection over the grip force, every probe from the state the pick "
             f"left, through a lift, a carry and jerks (sim/params.json \"holding\"), below the commanded force or, "
             f"when that did not hold, above it up to the hand's peak {high:.0f} N; the force is what the servos "
             f"pressed, which on a narrow part is less than asked. Contact condim {c.condim}, torsional friction "
             f"{c.torsional_friction} m, priority {c.priority}. \"not held at all\": not at the most the servos "
             "pressed; the least-force columns count every other pick; \"least / commanded\": the mean of those "
             "picks' ratios; \"vs geometry\": the method's mean over the geometry-only mean on the same trials "
             "(task, trial, seed, disturbance, perception and contact) and objects.", "",
             "| Method | Object | grasps | not held at commanded | not held at all | least: mean | median | 90th pct | "
             "commanded | least / commanded | vs geometry |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    def same(r: dict, h: dict) -> tuple:  # the trial and object, whatever the method
        return (*row_key(r)[:1], *row_key(r)[2:6], row_key(r)[-1], h["object"])

    least = {(*same(r, h), r["method"]): h["least"] for r, h in picks}
    objects = sorted({h["object"] for _, h in picks})
    for m in METHODS:
        for obj in [*objects, "all"]:
            mine = [(r, h) for r, h in picks if r["method"] == m and (obj == "all" or h["object"] == obj)]
            if not mine:
                continue
            held = np.array([h["least"] for _, h in mine if h["least"] is not None], dtype=float)
            commanded = float(np.mean([h["commanded"] for _, h in mine]))
            paired = [(v, least.get((*same(r, h), "geometry"))) for r, h in mine if (v := h["least"]) is not None]
            paired = [(v, g) for v, g in paired if g is not None]
            vs = (f"{100 * (np.mean([v for v, _ in paired]) / np.mean([g for _, g in paired]) - 1):+.0f} % "
                  f"({len(paired)})") if paired and m != "geometry" else "-"
            stats = (f"{held.mean():.1f} | {np.median(held):.1f} | {np.percentile(held, 90):.1f}" if len(held)
                     else "- | - | -")
            ratio = (f"{np.mean([h['least'] / h['commanded'] for _, h in mine if h['least'] is not None]):.2f}"
                     if len(held) else "-")
            # Rows from before the search went above the commanded force have no flag: None meant not held at it.
            slipped = sum(not h.get("held_at_commanded", h["least"] is not None) for _, h in mine)
            label = "**all**" if obj == "all" else obj
            lines.append(f"| {METHODS[m].title} | {label} | {len(mine)} | {slipped} | {len(mine) - len(held)} | "
                         f"{stats} | {commanded:.0f} | {ratio} | {vs} |")
    return "\n".join(lines)


def libero_table(rows: list[dict]) -> str | None:
    """LIBERO's suites: our success per suite and method beside the published figures of learned policies
    (tasks/libero.json), then the paper's six LIBERO tasks by method."""
    from affordkb.tasks.libero import SUITES, params
    from affordkb.tasks.metrics import wilson

    mine = [r for r in rows if r.get("libero")]
    if not mine:
        return None
    p = params()
    published = p["published"]
    methods = [m for m in METHODS if any(r["method"] == m for r in mine)]
    lines = ["LIBERO's suites: LIBERO's scenes, init states and success check; ours perceived, with no demonstration "
             "(the learned policies' figures are from their papers: tasks/libero.json)", "",
             "| Suite | Method | Tasks | Trials | Success % (95% CI) | " + " | ".join(published) + " |",
             "|---|---|---:|---:|---:|" + "---:|" * len(published)]
    for suite in SUITES:
        for m in methods:
            got = [r for r in mine if r.get("suite") == suite and r["method"] == m]
            if not got:
                continue
            k = sum(r["success"] for r in got)
            lo, hi = wilson(k, len(got))
            theirs = " | ".join(_f(published[name].get(suite), 1) for name in published)
            lines.append(f"| {suite} | {METHODS[m].title} | {len({r['task'] for r in got})} | {len(got)} | "
                         f"{100 * k / len(got):.0f} ({lo:.0f}-{hi:.0f}) | {theirs} |")
    paper = [(slug, title) for slug, title in p["paper_tasks"].items() if any(r["task"] == slug for r in mine)]
    if paper:
        s = summarize([r for r in mine if r["task"] in p["paper_tasks"]])
        lines += ["", "The paper's six LIBERO tasks: success % (n)", "",
                  "| Task | " + " | ".join(METHODS[m].title for m in methods) + " |",
                  "|---|" + "---:|" * len(methods)]
        for slug, title in paper:
            cells = [f"{_f(s[(slug, m)].success)} ({s[(slug, m)].n})" if (slug, m) in s else "-" for m in methods]
            lines.append(f"| {slug} ({title}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def per_task_table(rows: list[dict]) -> str:
    """Every (task, method) with the reasons its trials failed: where to look next."""
    lines = ["| Task | Method | n | Success % | Pick % | Place % | Collision % | Stability % | Failures |",
             "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for (task, m), x in summarize(rows).items():
        reasons: dict[str, int] = {}
        for r in rows:
            if r["task"] == task and r["method"] == m and not r["success"]:
                reasons[r.get("reason", "?")] = reasons.get(r.get("reason", "?"), 0) + 1
        why = "; ".join(f"{k} x{v}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1]))
        lines.append(f"| {task} | {m} | {x.n} | {_f(x.success)} | {_f(x.pick)} | {_f(x.place)} | "
                     f"{_f(x.collision)} | {_f(x.stability)} | {why or '-'} |")
    return "\n".join(lines)


def markdown(rows: list[dict], command: str = "") -> str:
    """The report; with rows of both perception modes, one section per mode (perceived first)."""
    parts = ["# affordkb task run", "", _conditions(rows)]
    if command:
        parts += ["", "Made by:", "", "```", command, "```"]
    modes = _modes(rows)
    if len(modes) == 1:
        return "\n".join(parts + _tables(rows))
    for mode in modes:
        parts += ["", f"## Perception: {mode}", *_tables([r for r in rows if r.get("perception", "oracle") == mode])]
    return "\n".join(parts)


def _tables(rows: list[dict]) -> list[str]:
    parts: list[str] = []
    for table in (table_iii(rows), table_iv(rows), libero_table(rows), ablation_table(rows), holding_table(rows)):
        if table:
            parts += ["", table]
    parts += ["", "### Every method over every task", "", method_table(rows),
              "", "### Per task and method", "", per_task_table(rows), ""]
    return parts


def plots(rows: list[dict], out: Path) -> list[Path]:
    """table3.png and table4.png: our rates as bars with their 95% Wilson intervals (tasks.metrics.wilson) as error
    bars, the paper's as black markers. One pair per perception mode, never the two mixed in a bar: the first mode
    of the report (perceived) as table3.png and table4.png, another as table3-MODE.png and table4-MODE.png."""
    modes = _modes(rows)
    made: list[Path] = []
    for i, mode in enumerate(modes):
        mine = [r for r in rows if r.get("perception", "oracle") == mode]
        made += _plots(mine, out, "" if i == 0 else f"-{mode}", mode)
    return made


def _modes(rows: list[dict]) -> list[str]:
    """The perception modes of the rows, perceived first (rows from before the mode was recorded are oracle)."""
    return sorted({r.get("perception", "oracle") for r in rows}, key=lambda m: (m != "perceived", m))


def _plots(rows: list[dict], out: Path, suffix: str, mode: str) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from affordkb.tasks.metrics import wilson
    from affordkb.tasks.suite import SUITE

    def yerr(rates: list[float], ns: list[int]) -> list[list[float]]:
        """Error bars (below, above) of rates in percent of n trials each (lists: matplotlib takes a 2 x 1 array's
        row for a number)."""
        cis = [wilson(round(r * n / 100), n) if n else (r, r) for r, n in zip(rates, ns)]
        return [[max(0.0, r - lo) for r, (lo, _) in zip(rates, cis)],
                [max(0.0, hi - r) for r, (_, hi) in zip(rates, cis)]]

    made = []
    s = summarize(rows)
    methods = [m for m in PAPER_TABLE_III if (CLUTTER_TASK, m) in s]
    if methods:
        fig, ax = plt.subplots(figsize=(7, 3.6))
        x = np.arange(3)
        w = 0.8 / len(methods)
        for i, m in enumerate(methods):
            v = s[(CLUTTER_TASK, m)]
            rates = [v.success, v.collision, v.stability]
            ax.bar(x + i * w, rates, w, yerr=yerr(rates, [v.n] * 3), capsize=2, error_kw={"lw": 0.8},
                   label=METHODS[m].title)
            ax.plot(x + i * w, PAPER_TABLE_III[m], "k_", markersize=14, mew=2)
        ax.set_xticks(x + w * (len(methods) - 1) / 2, ["success", "collision", "stability"])
        ax.set_ylabel("% of trials")
        ax.set_ylim(0, 105)
        ax.set_title(f"Clutter, {mode} (bars: ours, 95% Wilson intervals; black ticks: the paper)")
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        made.append(out / f"table3{suffix}.png")
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    tasks = [t for t in SUITE.values() if (t.slug, "full") in s or (t.slug, "geometry") in s]
    if tasks:
        fig, ax = plt.subplots(figsize=(10, 4))
        x = np.arange(len(tasks))
        for i, (m, key) in enumerate((("geometry", "geom"), ("full", "ours"))):
            got = [s.get((t.slug, m)) for t in tasks]
            vals = [g.success if g else 0 for g in got]
            ax.bar(x + i * 0.4, vals, 0.4, yerr=yerr(vals, [g.n if g else 0 for g in got]), capsize=2,
                   error_kw={"lw": 0.8}, label=f"{METHODS[m].title} (ours)")
            ax.plot(x + i * 0.4, [t.paper[key] for t in tasks], "k_", markersize=10, mew=2)
        ax.set_xticks(x + 0.2, [t.title for t in tasks], rotation=60, ha="right", fontsize=7)
        ax.set_ylabel("success %")
        ax.set_ylim(0, 105)
        ax.set_title(f"Task suite success, {mode} (bars: ours, 95% Wilson intervals; black ticks: the paper)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        made.append(out / f"table4{suffix}.png")
        fig.savefig(made[-1], dpi=110)
        plt.close(fig)
    return made


def write_report(rows: list[dict], out: Path, command: str = "") -> list[Path]:
    """OUT/report.md and the plots; returns the files written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.md").write_text(markdown(rows, command))
    return [out / "report.md", *plots(rows, out)]
