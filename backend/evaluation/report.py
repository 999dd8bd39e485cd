"""The evaluation's report: markdown tables (mean ± spread over seeds), PNG plots and results.json.

Tables follow the thesis's numbering (5.1 distance and 5.2 failures for the
traverse context, 5.3 unconcealed fraction for conceal, 5.4 both for balance)
and quote the thesis's own figures beside ours; then what the thesis could not
measure: regret against the true-weight plan, alignment against the number of
queries and demonstrations, human effort, the two ablations (length feature,
inflation layer) and the path-following check (the robot's footprint driven
along every plan, with and without inflation: the collisions of Table 5.2).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from backend.world import World

MODEL_LABELS = {
    "true": "True weights",
    "pbirl": "PbIRL",
    "ioc": "IOC",
    "pbirl_length": "PbIRL + length",
}
MODEL_COLOURS = {"true": "#ffffff", "pbirl": "#2b6cff", "ioc": "#ff3b30", "pbirl_length": "#ffcc00"}


# ---------------------------------------------------------------------- aggregation
def _per_seed(
    results: dict[str, Any], context: str, model: str, fn: Callable[[dict[str, Any]], float | None]
) -> list[float]:
    """One value per seed: the mean of ``fn(row)`` over that seed's missions (rows giving None skipped)."""
    out = []
    for seed in results["seeds"]:
        vals = []
        for mission in seed["missions"]:
            row = mission["contexts"].get(context, {}).get(model)
            if row is None:
                continue
            v = fn(row)
            if v is not None:
                vals.append(float(v))
        if vals:
            out.append(float(np.mean(vals)))
    return out


def _failed(row: dict[str, Any]) -> float:
    return float(row.get("failure") is not None)


def _spread(values: Sequence[float], scale: float = 1.0, digits: int = 1, unit: str = "") -> str:
    """``mean ± std`` over seeds (std of the per-seed means), or "–" without values."""
    if not values:
        return "–"
    v = np.asarray(values, np.float64) * scale
    if len(v) == 1:
        return f"{v[0]:.{digits}f}{unit}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}{unit}"


def summarise(results: dict[str, Any]) -> dict[str, Any]:
    """The tables' numbers: per context and model, the per-seed means of each metric."""
    models = [m for m in results["models"] if m != "pbirl_length"] + (
        ["pbirl_length"] if "pbirl_length" in results["models"] else []
    )
    out: dict[str, Any] = {}
    for context in ("traverse", "conceal", "balance"):
        out[context] = {}
        for model in models:
            out[context][model] = {
                "length_m": _per_seed(results, context, model, lambda r: r.get("length_m") if r.get("failure") is None else None),
                "unconcealed": _per_seed(results, context, model, lambda r: r.get("unconcealed_fraction") if r.get("failure") is None else None),
                "failure_rate": _per_seed(results, context, model, _failed),
                "regret": _per_seed(results, context, model, lambda r: r.get("regret")),
                "mhd_to_true_m": _per_seed(results, context, model, lambda r: r.get("mhd_to_true_m")),
            }  # fmt: skip
    ablation: dict[str, Any] = {}
    for model in models:
        entry: dict[str, list[float]] = {}
        for side in ("without", "with"):
            touch, clear = [], []
            for seed in results["seeds"]:
                rows = [m.get("inflation", {}).get(model, {}).get(side) for m in seed["missions"]]
                rows = [r for r in rows if r and r.get("touches") is not None]
                if rows:
                    touch.append(float(np.mean([bool(r["touches"]) for r in rows])))
                    cl = [
                        r["min_clearance_m"] for r in rows if r.get("min_clearance_m") is not None
                    ]
                    if cl:
                        clear.append(float(np.mean(cl)))
            entry[f"touch_rate_{side}"] = touch
            entry[f"clearance_{side}_m"] = clear
        ablation[model] = entry
    out["inflation"] = ablation
    out["execution"] = _execution_summary(results, models)
    align: dict[str, Any] = {}
    for key in ("alignment", "normalised_alignment"):
        align[key] = {
            model: {
                mode: [s[key][model][mode] for s in results["seeds"] if model in s[key]]
                for mode in ("traversability", "concealment")
            }
            for model in models
        }
    out["alignment"] = align
    return out


