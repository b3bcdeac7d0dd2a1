"""World-pose experiments (paper Fig. 13): the same scene under K world rotations.

Two parts:

- direction-only (:mod:`nesp_s2l2.experiments.direction_only`): many poses (e.g. 50), seconds per
  head; plus the same fit at the identity pose over several initialization seeds, which is
  the noise level the pose spread is compared with;
- full training: a dataset config rendered by ``nesp-datagen`` under ≥ 3 world poses (its
  ``world_pose.euler_xyz_deg``, which rotates scene and cameras together), each head trained
  by :class:`nesp_s2l2.train.trainer.Trainer` on each pose's dataset.

Both report, per head, mean ± std over poses of the metrics.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from nesp_s2l2.eval.report import FIELD_METRICS
from nesp_s2l2.experiments.direction_only import (
    EVAL_SETS,
    DirectionOnlyConfig,
    fit_direction_only,
)
from nesp_s2l2.fields.heads import singular_set
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.io.commands import console_script
from nesp_s2l2.io.config import read_yaml
from nesp_s2l2.rotations import random_rotations
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.runs import train_or_reuse

__all__ = [
    "mean_std",
    "run_direction_only_poses",
    "direction_only_table",
    "plot_direction_only",
    "pose_dataset_overrides",
    "generate_pose_dataset",
    "train_on_pose",
    "field_pose_table",
    "plot_field_poses",
    "WorldPoseSweep",
    "run_world_pose_sweep",
]


def mean_std(values: list[float] | torch.Tensor) -> tuple[float, float]:
    """(mean, sample std) of finite values ((nan, nan) if none; std 0 for one value)."""
    v = [float(x) for x in torch.as_tensor(values, dtype=torch.float64).flatten().tolist()]
    v = [x for x in v if math.isfinite(x)]
    if not v:
        return math.nan, math.nan
    m = sum(v) / len(v)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
    return m, s


def _own_set(head: str) -> str:
    """The evaluation set at the head's singular set (S2L2: the Duff plane, for comparison)."""
    return "poles" if singular_set(head) == "poles" else "duff_plane"


def run_direction_only_poses(
    heads: list[str],
    poses: int = 50,
    seeds: int = 8,
    config: DirectionOnlyConfig | None = None,
    pose_seed: int = 0,
    progress: bool = True,
) -> dict:
    """Per head: metrics over ``poses`` world poses (identical initial networks) and over
    ``seeds`` initializations at the identity pose. Returns a JSON-able dict
    ``{"config", "rotations", "heads": {head: {"poses": {metric: [..]}, "seeds": {...}}}}``."""

    cfg = config or DirectionOnlyConfig()
    rot = random_rotations(poses, pose_seed)
    eye = torch.eye(3, dtype=torch.float64).expand(seeds, 3, 3)
    out: dict[str, Any] = {
        "config": {k: (str(v) if isinstance(v, torch.dtype) else v) for k, v in vars(cfg).items()},
        "rotations": rot.tolist(),
        "heads": {},
    }
    for head in tqdm(heads, desc="direction-only", unit="head", disable=not progress):
        by_pose = fit_direction_only(head, rot, None, cfg)
        by_seed = fit_direction_only(head, eye, list(range(seeds)), cfg) if seeds > 1 else None
        entry = {"poses": {k: v.tolist() for k, v in by_pose.items() if k != "losses"}}
        if by_seed is not None:
            entry["seeds"] = {k: v.tolist() for k, v in by_seed.items() if k != "losses"}
        out["heads"][head] = entry
    return out


def direction_only_table(result: dict) -> str:
    """Markdown: per head, mean ± std over poses of the (s1, s2) RMSE on the whole sphere,
    in the Duff-plane band and at the poles, and the std over seeds at the identity pose."""
    lines = [
        "| head | sphere RMSE (poses) | Duff-plane band RMSE (poses) | pole-cap RMSE (poses) "
        "| s0 RMSE (poses) | own-set RMSE std: poses / seeds |",
        "|---|---|---|---|---|---|",
    ]
    for head, entry in result["heads"].items():
        cells = []
        for key in [f"{s}_rmse" for s in EVAL_SETS] + ["s0_rmse"]:
            m, s = mean_std(entry["poses"][key])
            cells.append(f"{m:.4f} ± {s:.4f}")
        own = f"{_own_set(head)}_rmse"
        _, sp = mean_std(entry["poses"][own])
        ratio = "–"
        if "seeds" in entry:
            _, ss = mean_std(entry["seeds"][own])
            ratio = f"{sp:.4f} / {ss:.4f} = {sp / ss:.1f}×" if ss > 0 else f"{sp:.4f} / 0"
        lines.append(f"| {head} | " + " | ".join(cells) + f" | {ratio} |")
    n = len(next(iter(result["heads"].values()))["poses"]["sphere_rmse"])
    lines.append("")
    lines.append(
        f"{n} world poses (pose 0 = identity, the rest uniform random rotations); mean ± "
        "sample std over poses. RMSE of the (s1, s2) errors. 'own set': the Duff-plane band "
        "for s2l2/duff/duff_linear, the pole caps for theta_phi; its std over poses divided "
        "by its std over initialization seeds at the identity pose (the noise level)."
    )
    return "\n".join(lines) + "\n"


