"""Speed-against-accuracy sweeps: a YAML spec → trained points → ``results.csv`` + chart.

A sweep spec (``configs/sweeps/<name>.yaml``) names a base experiment config, the heads, the
scenes and a grid of experiment-config values; every combination head × scene × grid point ×
seed is one *point*, trained with :class:`nesp_s2l2.train.trainer.Trainer` on the base config
plus the point's ``key.sub=value`` overrides (the same syntax as ``nesp-train``). Spec keys::

    name: tiny                         # label of the sweep
    base_config: configs/experiments/demo.yaml
    heads: [s2l2, duff]                # polarimetric heads to compare
    overrides: [train.bare_mlp_seconds=0]   # applied to every point (before the grid)
    scenes:                            # scene name → where its data comes from
      analytic: {source: analytic, size: 24}     # nesp_s2l2.data.synthetic, no renderer
      singularity: {source: dataset, overrides: [data.root=data/singularity], heads: [s2l2]}
    grid:                              # cartesian product of experiment-config keys
      model.width: [32, 64]
      train.steps: [200]
    points:                            # extra points (mappings key → value); optional
      - {model.width: 128, heads: [s2l2], scenes: [analytic]}   # 'heads'/'scenes' restrict
    seeds: [0]                         # train.seed values
    flops_rays: 1024                   # rays of the counted training step
    select_head: s2l2                  # head the default-model rule is applied to
    select_tolerance_db: 0.2           # "within 0.2 dB s0 PSNR of the best"

Unknown keys are errors naming the key and the file (:mod:`nesp_s2l2.io.config`); every
point's experiment config is built (and so validated) before anything is trained.

Outputs in the sweep folder::

    spec.yaml                 the spec as read
    points/<id>/              run folder of each point (nesp-train layout) + point.json
    results.csv               one row per finished point (columns: RESULT_COLUMNS)
    pareto.png                s0 PSNR against training time and against counted training
                              FLOPs, one curve (its Pareto front) per head, the overall
                              front marked, the selected default starred; one row per scene
    selection.json, summary.md   the rule, the selected point per scene and head

Resumable: a point whose ``point.json`` exists is not re-run; a point interrupted during
training continues from its checkpoint.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import math
import os
import time
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from nesp_s2l2.eval.flops import count_step_flops
from nesp_s2l2.eval.pareto import pareto_front, select_within
from nesp_s2l2.fields.heads import HEAD_NAMES
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.io.config import NOT_A_KEY, ConfigError, build, config_yaml, load

__all__ = [
    "SceneSpec",
    "SweepSpec",
    "SweepPoint",
    "RESULT_COLUMNS",
    "load_sweep_spec",
    "parse_sweep_spec",
    "expand_points",
    "run_sweep",
    "read_results",
    "write_results_csv",
    "select_defaults",
    "plot_pareto",
]

SCENE_SOURCES = ("dataset", "analytic")


@dataclass
class SceneSpec:
    source: str = "dataset"  # dataset: config.data (generated if missing); analytic: synthetic
    overrides: list[str] = field(default_factory=list)  # experiment overrides for this scene
    size: int = 32  # analytic scene: image size (pixels) of its views
    heads: list[str] | None = None  # heads trained on this scene (default: the spec's heads)


@dataclass
class SweepSpec:
    name: str = "sweep"
    base_config: str = "configs/experiments/demo.yaml"
    heads: list[str] = field(default_factory=lambda: ["s2l2", "duff"])
    overrides: list[str] = field(default_factory=list)
    scenes: dict[str, SceneSpec] = field(default_factory=lambda: {"default": SceneSpec()})
    grid: dict[str, list[Any]] = field(default_factory=dict)
    points: list[dict[str, Any]] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: [0])
    flops_rays: int = 1024
    select_head: str = "s2l2"
    select_tolerance_db: float = 0.2
    source: str = field(default="<dict>", metadata=NOT_A_KEY)  # where the spec was read from

    def validate(self) -> None:
        """Checks that the field types cannot express; errors name the key and the source."""

        def bad(key: str, why: str) -> ValueError:
            return ConfigError(f"{self.source}: {key}: {why}")

        if not self.name:
            raise bad("name", "expected a non-empty string")
        if not self.heads:
            raise bad("heads", "at least one head is needed")
        for i, h in enumerate(self.heads):
            if h not in HEAD_NAMES:
                raise bad(f"heads[{i}]", f"{h!r}: expected one of {', '.join(HEAD_NAMES)}")
        if len(set(self.heads)) != len(self.heads):
            raise bad("heads", f"duplicates in {self.heads}")
        if not self.scenes:
            raise bad("scenes", "expected a non-empty mapping")
        for name, scene in self.scenes.items():
            if scene.source not in SCENE_SOURCES:
                raise bad(
                    f"scenes.{name}.source",
                    f"{scene.source!r}: expected one of {', '.join(SCENE_SOURCES)}",
                )
            for h in scene.heads or []:
                if h not in self.heads:
                    raise bad(f"scenes.{name}.heads", f"{h!r} is not in heads")
            if scene.size < 4:
                raise bad(f"scenes.{name}.size", f"expected an int >= 4, got {scene.size}")
        for key, values in self.grid.items():
            if not values:
                raise bad(f"grid.{key}", "expected a non-empty list")
            if key in ("model.head", "train.seed"):
                raise bad(f"grid.{key}", "use the 'heads' / 'seeds' keys instead")
        for i, point in enumerate(self.points):
            for key in ("heads", "scenes"):
                names = point.get(key, [])
                if not (isinstance(names, list) and all(isinstance(v, str) for v in names)):
                    raise bad(f"points[{i}].{key}", "expected a list of names")
        if not self.seeds:
            raise bad("seeds", "at least one seed is needed")
        if self.flops_rays < 1:
            raise bad("flops_rays", f"expected a positive int, got {self.flops_rays}")
        if self.select_head not in self.heads:
            raise bad("select_head", f"{self.select_head!r}: not among heads {self.heads}")
        if self.select_tolerance_db < 0:
            raise bad("select_tolerance_db", f"expected >= 0, got {self.select_tolerance_db}")


# Columns of results.csv, in order. Config values first, then measurements.
RESULT_COLUMNS = [
    "point_id",
    "scene",
    "head",
    "seed",
    "width",
    "depth",
    "pos_frequencies",
    "dir_frequencies",
    "view_width",
    "num_samples",
    "batch_rays",
    "steps",
    "max_seconds",
    "steps_done",
    "train_seconds",
    "flops_per_ray",
    "forward_flops_per_ray",
    "flops_per_sample",
    "samples_per_ray",
    "train_flops",
    "samples_per_second",
    "rays_per_second",
    "parameters",
    "s0_psnr",
    "stokes_psnr",
    "s1_rmse",
    "s2_rmse",
    "s3_rmse",
    "band_rmse",
    "outside_rmse",
    "jump_score",
    "jump_excess",
    "gt_jump_score",
    "overrides",
]


def parse_sweep_spec(values: Any, source: str = "<dict>") -> SweepSpec:
    """Validate a spec mapping into a :class:`SweepSpec` (errors name the key and source)."""
    spec = build(SweepSpec, values, source)
    spec.source = source
    spec.validate()
    return spec


def load_sweep_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep spec YAML."""
    return load(path, None, parse_sweep_spec)


