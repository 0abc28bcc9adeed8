"""A sweep's summary: ``summary.csv`` and ``summary.json`` (one row per point), the ensemble's
spread per point, and ``report.md`` with figures (PNG and SVG, when matplotlib is installed)."""

from __future__ import annotations

import csv
import io
import json
import os
import statistics
from pathlib import Path
from typing import Any

#: Summary columns after the swept values.
COLUMNS = (
    "status",
    "collisions",
    "baseline_collisions",
    "mean_arrival",
    "baseline_mean_arrival",
    "mean_surrogate_cost",
    "gap_optimal",
    "train_seconds",
    "eval_seconds",
    "node",
    "attempts",
    "ran",
    "error",
)


def ensemble(result: dict[str, Any]) -> dict[str, Any] | None:
    """Across the truths a point's controller sailed in (``members``): per start the least,
    median and largest arrival (s) and the share of members where it ran aground, for the
    controller and for heading straight; the worst member (latest mean arrival, then most
    groundings) and the spread (mean over starts of largest minus least arrival)."""
    members = result.get("members") or []
    if not members:
        return None
    n = len(members[0]["arrival"])

    def per_start(arrival: str, aground: str) -> dict[str, Any]:
        rows = []
        for i in range(n):
            a = [m[arrival][i] for m in members]
            rows.append(
                {
                    "least": min(a),
                    "median": statistics.median(a),
                    "largest": max(a),
                    "aground_share": sum(i in m[aground] for m in members) / len(members),
                }
            )
        return {
            "per_start": rows,
            "spread": statistics.fmean(r["largest"] - r["least"] for r in rows),
            "aground_share": statistics.fmean(r["aground_share"] for r in rows),
        }

    worst = max(members, key=lambda m: (m["mean_arrival"], m["collisions"]))
    return {
        "members": len(members),
        "dgm": per_start("arrival", "aground"),
        "baseline": per_start("baseline_arrival", "baseline_aground"),
        "worst_member": {
            "truth": worst["truth"],
            "mean_arrival": worst["mean_arrival"],
            "collisions": worst["collisions"],
        },
    }


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return str(v)


def write(results: list[dict[str, Any]], spec: dict[str, Any], out: Path, how: str, wall: float) -> None:
    """Writes the summary files and the report of `results` into `out`."""
    keys = list(spec["values"])
    rows = []
    for r in results:
        row = {"name": r["name"], **{k: r["values"].get(k) for k in keys}}
        row.update({c: r.get(c) for c in COLUMNS})
        e = ensemble(r)
        if e:
            row["ensemble_spread"] = e["dgm"]["spread"]
            row["ensemble_aground_share"] = e["dgm"]["aground_share"]
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_cell(row.get(c)) for c in columns])
    _atomic(out / "summary.csv", buf.getvalue())
    doc = {
        "spec": spec["spec"],
        "ran": how,
        "wall_seconds": wall,
        "points": [{**r, "ensemble": ensemble(r)} for r in results],
    }
    _atomic(out / "summary.json", json.dumps(doc, indent=1))
    figures = _figures(rows, keys, results, out)
    _atomic(out / "report.md", _markdown(rows, keys, results, spec, how, wall, figures))


def _markdown(rows, keys, results, spec, how, wall, figures) -> str:
    ok = [r for r in results if r.get("status") == "ok"]
    lines = [
        "# Sweep",
        "",
        f"Spec `{spec['spec']}`: {len(results)} points ({spec['mode']} of "
        + (", ".join(f"`{k}`" for k in keys) or "no values")
        + f"), {len(ok)} done, run {how} in {wall:.1f} s.",
        "",
        "| point | " + " | ".join(keys) + " | aground | mean arrival (s) | heading straight (s) | gap to optimum | training (s) | node |",
        "|---|" + "---|" * len(keys) + "---|---|---|---|---|---|",
    ]
    for row in rows:
        if row["status"] != "ok":
            lines.append(
                f"| {row['name']} | " + " | ".join(_cell(row[k]) for k in keys)
                + f" | failed: {row['error']} | | | | | {_cell(row['node'])} |"
            )
            continue
        gap = row["gap_optimal"]
        lines.append(
            f"| {row['name']} | " + " | ".join(_cell(row[k]) for k in keys)
            + f" | {row['collisions']} | {row['mean_arrival']:.1f} | {row['baseline_mean_arrival']:.1f} | "
            + ("" if gap is None else f"{100 * gap:+.2f}%")
            + f" | {row['train_seconds']:.1f} | {row['node']} |"
        )
    for r in ok:
        e = ensemble(r)
        if not e:
            continue
        d, b = e["dgm"], e["baseline"]
        lines += [
            "",
            f"## Ensemble of {r['name']}: {e['members']} truths",
            "",
            f"- DGM: spread of arrival {d['spread']:.1f} s (mean over starts of latest minus earliest), "
            f"aground in {100 * d['aground_share']:.1f}% of start-member pairs",
            f"- heading straight: spread {b['spread']:.1f} s, aground in {100 * b['aground_share']:.1f}%",
            f"- worst member: `{Path(e['worst_member']['truth']).name}` (mean arrival "
            f"{e['worst_member']['mean_arrival']:.1f} s, {e['worst_member']['collisions']} aground)",
        ]
    if figures:
        lines += ["", "## Figures", ""] + [f"![{t}]({p})" for t, p in figures]
    else:
        lines += ["", "(No figures: matplotlib is not installed.)"]
    return "\n".join(lines) + "\n"