def _clearance(run: dict[str, Any]) -> float | None:
    """A run's least clearance; one that no obstacle came near counts as its horizon (3 m)."""
    value = run.get("min_clearance_m")
    return run.get("clearance_horizon_m") if value is None else value


def _execution_summary(results: dict[str, Any], models: Sequence[str]) -> dict[str, Any]:
    """The path-following check per context, model and side ("without" / "with" inflation).

    Per-seed values over that seed's missions: ``completed`` (share of runs that
    arrived; a mission with no plan counts as not arrived), ``collided`` (share of
    planned runs whose footprint touched a lethal cell or entered a keep-out zone),
    ``collisions`` and ``keepout_entries`` (mean per planned run), ``clearance_m``
    (mean least clearance, a run that came within no obstacle's clearance horizon
    counting as the horizon), ``time_s`` (mean time of the runs that arrived); and over
    every run, ``least_clearance_m`` (the worst, one value) and ``runs``. Empty for
    results without the check.
    """
    out: dict[str, Any] = {}
    for context in ("traverse", "conceal", "balance"):
        by_model: dict[str, Any] = {}
        for model in models:
            sides: dict[str, Any] = {}
            for side in ("without", "with"):
                entry: dict[str, Any] = {
                    k: []
                    for k in ("completed", "collided", "collisions", "keepout_entries",
                              "clearance_m", "time_s")
                }  # fmt: skip
                worst: list[float] = []
                runs = 0
                for seed in results["seeds"]:
                    rows = [
                        m["execution"][context].get(model, {}).get(side)
                        for m in seed["missions"]
                        if "execution" in m and context in m["execution"]
                    ]
                    rows = [r for r in rows if r is not None]
                    if not rows:
                        continue
                    runs += len(rows)
                    driven = [r for r in rows if r.get("planned")]
                    entry["completed"].append(float(np.mean([bool(r["completed"]) for r in rows])))
                    if driven:
                        for key in ("collisions", "keepout_entries"):
                            entry[key].append(float(np.mean([r[key] for r in driven])))
                        entry["collided"].append(
                            float(np.mean([bool(r["collided"]) for r in driven]))
                        )
                    clear = [c for c in map(_clearance, driven) if c is not None]
                    if clear:
                        entry["clearance_m"].append(float(np.mean(clear)))
                        worst.append(float(np.min(clear)))
                    times = [r["time_s"] for r in driven if r["completed"]]
                    if times:
                        entry["time_s"].append(float(np.mean(times)))
                entry["least_clearance_m"] = [min(worst)] if worst else []
                entry["runs"] = runs
                sides[side] = entry
            if any(sides[s]["runs"] for s in sides):
                by_model[model] = sides
        if by_model:
            out[context] = by_model
    return out


# ---------------------------------------------------------------------- plots
def _plt() -> Any:
    # pyplot is loaded here, after choosing the headless backend, and only when a plot is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen

    return plt