@dataclass
class SweepPoint:
    """One trained configuration: ``scene``, ``head``, ``seed`` and grid ``values``."""

    scene: str
    head: str
    seed: int
    values: dict[str, Any]
    overrides: list[str]  # every override, in order: spec, scene, grid values, head, seed
    base_config: str = ""

    @property
    def point_id(self) -> str:
        """``<scene>-<head>-s<seed>-<hash>``; the hash covers the base config path and every
        override (edit the base config file itself and the old points still count)."""
        key = json.dumps({"base": self.base_config, "overrides": self.overrides}, sort_keys=True)
        digest = hashlib.sha1(key.encode()).hexdigest()[:8]
        return f"{self.scene}-{self.head}-s{self.seed}-{digest}"


def _override(key: str, value: Any) -> str:
    return f"{key}={json.dumps(value)}"  # JSON is YAML: nesp-train's override parser reads it


def expand_points(spec: SweepSpec) -> list[SweepPoint]:
    """Every head × scene × (grid product + extra points) × seed, scene-major then head."""
    keys = list(spec.grid)
    combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*spec.grid.values())]
    if not spec.grid:  # no grid: the extra points only (or the base config alone)
        combos = [] if spec.points else [{}]
    # (values, heads or None, scenes or None); grid points apply to every head and scene.
    entries: list[tuple[dict, list | None, list | None]] = [(c, None, None) for c in combos]
    for p in spec.points:
        values = {k: v for k, v in p.items() if k not in ("heads", "scenes")}
        entries.append((values, p.get("heads"), p.get("scenes")))
    points: list[SweepPoint] = []
    seen: set[str] = set()
    for scene_name, scene in spec.scenes.items():
        for head in scene.heads or spec.heads:
            for values, only_heads, only_scenes in entries:
                if only_heads is not None and head not in only_heads:
                    continue
                if only_scenes is not None and scene_name not in only_scenes:
                    continue
                for seed in spec.seeds:
                    ov = list(spec.overrides) + list(scene.overrides)
                    ov += [_override(k, v) for k, v in sorted(values.items())]
                    ov += [_override("model.head", head), _override("train.seed", seed)]
                    point = SweepPoint(scene_name, head, seed, values, ov, spec.base_config)
                    if point.point_id not in seen:
                        seen.add(point.point_id)
                        points.append(point)
    return points