_COLORS = {
    "s2l2": "tab:blue",
    "duff": "tab:red",
    "duff_linear": "tab:orange",
    "theta_phi": "tab:green",
}


def plot_direction_only(result: dict, path: str | os.PathLike) -> Path:
    """Band RMSE per pose (own singular set, and the whole sphere), one line per head,
    with each head's seed spread at the identity pose as a shaded band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    for ax, which in zip(axes, ("own", "sphere"), strict=True):
        for head, entry in result["heads"].items():
            key = f"{_own_set(head)}_rmse" if which == "own" else "sphere_rmse"
            y = entry["poses"][key]
            c = _COLORS.get(head, None)
            ax.plot(range(len(y)), y, "-o", ms=3, lw=1, color=c, label=head)
            if "seeds" in entry:
                m, s = mean_std(entry["seeds"][key])
                ax.axhspan(m - s, m + s, color=c, alpha=0.12)
        ax.set_yscale("log")
        ax.set_xlabel("world pose")
        ax.set_ylabel("(s1, s2) RMSE")
        ax.set_title(
            "in the head's singular band (±2°)" if which == "own" else "over the whole sphere"
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(
        "Direction-only fit of a Rayleigh sky under world rotations "
        "(shaded: ±1 std over seeds at pose 0)",
        fontsize=10,
    )
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90)
    plt.close(fig)
    return Path(path)


# ------------------------------------------------------------------ full training
def pose_dataset_overrides(base_config: str | os.PathLike, euler_xyz_deg: list[float]) -> list[str]:
    """The ``nesp-datagen`` overrides that render ``base_config`` under a world pose:
    ``world_pose.euler_xyz_deg`` replaced and ``_pose`` appended to the dataset's name."""
    if len(euler_xyz_deg) != 3:
        raise ValueError(f"euler_xyz_deg: expected 3 angles, got {euler_xyz_deg}")
    name = read_yaml(base_config).get("name", Path(base_config).stem)
    return [
        f"world_pose.euler_xyz_deg={json.dumps([float(a) for a in euler_xyz_deg])}",
        f"name={json.dumps(f'{name}_pose')}",
    ]


def generate_pose_dataset(
    config_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    extra_args: list[str] = (),
    overrides: list[str] = (),
) -> Path:
    """Render the dataset with ``nesp-datagen --config config_path ... overrides`` (e.g.
    :func:`pose_dataset_overrides`) unless ``out_dir`` already holds one (``--resume``
    finishes a partly rendered one)."""
    out_dir = Path(out_dir)
    if (out_dir / "transforms.json").is_file() or any(out_dir.glob("transforms_*.json")):
        return out_dir
    cmd = [
        *console_script("nesp-datagen"),
        "--config",
        str(config_path),
        "--out",
        str(out_dir),
        "--quiet",
        *extra_args,
    ]
    if out_dir.exists() and any(out_dir.iterdir()):
        cmd.append("--resume")
    subprocess.run([*cmd, *overrides], check=True)
    return out_dir


def train_on_pose(
    experiment: str | os.PathLike,
    data_root: str | os.PathLike,
    head: str,
    run_dir: str | os.PathLike,
    overrides: list[str] = (),
    progress: bool = False,
) -> dict:
    """Train ``head`` on one pose's dataset (``experiment`` + overrides) with
    :func:`~nesp_s2l2.train.runs.train_or_reuse`; returns its metrics."""

    ov = [
        *overrides,
        f"data.root={json.dumps(str(data_root))}",
        "data.generate=null",
        f"model.head={head}",
    ]
    return train_or_reuse(load_config(experiment, ov), run_dir, progress=progress).metrics