def plot_alignment(results: dict[str, Any], path: Path) -> Path:
    """Alignment with the true weights against queries (PbIRL) and demonstrations (IOC)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    colours = {"traversability": "#1f77b4", "concealment": "#2ca02c"}
    ax = axes[0]
    for mode, colour in colours.items():
        curves = [s["pbirl"][mode]["alignment_curve"] for s in results["seeds"]]
        n = min((len(c) for c in curves), default=0)
        if n == 0:
            continue
        arr = np.array([c[:n] for c in curves])
        x = np.arange(1, n + 1)
        ax.plot(x, arr.mean(axis=0), color=colour, label=f"PbIRL {mode}")
        if len(arr) > 1:
            ax.fill_between(x, arr.min(axis=0), arr.max(axis=0), color=colour, alpha=0.2)
        ioc = [s["ioc"][mode]["weights"] for s in results["seeds"]]
        if ioc:
            final = np.mean([s["alignment"]["ioc"][mode] for s in results["seeds"]])
            ax.axhline(final, color=colour, ls="--", lw=1, label=f"IOC {mode} (all demos)")
    lengths = [
        s["pbirl_length"]["alignment_curve"] for s in results["seeds"] if s.get("pbirl_length")
    ]
    if lengths:
        n = min(len(c) for c in lengths)
        ax.plot(np.arange(1, n + 1), np.mean([c[:n] for c in lengths], axis=0), color="#9467bd",
                label="PbIRL traversability + length")  # fmt: skip
    ax.set_xlabel("queries answered")
    ax.set_ylabel("alignment with the true weights (cosine)")
    ax.set_ylim(-1.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("PbIRL: alignment vs queries")
    ax = axes[1]
    for mode, colour in colours.items():
        per_seed = [s["ioc"][mode]["alignment_curve"] for s in results["seeds"]]
        keys = sorted({int(k) for c in per_seed for k in c})
        if not keys:
            continue
        arr = np.array([[c.get(str(k), c.get(k, np.nan)) for k in keys] for c in per_seed], float)
        ax.plot(keys, np.nanmean(arr, axis=0), "o-", color=colour, label=f"IOC {mode}")
        if len(arr) > 1:
            ax.fill_between(
                keys, np.nanmin(arr, axis=0), np.nanmax(arr, axis=0), color=colour, alpha=0.2
            )
    ax.set_xlabel("demonstrations driven")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("alignment with the true weights (cosine)")
    ax.set_ylim(-1.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("IOC: alignment vs demonstrations")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_mission(world: World, mission: dict[str, Any], path: Path, title: str) -> Path:
    """The mission's box with every model's path in each context, over the terrain and the adversary's view."""
    # The only sight use of the report: loaded with the mission plots, not with the tables.
    from backend.sight import visibility
    from backend.sight.render import render_visibility

    plt = _plt()
    r0, r1, c0, c1 = mission["box"]
    sub = world.crop(r0, r1, c0, c1)
    vis = visibility(sub, mission["adversary"])
    image = render_visibility(sub, vis)
    x0, x1, y0, y1 = sub.grid.extent
    contexts = list(mission["contexts"])
    fig, axes = plt.subplots(
        1, len(contexts), figsize=(5 * len(contexts), 5.3), constrained_layout=True
    )
    for ax, context in zip(np.atleast_1d(axes), contexts, strict=True):
        ax.imshow(image, extent=(x0, x1, y0, y1), origin="upper", interpolation="nearest")
        for model in ("true", "pbirl", "ioc"):
            pts = mission["paths"].get(f"{context}/{model}")
            if pts is None:
                continue
            p = np.asarray(pts)
            row = mission["contexts"][context][model]
            label = f"{MODEL_LABELS[model]}: {row['length_m']:.0f} m"
            if row.get("unconcealed_fraction") is not None:
                label += f", {100 * row['unconcealed_fraction']:.0f}% seen"
            ls = "--" if model == "true" else "-"
            ax.plot(p[:, 0], p[:, 1], ls, color=MODEL_COLOURS[model], lw=2.2, label=label)
        s, g, a = mission["start"], mission["goal"], mission["adversary"]
        ax.plot(*s, "o", color="white", mec="black", ms=9)
        ax.plot(*g, "*", color="yellow", mec="black", ms=14)
        ax.plot(*a, "X", color="red", mec="black", ms=11)
        ax.set_title(f"{context}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, loc="lower left", framealpha=0.85)
    fig.suptitle(title + "  (o start, * goal, X adversary; tinted cells are in its sight)")
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------- markdown
def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _annotator_phrase(cfg: dict[str, Any]) -> str:
    if cfg.get("annotator", "thesis") == "person":
        return (
            f"a person-like annotator (k = {cfg['person_steepness']:g}, lapse "
            f'{cfg["person_lapse"]:g}, "about equal" below {100 * cfg["person_threshold"]:g} %)'
        )
    return f"the thesis's softmax expert, beta = {cfg['expert_beta']:g}"


def _learner_phrase(cfg: dict[str, Any]) -> str:
    if cfg.get("learner", "thesis") == "default":
        return (
            "the new defaults (metres features, robust relative annotator model, easy "
            "questions, group-covering candidates)"
        )
    return "the thesis's (mean shares, softmax beta 20, mutual information)"


def render_markdown(results: dict[str, Any], summary: dict[str, Any], plots: dict[str, Any]) -> str:
    cfg = results["config"]
    world = results["world"]
    n_seeds = len(results["seeds"])
    n_missions = sum(len(s["missions"]) for s in results["seeds"])
    models = [m for m in ("true", "pbirl", "ioc") if m in results["models"]]
    label = [MODEL_LABELS[m] for m in models]
    th = results["thesis"]
    pct: dict[str, Any] = {"scale": 100.0, "unit": "%"}
    md: list[str] = []
    md.append(f"# Evaluation: PbIRL vs IOC on {world.get('name') or 'the world'}\n")
    md.append(
        f"World {world['width']} x {world['height']} cells at {world['resolution']:g} m "
        f"({len(world['groups'])} feature groups). {n_seeds} seeds (a simulated expert each, "
        f"with its own hidden weights), {cfg['missions']} missions per seed ({n_missions} in all), "
        f"start and goal {cfg['mission_min_m']:g}–{cfg['mission_max_m']:g} m apart, the adversary "
        f"{cfg['adversary_min_m']:g}–{cfg['adversary_max_m']:g} m from the start. PbIRL: "
        f"{cfg['queries']} answers per affordance over {cfg['pools']} pools of {cfg['candidates']} "
        f"candidates, {_annotator_phrase(cfg)}; learner: {_learner_phrase(cfg)}. "
        f"IOC: {cfg['demonstrations']} "
        f"demonstrations of about {cfg['demo_seconds']:g} s per affordance at "
        f"{cfg['driver_speed']:g} m/s, driver noise {cfg['driver_noise']:g}. Every path is scored "
        f"on the costmap of the *true* weights. Figures are the mean ± standard deviation over "
        f"seeds of the per-seed mean over missions. Run time {results['seconds'] / 60:.1f} min.\n"
    )
    if cfg.get("annotator", "thesis") == "person":
        md.append(
            "The person-like annotator judges a path by its total cost on their own costs per "
            "metre (traversability: the thesis costmap of their hidden weights; concealment: a "
            "metre in the adversary's sight costs ten hidden ones, whatever hides it, relief "
            "included: the metres in sight count, the length breaks near ties), without the "
            "robot's inflation, with a logistic choice on the relative cost difference, random "
            'clicks and "about equal" below a just-noticeable difference. Their costmap holds '
            "the same weights within its cost ratio (a metre in sight three hidden ones): the IOC "
            "driver drives on it, IOC fits the same path-integral (metres) features, and every "
            "path is scored on it. IOC demonstrations for "
            "concealment are driven in sight of one adversary, as the thesis's were in one session.\n"
        )
    else:
        md.append(
            "The simulated expert judges a path by its terrain and by its length, as the true "
            "costmap does; the thesis's PbIRL features (mean terrain shares) see only the terrain, "
            "the length feature adds the rest (see its section), and path-integral (metres) "
            "features hold the length themselves. IOC demonstrations for concealment "
            "are driven in sight of one adversary, as the thesis's were in one session.\n"
        )
    md.append(
        "The thesis's own figures are single runs from one start position in the Unity world, "
        "with a human expert; they are quoted for reference, not as a like-for-like comparison.\n"
    )

    def row_for(context: str, metric: str, **fmt: Any) -> list[str]:
        return [_spread(summary[context][m][metric], **fmt) for m in models]

    md.append("## Table 5.1 / 5.2 — traverse (a_T = 1, a_C = 0)\n")
    md.append(
        _table(
            ["metric", *label],
            [
                ["distance (m)", *row_for("traverse", "length_m")],
                [
                    "failures (no path / through obstacle)",
                    *row_for("traverse", "failure_rate", **pct),
                ],
                ["regret vs true plan", *row_for("traverse", "regret", **pct)],
                ["unconcealed (for comparison)", *row_for("traverse", "unconcealed", **pct)],
            ],
        )
    )
    t51 = th["table_5_1_distance_m"]
    t52 = th["table_5_2_collisions"]
    md.append(
        "\nThesis (Tables 5.1, 5.2; mean of 3 runs per goal): distance IOC "
        + ", ".join(f"{v['ioc']} m" for v in t51.values())
        + " vs PbIRL "
        + ", ".join(f"{v['pbirl']} m" for v in t51.values())
        + "; collisions IOC "
        + ", ".join(f"{100 * v['ioc']:.1f}%" for v in t52.values())
        + " vs PbIRL "
        + ", ".join(f"{100 * v['pbirl']:.2f}%" for v in t52.values())
        + " (collisions there came from the local planner, which is not modelled here).\n"
    )
    md.append("## Table 5.3 — conceal (a_T = 0, a_C = 1)\n")
    md.append(
        _table(
            ["metric", *label],
            [
                ["unconcealed fraction", *row_for("conceal", "unconcealed", **pct)],
                ["distance (m)", *row_for("conceal", "length_m")],
                ["regret vs true plan", *row_for("conceal", "regret", **pct)],
            ],
        )
    )
    t53 = th["table_5_3_unconcealed"]
    md.append(
        "\nThesis (Table 5.3): unconcealed IOC "
        + " and ".join(f"{100 * v['ioc']:.1f}%" for v in t53.values())
        + " vs PbIRL "
        + " and ".join(f"{100 * v['pbirl']:.2f}%" for v in t53.values())
        + ".\n"
    )
    md.append("## Table 5.4 — balance (a_T = 0.5, a_C = 0.5)\n")
    md.append(
        _table(
            ["metric", *label],
            [
                ["distance (m)", *row_for("balance", "length_m")],
                ["unconcealed fraction", *row_for("balance", "unconcealed", **pct)],
                ["regret vs true plan", *row_for("balance", "regret", **pct)],
            ],
        )
    )
    t54 = th["table_5_4_balanced_mean"]
    md.append(
        f"\nThesis (Table 5.4, mean of 5 missions): IOC {t54['ioc']['distance_m']} m / "
        f"{100 * t54['ioc']['unconcealed']:.2f}% unconcealed vs PbIRL "
        f"{t54['pbirl']['distance_m']} m / {100 * t54['pbirl']['unconcealed']:.2f}%.\n"
    )

    md.append("## Regret against the true-weight plan\n")
    md.append(
        "Regret is the true cost of a model's path over the true optimum's, minus one "
        "(0% = as good as knowing the weights). Modified Hausdorff distance to the true plan in "
        "metres beside it.\n"
    )
    md.append(
        _table(
            [
                "context",
                *(f"{lab} regret" for lab in label[1:]),
                *(f"{lab} MHD (m)" for lab in label[1:]),
            ],
            [
                [
                    c,
                    *(_spread(summary[c][m]["regret"], **pct) for m in models[1:]),
                    *(_spread(summary[c][m]["mhd_to_true_m"]) for m in models[1:]),
                ]
                for c in ("traverse", "conceal", "balance")
            ],
        )
    )
    md.append("\n## Alignment with the true weights\n")
    md.append(
        "Cosine of learned and true weights (mean-centred for traversability). Concealment "
        "costs depend only on the min-max normalised weights, which IOC recovers (its "
        "per-metre reward is affine in them) but which differ in direction from the raw ones; "
        "the second row compares normalised weights, the costmap's view.\n"
    )
    al = summary["alignment"]
    rows = []
    for key, name in (("alignment", "raw"), ("normalised_alignment", "normalised")):
        for mode in ("traversability", "concealment"):
            rows.append(
                [
                    f"{mode} ({name})",
                    *(_spread(al[key][m][mode], digits=3) for m in ("pbirl", "ioc")),
                ]
            )
    md.append(_table(["weights", "PbIRL", "IOC"], rows))
    md.append(f"\n![alignment curves]({plots['alignment']})\n")

    md.append("## Human effort\n")
    seeds = results["seeds"]
    answers = [
        sum(s["pbirl"][m]["answers"] for m in ("traversability", "concealment")) for s in seeds
    ]
    demos = [
        sum(s["ioc"][m]["demonstrations"] for m in ("traversability", "concealment")) for s in seeds
    ]
    secs = [
        sum(s["ioc"][m]["demo_seconds"] for m in ("traversability", "concealment")) for s in seeds
    ]
    md.append(
        _table(
            ["", "PbIRL", "IOC", "thesis PbIRL", "thesis IOC"],
            [
                [
                    "interactions",
                    f"{_spread(answers, digits=0)} answers",
                    f"{_spread(demos, digits=0)} demonstrations",
                    f"{th['effort']['pbirl_interactions']} answers",
                    f"{th['effort']['ioc_demonstrations']} demonstrations",
                ],
                [
                    "driving time",
                    "none (no robot moved)",
                    f"{_spread(secs, digits=0)} s",
                    "none",
                    f"{th['effort']['ioc_demonstrations'] * th['effort']['ioc_demo_seconds']} s",
                ],
            ],
        )
    )
    md.append(
        "\nAn answer's time depends on the page and the person; the labelling page records it "
        "per answer. A demonstration needs the robot, or a simulator, and a driver.\n"
    )

    if "pbirl_length" in results["models"]:
        md.append("## Effect of the length feature (PbIRL, traverse)\n")
        md.append(
            "Mean cell features cannot tell a short path from a long one over the same terrain; "
            "the length feature lets the expert's answers say so.\n"
        )
        al_len = [s["alignment"]["pbirl_length"]["traversability"] for s in seeds]
        al_no = [s["alignment"]["pbirl"]["traversability"] for s in seeds]
        md.append(
            _table(
                ["", "PbIRL", "PbIRL + length"],
                [
                    [
                        "alignment (traversability)",
                        _spread(al_no, digits=3),
                        _spread(al_len, digits=3),
                    ],
                    [
                        "distance (m)",
                        *(
                            _spread(summary["traverse"][m]["length_m"])
                            for m in ("pbirl", "pbirl_length")
                        ),
                    ],
                    [
                        "regret",
                        *(
                            _spread(summary["traverse"][m]["regret"], **pct)
                            for m in ("pbirl", "pbirl_length")
                        ),
                    ],
                ],
            )  # fmt: skip
        )
        md.append("")
    if summary["inflation"] and any(v["touch_rate_without"] for v in summary["inflation"].values()):
        md.append("## Effect of the inflation layer (traverse)\n")
        md.append(
            "Each traverse mission planned with and without the inflation layer: the share of "
            "missions whose path passes closer to an obstacle than the Warthog's circumscribed "
            "radius (1.03 m, where some heading collides: the thesis's stuck robot), and the mean "
            "least clearance (cell centre to obstacle cell centre).\n"
        )
        infl = summary["inflation"]
        md.append(
            _table(
                [
                    "model",
                    "touches without inflation",
                    "touches with",
                    "clearance without (m)",
                    "clearance with (m)",
                ],
                [
                    [
                        MODEL_LABELS[m],
                        _spread(infl[m]["touch_rate_without"], **pct),
                        _spread(infl[m]["touch_rate_with"], **pct),
                        _spread(infl[m]["clearance_without_m"], digits=2),
                        _spread(infl[m]["clearance_with_m"], digits=2),
                    ]
                    for m in models
                ],
            )  # fmt: skip
        )
        md.append("")
    if summary.get("execution"):
        md.extend(_execution_section(summary["execution"], th))
    if plots.get("missions"):
        md.append("## Paths\n")
        md.append(
            "The first missions of seed 0: true weights dashed white, PbIRL blue, IOC red, in "
            "each context; the legend gives each path's length and the share of it in sight.\n"
        )
        for p in plots["missions"]:
            md.append(f"![mission]({p})\n")
    md.append("## Weights\n")
    names = list(world["groups"])
    s0 = seeds[0] if seeds else None
    if s0 is not None:
        rows = []
        for mode in ("traversability", "concealment"):
            rows.append([f"true {mode}", *(f"{v:+.2f}" for v in s0["true_weights"][mode])])
            rows.append([f"PbIRL {mode}", *(f"{v:+.2f}" for v in s0["pbirl"][mode]["weights"])])
            rows.append([f"IOC {mode}", *(f"{v:+.2f}" for v in s0["ioc"][mode]["weights"])])
        md.append("Seed 0 (unit norm; IOC's mean-centred for traversability):\n")
        md.append(_table(["", *names], rows))
    md.append("\nAll numbers are in `results.json` beside this report.\n")
    return "\n".join(md) + "\n"


def _execution_section(execution: dict[str, Any], thesis: dict[str, Any]) -> list[str]:
    """The path-following table (the thesis's Table 5.2 collisions, per context and model)."""
    pct: dict[str, Any] = {"scale": 100.0, "unit": "%"}
    t52 = thesis["table_5_2_collisions"]
    md = ["## Path following — collisions (Table 5.2)\n"]
    md.append(
        "Every model's path in every context, planned with the inflation layer and without it, "
        "driven by the Warthog's footprint (1.52 m x 1.38 m) with a pure-pursuit controller "
        "(at most 1.5 m/s and 1 rad/s; `backend/planning/execution.py`): the share of missions "
        "in which the robot arrives (a mission with no plan does not), the share of the runs in "
        "which its footprint touched a lethal cell or entered a keep-out zone, collisions and "
        "keep-out entries per run (there are no zones in these missions), the mean and the "
        "worst least clearance between the footprint and an obstacle (a run that came no nearer "
        "than 3 m to one counts as 3 m), and the mean time of the runs that arrived. The "
        "thesis's collisions (Table 5.2, traverse: IOC "
        + " and ".join(f"{100 * v['ioc']:.1f}%" for v in t52.values())
        + ", PbIRL "
        + " and ".join(f"{100 * v['pbirl']:.2f}%" for v in t52.values())
        + " of runs for its two goals) came from the local planner of its Unity missions.\n"
    )
    rows = []
    for context, by_model in execution.items():
        for model, sides in by_model.items():
            for side in ("without", "with"):
                e = sides[side]
                rows.append(
                    [
                        context,
                        MODEL_LABELS.get(model, model),
                        side,
                        _spread(e["completed"], **pct),
                        _spread(e["collided"], **pct),
                        _spread(e["collisions"], digits=2),
                        _spread(e["keepout_entries"], digits=2),
                        _spread(e["clearance_m"], digits=2),
                        _spread(e["least_clearance_m"], digits=2),
                        _spread(e["time_s"]),
                    ]
                )
    md.append(
        _table(
            [
                "context",
                "model",
                "inflation",
                "arrived",
                "collided",
                "collisions / run",
                "keep-out entries / run",
                "clearance (m)",
                "least clearance (m)",
                "time (s)",
            ],
            rows,
        )  # fmt: skip
    )
    md.append("")
    return md


def write_report(
    results: dict[str, Any], out_dir: str | Path, world: World | None = None
) -> dict[str, Path]:
    """Write ``report.md``, ``results.json`` and the PNG plots into ``out_dir``; their paths.

    Path plots need the ``world`` the results were computed on.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarise(results)
    written: dict[str, Path] = {}
    written["alignment"] = plot_alignment(results, out / "alignment.png")
    mission_plots: list[str] = []
    if world is not None and results["seeds"]:
        n = int(results["config"].get("path_plots", 0))
        for k, mission in enumerate(results["seeds"][0]["missions"][:n]):
            p = plot_mission(
                world, mission, out / f"paths_mission_{k + 1}.png", f"Mission {k + 1} (seed 0)"
            )
            mission_plots.append(p.name)
            written[f"mission_{k + 1}"] = p
    md = render_markdown(
        results, summary, {"alignment": "alignment.png", "missions": mission_plots}
    )
    (out / "report.md").write_text(md)
    written["report"] = out / "report.md"
    payload = {**results, "summary": summary}
    (out / "results.json").write_text(json.dumps(payload, indent=1, allow_nan=False, default=float))
    written["results"] = out / "results.json"
    return written


def render_overview(runs: dict[str, dict[str, Any]], links: dict[str, str]) -> str:
    """The overview page of several runs (one per annotator): PbIRL against IOC in every context."""
    md = ["# Evaluation: PbIRL vs IOC, with the thesis's expert and with a person-like annotator\n"]
    first = next(iter(runs.values()))
    world = first["world"]
    md.append(
        f"World {world.get('name') or ''} ({world['width']} x {world['height']} cells at "
        f"{world['resolution']:g} m). Each run trains PbIRL and IOC with the same simulated "
        "annotators and scores every planned path on the annotators' own costmaps. Mean ± standard deviation over seeds of the per-seed mean over missions; the "
        "full tables are in each run's report.\n"
    )
    rows = []
    for name, results in runs.items():
        summary = summarise(results)
        # The thesis's learner is compared with the length feature its expert's answers need.
        pbirl = "pbirl_length" if "pbirl_length" in results["models"] else "pbirl"
        who = (
            _annotator_phrase(results["config"])
            + "; PbIRL: "
            + _learner_phrase(results["config"])
            + (" + the length ratio" if pbirl == "pbirl_length" else "")
        )
        pct: dict[str, Any] = {"scale": 100.0, "unit": "%"}
        for context, metrics in (
            ("traverse", (("regret", "regret", pct), ("distance (m)", "length_m", {}))),
            ("conceal", (("unconcealed", "unconcealed", pct), ("regret", "regret", pct))),
            ("balance", (("regret", "regret", pct), ("unconcealed", "unconcealed", pct))),
        ):
            for label, key, fmt in metrics:
                p = summary[context][pbirl][key]
                i = summary[context]["ioc"][key]
                better = "—"  # distance is not what a context optimises
                if key != "length_m":
                    better = "yes" if p and i and np.mean(p) <= np.mean(i) + 1e-12 else "no"
                rows.append(
                    [
                        f"[{who}]({links[name]})",
                        context,
                        label,
                        _spread(p, **fmt),
                        _spread(i, **fmt),
                        better,
                    ]
                )
    md.append(
        _table(["annotator", "context", "metric", "PbIRL", "IOC", "PbIRL at least as good"], rows)
    )
    th = first["thesis"]
    md.append(
        "\nThe thesis's own figures (one human expert, Unity world; single runs): traverse distance "
        f"IOC {th['table_5_1_distance_m']['goal (-50, -20.18)']['ioc']:g} m vs PbIRL "
        f"{th['table_5_1_distance_m']['goal (-50, -20.18)']['pbirl']:g} m (Table 5.1, far goal); "
        f"unconcealed IOC {100 * th['table_5_3_unconcealed']['goal (-50, -20.18)']['ioc']:.1f} % vs "
        f"PbIRL {100 * th['table_5_3_unconcealed']['goal (-50, -20.18)']['pbirl']:.1f} % (Table 5.3); "
        f"balanced IOC {th['table_5_4_balanced_mean']['ioc']['distance_m']:g} m / "
        f"{100 * th['table_5_4_balanced_mean']['ioc']['unconcealed']:.1f} % vs PbIRL "
        f"{th['table_5_4_balanced_mean']['pbirl']['distance_m']:g} m / "
        f"{100 * th['table_5_4_balanced_mean']['pbirl']['unconcealed']:.1f} % (Table 5.4).\n"
    )
    return "\n".join(md) + "\n"