def _point_config(spec: SweepSpec, point: SweepPoint):
    from nesp_s2l2.train.config import load_config

    try:
        return load_config(spec.base_config, point.overrides)
    except ValueError as exc:
        raise ValueError(f"{spec.source}: point {point.point_id}: {exc}") from exc


def _load_scene(spec: SweepSpec, name: str, config) -> Any:
    scene = spec.scenes[name]
    if scene.source == "analytic":
        from nesp_s2l2.data.synthetic import analytic_scene

        return analytic_scene(size=scene.size)
    from nesp_s2l2.train.trainer import prepare_dataset

    return prepare_dataset(config.data)


def _row(point: SweepPoint, config, metrics: dict, flops: dict) -> dict:
    m, t = config.model, config.train
    secs = float(metrics.get("train_seconds") or 0.0)
    total_samples = float(metrics.get("samples_per_second") or 0.0) * secs
    return {
        "point_id": point.point_id,
        "scene": point.scene,
        "head": point.head,
        "seed": point.seed,
        "width": m.width,
        "depth": m.depth,
        "pos_frequencies": m.pos_frequencies,
        "dir_frequencies": m.dir_frequencies,
        "view_width": m.view_width,
        "num_samples": config.sampler.num_samples,
        "batch_rays": t.batch_rays,
        "steps": t.steps,
        "max_seconds": t.max_seconds,
        "steps_done": metrics.get("steps"),
        "train_seconds": secs,
        "flops_per_ray": flops["flops_per_ray"],
        "forward_flops_per_ray": flops["forward_flops_per_ray"],
        "flops_per_sample": flops["flops_per_sample"],
        "samples_per_ray": flops["samples_per_ray"],
        # Training FLOPs: counted FLOPs per network sample × samples evaluated in training.
        "train_flops": flops["flops_per_sample"] * total_samples,
        "samples_per_second": metrics.get("samples_per_second"),
        "rays_per_second": metrics.get("rays_per_second"),
        "parameters": metrics.get("parameters"),
        "s0_psnr": metrics.get("s0_psnr"),
        "stokes_psnr": metrics.get("stokes_psnr"),
        "s1_rmse": metrics.get("s1_rmse"),
        "s2_rmse": metrics.get("s2_rmse"),
        "s3_rmse": metrics.get("s3_rmse"),
        "band_rmse": metrics.get("band_rmse"),
        "outside_rmse": metrics.get("outside_rmse"),
        "jump_score": metrics.get("jump_score"),
        "jump_excess": metrics.get("jump_excess"),
        "gt_jump_score": metrics.get("gt_jump_score"),
        "overrides": " ".join(f"{k}={v}" for k, v in sorted(point.values.items())),
    }