def field_pose_table(results: dict[str, list[dict]]) -> str:
    """Markdown: per head, mean ± std over poses of the held-out metrics."""
    lines = [
        "| head | poses | " + " | ".join(FIELD_METRICS) + " |",
        "|---|---|" + "---|" * len(FIELD_METRICS),
    ]
    for head, runs in results.items():
        cells = []
        for key in FIELD_METRICS:
            vals = [r.get(key) for r in runs if isinstance(r.get(key), (int, float))]
            m, s = mean_std(vals) if vals else (math.nan, math.nan)
            cells.append(f"{m:.4g} ± {s:.2g}")
        lines.append(f"| {head} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_field_poses(
    results: dict[str, list[dict]], poses: list[list[float]], path: str | os.PathLike
) -> Path:
    """Band RMSE and s0 PSNR per pose, one line per head (full training)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    labels = [",".join(f"{a:g}" for a in p) for p in poses]
    for ax, key, title in zip(
        axes,
        ("band_rmse", "jump_excess", "s0_psnr"),
        ("(s1, s2) RMSE in the ±2° singular band", "excess jump Jex", "s0 PSNR (dB)"),
        strict=True,
    ):
        for head, runs in results.items():
            y = [r.get(key) if isinstance(r.get(key), (int, float)) else math.nan for r in runs]
            ax.plot(range(len(y)), y, "-o", color=_COLORS.get(head), label=head)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels, rotation=20, fontsize=7)
        ax.set_xlabel("world pose (euler xyz, degrees)")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path, dpi=90)
    plt.close(fig)
    return Path(path)


@dataclass
class WorldPoseSweep:
    """The sweep's settings (``scripts/world_pose.py``'s flags; their help says what each is)."""

    heads: list[str] = field(default_factory=lambda: ["s2l2", "duff", "duff_linear", "theta_phi"])
    poses: int = 50
    seeds: int = 8
    steps: int = 300
    direction_part: bool = True
    field_part: bool = True
    data_config: str = "configs/data/singularity.yaml"
    datagen_args: list[str] = field(default_factory=list)
    experiment: str = "configs/experiments/demo.yaml"
    field_poses: list[list[float]] = field(
        default_factory=lambda: [[0, 0, 0], [0, 0, 22.5], [35, 0, 0], [20, -30, 50]]
    )
    field_heads: list[str] = field(default_factory=lambda: ["s2l2", "duff"])
    train_seconds: float = 75.0
    train_steps: int = 300  # 0: train for train_seconds instead
    threads: int = 1
    quick: bool = False  # CI sizes (12 poses, 4 seeds, 150 steps; tiny preset, 3 poses, 2 heads)


def run_world_pose_sweep(sweep: WorldPoseSweep, out: str | os.PathLike) -> None:
    """Both parts of the sweep into ``out``: ``direction_only.json`` / ``.md`` and
    ``world_pose_direction.png`` (unless ``sweep.direction_part`` is off), then
    ``field_poses.json`` / ``.md`` and ``world_pose_field.png`` (unless ``sweep.field_part`` is
    off), with the datasets in ``<out>/data/pose_<k>`` and the runs in
    ``<out>/runs/<head>_<k>`` (finished runs reused)."""
    torch.set_num_threads(sweep.threads)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    overrides = [
        f"train.max_seconds={sweep.train_seconds}",
        "train.steps=100000",
        f"train.threads={sweep.threads}",
        "train.bare_mlp_every=0",
        "train.checkpoint_every=500",
    ]
    poses, seeds, steps = sweep.poses, sweep.seeds, sweep.steps
    field_poses, data_config, field_heads = sweep.field_poses, sweep.data_config, sweep.field_heads
    if sweep.train_steps:
        overrides[:2] = ["train.max_seconds=null", f"train.steps={sweep.train_steps}"]
    if sweep.quick:
        poses, seeds, steps = min(poses, 12), min(seeds, 4), min(steps, 150)
        field_poses = field_poses[:3]
        if data_config.endswith("singularity.yaml"):
            data_config = "configs/data/tiny.yaml"
        field_heads = field_heads[:2]
        overrides[0] = f"train.max_seconds={min(sweep.train_seconds, 25.0)}"
        overrides += ["train.batch_rays=1024", "sampler.num_samples=64"]

    t0 = time.perf_counter()
    if sweep.direction_part:
        result = run_direction_only_poses(
            sweep.heads, poses, seeds, DirectionOnlyConfig(steps=steps)
        )
        write_json_atomic(out / "direction_only.json", result)
        table = direction_only_table(result)
        write_text_atomic(out / "direction_only.md", table)
        plot_direction_only(result, out / "world_pose_direction.png")
        print(table)
        print(f"[world_pose] direction-only part: {time.perf_counter() - t0:.0f} s")

    if not sweep.field_part:
        return
    if len(field_poses) < 3:
        print("world_pose: warning: fewer than 3 field poses", file=sys.stderr)
    t1 = time.perf_counter()
    results: dict[str, list[dict]] = {h: [] for h in field_heads}
    for k, pose in enumerate(field_poses):
        data_root = generate_pose_dataset(
            data_config,
            out / "data" / f"pose_{k}",
            sweep.datagen_args,
            pose_dataset_overrides(data_config, pose),
        )
        for head in field_heads:
            run_dir = out / "runs" / f"{head}_{k}"
            m = train_on_pose(sweep.experiment, data_root, head, run_dir, overrides)
            m = {**m, "pose_euler_xyz_deg": pose}
            results[head].append(m)
            print(
                f"[world_pose] pose {k} {pose} {head}: s0 PSNR {m['s0_psnr']:.2f} dB, "
                f"band RMSE {m['band_rmse']}, J {m['jump_score']}, Jex {m['jump_excess']}"
            )
    write_json_atomic(out / "field_poses.json", {"poses": field_poses, "results": results})
    ftable = field_pose_table(results)
    write_text_atomic(out / "field_poses.md", ftable)
    plot_field_poses(results, field_poses, out / "world_pose_field.png")
    print(ftable)
    seconds = time.perf_counter() - t1
    print(f"[world_pose] full-training part: {seconds:.0f} s; {json.dumps(str(out))}")
