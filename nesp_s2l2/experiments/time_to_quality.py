"""Quality against wall time: score a run's time snapshots, find when a curve reaches a PSNR.

A run trained with ``train.snapshot_seconds`` holds its model at those training times
(:mod:`nesp_s2l2.train.snapshots`). :func:`score_snapshots` renders the eval split with each
(the same :func:`nesp_s2l2.eval.views.evaluate_views` as ``metrics.json``) and caches the
curve in ``<run_dir>/snapshots/scores.json``; :func:`time_to_reach` reads the first time a
curve reaches a PSNR (linear between snapshots); :func:`mean_curve` averages seeds.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.data.types import PolarDataset
from nesp_s2l2.eval.views import evaluate_views
from nesp_s2l2.experiments.seam_seeds import seam_holds
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.io.atomic import write_json_atomic
from nesp_s2l2.train.checkpoints import load_checkpoint
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import load_trained_model
from nesp_s2l2.train.snapshots import snapshot_dir, snapshot_paths, step_snapshot_paths

__all__ = [
    "CURVE_KEYS",
    "score_snapshots",
    "final_point",
    "full_curve",
    "time_to_reach",
    "mean_curve",
]

# What each point of a curve holds: the training clock (s), the step and the eval metrics.
CURVE_KEYS = (
    "elapsed",
    "step",
    "s0_psnr",
    "stokes_psnr",
    "jump_score",
    "jump_excess",
    "band_rmse",
    "outside_rmse",
    "seam_limit_rmse",
    "seam_limit_excess",
    "seam_limit_jump",
    "s1_rmse",
    "s2_rmse",
    "s0_psnr_object",
    "aolp_error_object_deg",
    "aolp_error_reference_deg",
)


def score_snapshots(
    run_dir: str | os.PathLike,
    dataset: PolarDataset,
    device: str | None = "cpu",
    progress=None,
    by: str = "time",
    views: Sequence[str] | None = None,
    seconds: Sequence[float] | None = None,
) -> list[dict]:
    """The run's quality curve: one point per snapshot, earliest first, each with
    :data:`CURVE_KEYS` (the eval split of the run's config, all its views or ``views``).
    Cached in ``snapshots/scores.json`` (``step_scores.json`` for step snapshots; a
    selection of views or times in a file of its own; rescored when the snapshot files
    change).

    Args:
        dataset: the run's dataset (its ``data.eval_split`` views are rendered).
        progress: optional callable ``progress(done, total)`` after each snapshot.
        by: ``"time"``: the snapshots of ``train.snapshot_seconds``; ``"step"``: those of
            ``train.snapshot_steps``.
        views: names of the eval-split views to score (None: all of them).
        seconds: only the time snapshots at these nominal times (``t<seconds>.pt``; None:
            every snapshot).
    """
    run_dir = Path(run_dir)
    if by not in ("time", "step"):
        raise ValueError(f"by: expected 'time' or 'step', got {by!r}")
    if seconds is not None and by != "time":
        raise ValueError("seconds: selects time snapshots only (by='time')")
    paths = snapshot_paths(run_dir) if by == "time" else step_snapshot_paths(run_dir)
    if seconds is not None:
        wanted = {float(t) for t in seconds}
        paths = [p for p in paths if float(p.stem[1:]) in wanted]
    if not paths:
        key = "snapshot_seconds" if by == "time" else "snapshot_steps"
        chosen = "" if seconds is None else f" at {sorted(float(t) for t in seconds)} s"
        raise ValueError(f"{run_dir}: no {by} snapshots{chosen} (train with train.{key})")
    stamp = [[p.name, p.stat().st_size, p.stat().st_mtime_ns] for p in paths]
    name = "scores" if by == "time" else "step_scores"
    selection = None
    if views is not None or seconds is not None:
        selection = {
            "views": None if views is None else list(views),
            "seconds": None if seconds is None else sorted(float(t) for t in seconds),
        }
        tag = hashlib.sha1(json.dumps(selection, sort_keys=True).encode()).hexdigest()[:10]
        name = f"{name}_{tag}"
    cache = snapshot_dir(run_dir) / f"{name}.json"
    if cache.is_file():
        saved = json.loads(cache.read_text())
        if saved.get("files") == stamp and saved.get("selection") == selection:
            return saved["curve"]
    config, model = load_trained_model(run_dir, device)
    split = dataset.splits.get(config.data.eval_split) or []
    if not split:
        raise ValueError(f"data.eval_split = {config.data.eval_split!r}: no views to evaluate")
    if views is None:
        views = split
    else:
        by_name = {v.name: v for v in split}
        missing = [n for n in views if n not in by_name]
        if missing:
            raise ValueError(
                f"views: {missing} are not in the eval split {config.data.eval_split!r} "
                f"(it holds {sorted(by_name)})"
            )
        views = [by_name[n] for n in views]
    curve = []
    for i, path in enumerate(paths):
        state = load_checkpoint(path, map_location=next(model.parameters()).device)
        model.load_state_dict(state["model"])
        with torch.no_grad():
            m = evaluate_views(model, views, config.eval.chunk, config.eval.band_degrees, device)
        point = {"elapsed": float(state["elapsed"]), "step": int(state["step"])}
        point.update({k: None if m.get(k) is None else float(m[k]) for k in CURVE_KEYS[2:]})
        curve.append(point)
        if progress is not None:
            progress(i + 1, len(paths))
    write_json_atomic(cache, {"files": stamp, "selection": selection, "curve": curve})
    return curve


def time_to_reach(curve: list[dict], psnr: float, key: str = "s0_psnr") -> float | None:
    """The first training time (s) at which ``curve`` reaches ``psnr`` (linear between the
    two snapshots around the crossing; the first snapshot's time when it is already there);
    None when it never does."""
    prev = None
    for point in curve:
        if point[key] >= psnr:
            if prev is None:
                return point["elapsed"]
            t0, p0, t1, p1 = prev["elapsed"], prev[key], point["elapsed"], point[key]
            return t0 + (t1 - t0) * (psnr - p0) / (p1 - p0)
        prev = point
    return None


def mean_curve(curves: list[list[dict]], key: str = "s0_psnr") -> dict[str, np.ndarray]:
    """Seeds' curves averaged on their common snapshot times: ``elapsed`` (the mean clock of
    each snapshot), ``mean`` and ``std`` of ``key`` ``(T,)``, T the fewest snapshots of any."""
    n = min(len(c) for c in curves)
    t = np.array([[c[i]["elapsed"] for i in range(n)] for c in curves])
    v = np.array([[c[i][key] for i in range(n)] for c in curves])
    return {"elapsed": t.mean(0), "mean": v.mean(0), "std": v.std(0)}


# ---------------------------------------------------------------- the study
# Snapshot times: dense at first (the peer's whole budget is reached by the demo within
# seconds), then every 15 s. The peer's evaluations cost about a minute each on the CPU, so
# it has two besides its final metrics.
DEMO_SNAPSHOTS = [0.5, 1, 1.5, 2, 3, 4, 5, 7, 10, 15, 20, 30, 45, 60, 75, 90, 120, 150, 200, 250]
PEER_SNAPSHOTS = [30, 100]
DEMO_CONFIG = "configs/experiments/demo.yaml"
PEER_CONFIG = "configs/experiments/nespof_like.yaml"
# Both the demo's and the peer's runs: no checkpoints but the last, no bare-MLP probe, so the
# training clock is the wall time of training (one CPU thread each, two runs side by side).
STUDY_OVERRIDES = ["train.threads=1", "train.checkpoint_every=0", "train.bare_mlp_every=0"]
# The demo's runs here train to a time budget, as the demo did before its step budget: 120 s
# per head (the lr schedule over the time), capped at 8000 steps.
DEMO_TIME_BUDGET = ["train.max_seconds=120", "train.steps=8000"]


def plan_study(
    out: str | os.PathLike,
    seeds: list[int],
    demo_config: str = DEMO_CONFIG,
    peer_config: str | None = PEER_CONFIG,
    overrides: list[str] | None = None,
) -> list:
    """The runs of the time-to-quality study, in the order they train two at a time: per seed
    the S2L2 and Duff heads of ``demo_config`` side by side; then the peer (``peer_config``,
    seed 0) beside the S2L2 seed-0 run at the peer's budget (``train.max_seconds``), so the
    ratio of their times comes from one run and the chart shows S2L2 past the default
    budget. ``overrides`` apply to every run (e.g. ``data.root=...``)."""
    out = Path(out)
    common = [*STUDY_OVERRIDES, *(overrides or [])]
    demo_snaps = f"train.snapshot_seconds={DEMO_SNAPSHOTS}"
    runs = []
    for seed in seeds:
        for head in ("s2l2", "duff"):
            ov = [*DEMO_TIME_BUDGET, *common, demo_snaps, f"model.head={head}"]
            ov.append(f"train.seed={seed}")
            ov.append(f"name=ttq_{head}_seed{seed}")
            runs.append(
                PlannedRun(f"{head}_seed{seed}", demo_config, out / f"{head}_seed{seed}", ov)
            )
    if peer_config is not None:
        ov = [*common, f"train.snapshot_seconds={PEER_SNAPSHOTS}", "train.seed=0", "name=ttq_peer"]
        runs.append(PlannedRun("peer", peer_config, out / "peer", ov))
        budget = load_config(peer_config, list(overrides or [])).train.max_seconds
        ov = [*DEMO_TIME_BUDGET, *common, demo_snaps, "model.head=s2l2", "train.seed=0"]
        ov.append("name=ttq_s2l2_beside_peer")
        ov.append(f"train.max_seconds={budget}")
        runs.append(PlannedRun("s2l2_beside_peer", demo_config, out / "s2l2_beside_peer", ov))
    return runs


def final_point(run_dir: str | os.PathLike) -> dict:
    """The run's final metrics (``metrics.json``: its whole eval split at the end of its
    budget) as a curve point (:data:`CURVE_KEYS`)."""
    m = json.loads((Path(run_dir) / "metrics.json").read_text())
    point = {"elapsed": float(m["train_seconds"]), "step": int(m["steps"])}
    point.update({k: m.get(k) for k in CURVE_KEYS[2:]})
    return point


def full_curve(
    run_dir: str | os.PathLike,
    dataset: PolarDataset,
    device: str | None = "cpu",
    by: str = "time",
) -> list[dict]:
    """The run's snapshots' curve (:func:`score_snapshots`, ``by`` time or step) ended by
    its final metrics (``metrics.json``, at the end of its budget)."""
    run_dir = Path(run_dir)
    curve = list(score_snapshots(run_dir, dataset, device, by=by))
    final = final_point(run_dir)
    if not curve or curve[-1]["step"] < final["step"]:
        curve.append(final)
    return curve


def summarize(curves: dict[str, list[dict]], seeds: list[int], target_db: float = 30.0) -> dict:
    """The study's numbers from its runs' curves (``{run name: curve}``, names as
    :func:`plan_study`): per head the final metrics of each seed with their mean ± std,
    the time each S2L2 seed first reaches ``target_db``, the seam criteria per seed, and,
    with a peer, its final PSNR and the time the S2L2 run beside it took to reach it."""
    out: dict = {"seeds": seeds, "target_db": target_db, "heads": {}}
    for head in ("s2l2", "duff"):
        finals = [curves[f"{head}_seed{s}"][-1] for s in seeds]
        values = {k: [f[k] for f in finals] for k in ("s0_psnr", "jump_score", "jump_excess")}
        out["heads"][head] = {
            "final": finals,
            "mean": {k: float(np.mean(v)) for k, v in values.items() if None not in v},
            "std": {k: float(np.std(v)) for k, v in values.items() if None not in v},
        }
    out["s2l2_time_to_target"] = [time_to_reach(curves[f"s2l2_seed{s}"], target_db) for s in seeds]
    out["seam_holds"] = [
        seam_holds({"s2l2": curves[f"s2l2_seed{s}"][-1], "duff": curves[f"duff_seed{s}"][-1]})
        for s in seeds
    ]
    if "peer" in curves:
        peer = curves["peer"][-1]
        beside = curves["s2l2_beside_peer"]
        ours = time_to_reach(beside, peer["s0_psnr"])
        out["peer"] = {
            "final": peer,
            "s2l2_time_to_peer_final": ours,
            "ratio": None if not ours else peer["elapsed"] / ours,
            # S2L2 already past it at its first snapshot: the time is an upper bound and the
            # ratio a lower bound
            "bound": bool(beside[0]["s0_psnr"] >= peer["s0_psnr"]),
        }
    return out


def chart(curves: dict[str, list[dict]], summary: dict, path: str | os.PathLike) -> Path:
    """s0 PSNR against training seconds (log axis): S2L2 and Duff mean ± std over the
    summary's seeds, the peer's curve, and the time the S2L2 run beside the peer reached its
    final PSNR (``summary``: :func:`summarize` of ``curves``)."""
    seeds = summary["seeds"]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nesp_s2l2.io.atomic import save_figure_atomic

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for head, colour, label in (("s2l2", "tab:blue", "S2L2"), ("duff", "tab:red", "Duff")):
        m = mean_curve([curves[f"{head}_seed{s}"] for s in seeds])
        ax.plot(
            m["elapsed"],
            m["mean"],
            "-o",
            ms=3,
            color=colour,
            label=f"{label} (demo, {len(seeds)} seeds)",
        )
        ax.fill_between(
            m["elapsed"], m["mean"] - m["std"], m["mean"] + m["std"], color=colour, alpha=0.25
        )
    if "s2l2_beside_peer" in curves:
        longer = curves["s2l2_beside_peer"]
        ax.plot(
            [p["elapsed"] for p in longer],
            [p["s0_psnr"] for p in longer],
            "--",
            color="tab:blue",
            lw=0.9,
            label="S2L2, a longer run (seed 0, beside the peer)",
        )
    if "peer" in curves:
        peer = curves["peer"]
        t = [p["elapsed"] for p in peer]
        ax.plot(
            t,
            [p["s0_psnr"] for p in peer],
            "-s",
            ms=5,
            lw=1.6,
            color="k",
            label="NeSpoF-like (Duff, 8×256, 192 samples)",
        )
        final = peer[-1]["s0_psnr"]
        ax.axhline(final, ls=":", color="k", lw=0.8)
        ours, bound = summary["peer"]["s2l2_time_to_peer_final"], summary["peer"]["bound"]
        if ours:
            ax.plot([ours], [final], "*", ms=11, color="tab:blue")
            ax.annotate(
                f"S2L2 is past it {'by' if bound else 'at'} {ours:.1f} s: "
                f"{'≥ ' if bound else ''}{summary['peer']['ratio']:.0f}× sooner",
                (ours, final),
                xytext=(6, -14),
                textcoords="offset points",
                fontsize=8,
            )
    ax.axhline(30.0, ls="--", color="k", lw=0.6)
    ax.set_xscale("log")
    ax.set_xlabel("training time (s, one CPU thread per run, two runs side by side)")
    ax.set_ylabel("s0 PSNR on the test views (dB)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)


def _fmt(v, spec: str = ".2f") -> str:
    return "—" if v is None else format(v, spec)


def summary_markdown(summary: dict) -> str:
    """The study's tables: per seed and head the final s0 PSNR, J, Jex and steps, mean ± std,
    the time to the target, the seam criteria, and the peer's time-to-quality ratio."""
    seeds = summary["seeds"]
    lines = [
        "| seed | S2L2 s0 PSNR | S2L2 Jex | S2L2 steps | Duff s0 PSNR | Duff J | Duff Jex "
        f"| Duff steps | S2L2 at {summary['target_db']:g} dB | seam |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    s2l2, duff = summary["heads"]["s2l2"], summary["heads"]["duff"]
    for i, seed in enumerate(seeds):
        a, b = s2l2["final"][i], duff["final"][i]
        t = summary["s2l2_time_to_target"][i]
        lines.append(
            f"| {seed} | {_fmt(a['s0_psnr'])} dB | {_fmt(a['jump_excess'], '.3f')} | {a['step']} "
            f"| {_fmt(b['s0_psnr'])} dB | {_fmt(b['jump_score'])} "
            f"| {_fmt(b['jump_excess'], '.3f')} "
            f"| {b['step']} | {_fmt(t, '.1f')} s | {'yes' if summary['seam_holds'][i] else 'NO'} |"
        )

    def pm(head: dict, key: str, spec: str = ".2f") -> str:
        return f"{_fmt(head['mean'].get(key), spec)} ± {_fmt(head['std'].get(key), spec)}"

    lines.append(
        f"| mean ± std | {pm(s2l2, 's0_psnr')} dB | {pm(s2l2, 'jump_excess', '.3f')} | "
        f"| {pm(duff, 's0_psnr')} dB | {pm(duff, 'jump_score')} | {pm(duff, 'jump_excess', '.3f')} "
        "| | | |"
    )
    peer = summary.get("peer")
    if peer:
        lines += [
            "",
            "| NeSpoF-like | training time | steps | s0 PSNR | S2L2 beside it reaches that PSNR in "
            "| ratio |",
            "|---|---|---|---|---|---|",
            f"| seed 0 | {peer['final']['elapsed']:.0f} s | {peer['final']['step']} "
            f"| {_fmt(peer['final']['s0_psnr'])} dB "
            f"| {'≤ ' if peer.get('bound') else ''}{_fmt(peer['s2l2_time_to_peer_final'])} s "
            f"| {'≥ ' if peer.get('bound') else ''}{_fmt(peer['ratio'], '.0f')}× |",
        ]
    return "\n".join(lines) + "\n"


def run_time_to_quality(
    out: str | os.PathLike,
    seeds: list[int],
    peer: bool = True,
    jobs: int = 2,
    retrain: bool = False,
    progress: bool = True,
    overrides: list[str] | None = None,
    figure: str | os.PathLike | None = None,
) -> dict:
    """Train (or reuse) the study's runs (:func:`plan_study`), score their snapshots, write
    ``<out>/time_to_quality.json``, ``.md`` and ``.png`` (and ``figure`` when given)."""
    from tqdm import tqdm

    from nesp_s2l2.data.prepare import prepare_dataset
    from nesp_s2l2.io.atomic import write_text_atomic

    out = Path(out)
    runs = plan_study(out, seeds, peer_config=PEER_CONFIG if peer else None, overrides=overrides)
    dataset = prepare_dataset(load_config(runs[0].config, list(runs[0].overrides)).data)
    run_study(runs, jobs, progress, retrain, announce="time-to-quality")
    curves = {}
    for run in tqdm(runs, desc="score snapshots", unit="run", disable=not progress):
        curves[run.name] = full_curve(run.run_dir, dataset)
    summary = summarize(curves, seeds)
    summary["curves"] = curves
    write_json_atomic(out / "time_to_quality.json", summary)
    write_text_atomic(out / "time_to_quality.md", summary_markdown(summary))
    chart(curves, summary, out / "time_to_quality.png")
    if figure:
        chart(curves, summary, figure)
    return summary