def run_point(spec: SweepSpec, point: SweepPoint, out: Path, dataset=None) -> dict:
    """Train one point (or resume/reuse its run), count its FLOPs, write point.json."""
    from nesp_s2l2.data.rays import split_rays
    from nesp_s2l2.train.runs import train_or_reuse

    config = _point_config(spec, point)
    run_dir = out / "points" / point.point_id
    if dataset is None:
        dataset = _load_scene(spec, point.scene, config)
    run = train_or_reuse(config, run_dir, dataset=dataset)
    rays = split_rays(dataset, config.data.train_split)
    g = torch.Generator().manual_seed(12345)
    idx = torch.randperm(len(rays), generator=g)[: spec.flops_rays]
    flops = count_step_flops(run.model, rays.index(idx))
    row = _row(point, config, run.metrics, flops)
    write_json_atomic(run_dir / "point.json", row)
    return row


def read_results(out: str | os.PathLike, points: list[SweepPoint] | None = None) -> list[dict]:
    """Rows (point.json contents) of the finished points under ``out/points`` (only those of
    ``points`` when given, in that order)."""
    root = Path(out) / "points"
    if points is not None:
        paths = [root / p.point_id / "point.json" for p in points]
    else:
        paths = sorted(root.glob("*/point.json"))
    rows = []
    for p in paths:
        if p.is_file():
            with open(p) as fh:
                rows.append(json.load(fh))
    return rows