def _figures(rows, keys, results, out: Path) -> list[tuple[str, str]]:
    """Arrival and groundings against each swept value; per ensemble, each start's range of
    arrival across the truths beside heading straight's."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker
    except ImportError:
        return []
    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    made = []
    ok = [row for row in rows if row["status"] == "ok"]
    for k in keys:
        labels = list(dict.fromkeys(_cell(row[k]) for row in ok))
        if not labels:
            continue
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
        for row in ok:
            x = labels.index(_cell(row[k]))
            ax1.plot(x, row["mean_arrival"], "o", color="tab:blue")
            ax1.plot(x, row["baseline_mean_arrival"], "x", color="tab:grey")
            ax2.plot(x, row["collisions"], "o", color="tab:red")
        for ax in (ax1, ax2):
            ax.set_xticks(range(len(labels)), [Path(s).stem if os.sep in s else s for s in labels], rotation=30, ha="right")
            ax.set_xlabel(k)
        ax1.set_ylabel("mean arrival (s)")
        ax1.legend(["DGM", "heading straight"], loc="best", fontsize=8)
        ax2.set_ylabel("starts aground")
        stem = f"by_{k.replace('.', '_')}"
        for ext in ("png", "svg"):
            fig.savefig(folder / f"{stem}.{ext}", dpi=150)
        plt.close(fig)
        made.append((f"Mean arrival and groundings against {k}", f"figures/{stem}.png"))
    for r in results:
        e = ensemble(r) if r.get("status") == "ok" else None
        if not e:
            continue
        fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
        for offset, part, colour, label in ((-0.15, "dgm", "tab:blue", "DGM"), (0.15, "baseline", "tab:grey", "heading straight")):
            rows_ = e[part]["per_start"]
            xs = [i + offset for i in range(len(rows_))]
            ax.vlines(xs, [q["least"] for q in rows_], [q["largest"] for q in rows_], color=colour, label=label)
            ax.plot(xs, [q["median"] for q in rows_], "o", color=colour, markersize=3)
            hit = [x for x, q in zip(xs, rows_) if q["aground_share"] > 0]
            ax.plot(hit, [rows_[round(x - offset)]["largest"] for x in hit], "v", color="tab:red",
                    markersize=5, label=f"{label}: aground in some truth" if hit else None)
        n = len(e["dgm"]["per_start"])
        if n <= 30:
            ax.set_xticks(range(n))
        else:
            ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
        ax.set_xlabel("start (its index in the states file, from 0)")
        ax.set_ylabel("arrival across the truths (s)")
        ax.legend(loc="best", fontsize=8)
        stem = f"ensemble_{r['name']}"
        for ext in ("png", "svg"):
            fig.savefig(folder / f"{stem}.{ext}", dpi=150)
        plt.close(fig)
        made.append((f"Arrival per start across {e['members']} truths, {r['name']}", f"figures/{stem}.png"))
        path = out / "points" / r["name"] / "trajectories.json"
        if path.is_file():
            made.append(_ensemble_map(plt, json.loads(path.read_text()), r["name"], folder))
    return made


def _ensemble_map(plt, paths: dict[str, Any], name: str, folder: Path) -> tuple[str, str]:
    """The ensemble's spread on a map: per start (one colour each), the path planned in the
    forecast (dashed) and the paths sailed in every truth (thin), groundings marked."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6), constrained_layout=True)
    colours = plt.get_cmap("tab10")
    km = 1e-3
    for run in paths["runs"]:
        c = colours(run["start"] % 10)
        x, y = [v * km for v in run["x"]], [v * km for v in run["y"]]
        forecast = run["field"] == "forecast"
        ax.plot(x, y, "--" if forecast else "-", color="black" if forecast else c,
                lw=1.0 if forecast else 0.7, alpha=1.0 if forecast else 0.6, zorder=3 if forecast else 2)
        if forecast:
            ax.plot(x[0], y[0], "o", color=c, markersize=4, zorder=4)
        if run["collision_time"] is not None:
            ax.plot(x[-1], y[-1], "x", color="tab:red", markersize=6, zorder=5)
    (tx, ty), radius = paths["target"], paths["radius"]
    ax.add_patch(plt.Circle((tx * km, ty * km), radius * km, fill=False, color="tab:green", lw=1.5, zorder=4))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    handles = [
        plt.Line2D([], [], ls="--", color="black", label="planned in the forecast"),
        plt.Line2D([], [], ls="-", color="tab:blue", label="sailed in a truth (colour: start)"),
        plt.Line2D([], [], ls="", marker="x", color="tab:red", label="aground"),
        plt.Line2D([], [], ls="", marker="o", mfc="none", color="tab:green", label="target"),
    ]
    ax.legend(handles=handles, loc="best", fontsize=8, framealpha=0.8)
    stem = f"ensemble_map_{name}"
    for ext in ("png", "svg"):
        fig.savefig(folder / f"{stem}.{ext}", dpi=150)
    plt.close(fig)
    return (f"Paths per start planned in the forecast and sailed in each truth, {name}", f"figures/{stem}.png")