def write_results_csv(rows: list[dict], path: str | os.PathLike) -> Path:
    """``results.csv`` with :data:`RESULT_COLUMNS` (missing values empty), atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=RESULT_COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in RESULT_COLUMNS})
    path = Path(path)
    write_text_atomic(path, buf.getvalue())
    return path


def _num(v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f


def select_defaults(
    rows: list[dict], tolerance_db: float = 0.2, cost: str = "flops_per_ray"
) -> dict[str, dict[str, dict]]:
    """Per scene and head: the cheapest point (by ``cost``) within ``tolerance_db`` of the
    best s0 PSNR (:func:`nesp_s2l2.eval.pareto.select_within`), with the best point and the
    front. Returns ``{scene: {head: {"selected", "best", "front": [point ids]}}}``."""
    out: dict[str, dict[str, dict]] = {}
    for scene in sorted({r["scene"] for r in rows}):
        out[scene] = {}
        for head in sorted({r["head"] for r in rows if r["scene"] == scene}):
            sub = [r for r in rows if r["scene"] == scene and r["head"] == head]
            c = [_num(r.get(cost)) for r in sub]
            a = [_num(r.get("s0_psnr")) for r in sub]
            front = pareto_front(c, a)
            sel = select_within(c, a, tolerance_db)
            if sel is None:
                continue
            best = max(front, key=lambda i: a[i])
            out[scene][head] = {
                "selected": sub[sel],
                "best": sub[best],
                "front": [sub[i]["point_id"] for i in front],
                "cost_key": cost,
                "tolerance_db": tolerance_db,
            }
    return out


_HEAD_STYLE = {
    "s2l2": ("tab:blue", "o"),
    "duff": ("tab:red", "s"),
    "duff_linear": ("tab:orange", "^"),
    "theta_phi": ("tab:green", "D"),
}


def plot_pareto(rows: list[dict], path: str | os.PathLike, selection: dict | None = None):
    """``pareto.png``: per scene, s0 PSNR against training seconds, against counted
    training FLOPs (log) and against counted FLOPs per ray (log; the selection rule's cost);
    each head's points and its own front (a line), the overall front (black dashed, ringed
    points), the selected default (star)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenes = sorted({r["scene"] for r in rows}) or ["(none)"]
    axes_spec = [
        ("train_seconds", "training time (s, this CPU)", False),
        ("train_flops", "training FLOPs (counted)", True),
        ("flops_per_ray", "FLOPs per ray of a training step (counted)", True),
    ]
    fig, axes = plt.subplots(len(scenes), 3, figsize=(16, 3.9 * len(scenes)), squeeze=False)
    for si, scene in enumerate(scenes):
        srows = [r for r in rows if r["scene"] == scene]
        for ai, (xkey, xlabel, logx) in enumerate(axes_spec):
            ax = axes[si][ai]
            for head in [h for h in _HEAD_STYLE if any(r["head"] == h for r in srows)]:
                color, marker = _HEAD_STYLE[head]
                hr = [r for r in srows if r["head"] == head]
                x = [_num(r.get(xkey)) for r in hr]
                y = [_num(r.get("s0_psnr")) for r in hr]
                ax.scatter(x, y, color=color, marker=marker, alpha=0.45, s=28)
                f = pareto_front(x, y)
                ax.plot(
                    [x[i] for i in f],
                    [y[i] for i in f],
                    color=color,
                    marker=marker,
                    lw=1.6,
                    ms=5,
                    label=f"{head} (front of {len(hr)})",
                )
            x = [_num(r.get(xkey)) for r in srows]
            y = [_num(r.get("s0_psnr")) for r in srows]
            f = pareto_front(x, y)
            if f:
                ax.plot([x[i] for i in f], [y[i] for i in f], "k--", lw=1, label="overall front")
                ax.scatter(
                    [x[i] for i in f],
                    [y[i] for i in f],
                    facecolors="none",
                    edgecolors="k",
                    s=110,
                    lw=1.2,
                )
            if selection and scene in selection:
                for head, sel in selection[scene].items():
                    if head not in _HEAD_STYLE:
                        continue
                    r = sel["selected"]
                    ax.scatter(
                        [_num(r.get(xkey))],
                        [_num(r.get("s0_psnr"))],
                        marker="*",
                        s=260,
                        color=_HEAD_STYLE[head][0],
                        edgecolors="k",
                        zorder=5,
                        label=f"default {head} (≤{sel['tolerance_db']:g} dB of best)",
                    )
            if logx:
                ax.set_xscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel("s0 PSNR (dB, held-out views)")
            ax.set_title(f"{scene}: accuracy vs {xlabel.split(' (')[0]}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="best")
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90)
    plt.close(fig)
    return Path(path)


def _fmt(v: Any, nd: int = 3) -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        if abs(v) >= 1e5:
            return f"{v:.3g}"
        return f"{v:.{nd}f}"
    return str(v)


def summary_markdown(spec: SweepSpec, rows: list[dict], selection: dict) -> str:
    """A markdown report: the rule, the selected defaults, and the table of points."""
    lines = [f"# Sweep `{spec.name}` ({len(rows)} points)", ""]
    lines.append(
        f"Rule: per scene and head, the default is the configuration with the fewest counted "
        f"FLOPs per ray whose held-out s0 PSNR is within {spec.select_tolerance_db:g} dB of "
        f"the best point of that head (it is always on the head's Pareto front). "
        f"Shipped head: `{spec.select_head}`."
    )
    lines.append("")
    lines.append(
        "| scene | head | selected (FLOPs/ray, s0 PSNR) | config | best s0 PSNR | best config |"
    )
    lines.append("|---|---|---|---|---|---|")
    for scene, heads in selection.items():
        for head, sel in heads.items():
            s, b = sel["selected"], sel["best"]
            lines.append(
                f"| {scene} | {head} | {_num(s['flops_per_ray']):.3g}, "
                f"{_num(s['s0_psnr']):.2f} dB | {s['overrides']} | {_num(b['s0_psnr']):.2f} dB | "
                f"{b['overrides']} |"
            )
    lines.append("")
    cols = [
        "scene",
        "head",
        "overrides",
        "train_seconds",
        "flops_per_ray",
        "samples_per_second",
        "s0_psnr",
        "s1_rmse",
        "s2_rmse",
        "band_rmse",
        "jump_score",
        "jump_excess",
    ]
    lines.append("| " + " | ".join(cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike,
    progress: bool = True,
    max_points: int | None = None,
) -> list[dict]:
    """Train every unfinished point of ``spec`` into ``out``; write results.csv, pareto.png,
    selection.json, summary.md (also when nothing was left to train). Returns the rows."""
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = expand_points(spec)
    configs = {p.point_id: _point_config(spec, p) for p in points}  # validate all first
    write_text_atomic(out / "spec.yaml", config_yaml(spec))
    todo = [p for p in points if not (out / "points" / p.point_id / "point.json").is_file()]
    if max_points is not None:
        todo = todo[:max_points]
    datasets: dict[str, Any] = {}
    bar = tqdm(todo, desc=f"sweep {spec.name}", unit="point", disable=not progress)
    done_before = len(points) - len([p for p in points if p in todo])
    if progress and done_before:
        bar.write(f"[sweep] {done_before} of {len(points)} points already finished, skipped")
    for point in bar:
        bar.set_postfix_str(point.point_id)
        config = configs[point.point_id]
        scene = spec.scenes[point.scene]
        key = point.scene if scene.source == "analytic" else f"{point.scene}:{config.data.root}"
        if key not in datasets:
            datasets[key] = _load_scene(spec, point.scene, config)
        t0 = time.perf_counter()
        row = run_point(spec, point, out, datasets[key])
        if progress:
            bar.write(
                f"[sweep] {point.point_id}: s0 PSNR {_num(row['s0_psnr']):.2f} dB, "
                f"{_num(row['flops_per_ray']):.3g} FLOPs/ray, {row['train_seconds']:.1f} s "
                f"train ({time.perf_counter() - t0:.1f} s total)"
            )
        finish_sweep(spec, out, points)
    return finish_sweep(spec, out, points)


def finish_sweep(spec: SweepSpec, out: Path, points: list[SweepPoint]) -> list[dict]:
    """Collect finished points into results.csv, selection.json, summary.md, pareto.png."""
    rows = read_results(out, points)
    write_results_csv(rows, out / "results.csv")
    selection = select_defaults(rows, spec.select_tolerance_db)
    write_json_atomic(out / "selection.json", selection)
    write_text_atomic(out / "summary.md", summary_markdown(spec, rows, selection))
    if rows:
        plot_pareto(rows, out / "pareto.png", selection)
    return rows


# typing helper for tools reading the CSV back
def parse_csv_rows(path: str | os.PathLike) -> list[dict[str, typing.Any]]:
    """results.csv rows with numbers converted back to float (empty → None)."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            conv: dict[str, Any] = {}
            for k, v in r.items():
                if v == "":
                    conv[k] = None
                    continue
                try:
                    conv[k] = float(v) if k not in ("point_id", "scene", "head", "overrides") else v
                except ValueError:
                    conv[k] = v
            rows.append(conv)
    return rows


__all__ += ["run_point", "finish_sweep", "summary_markdown", "parse_csv_rows"]
