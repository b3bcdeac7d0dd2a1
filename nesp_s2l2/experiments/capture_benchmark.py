"""Benchmark of the capture path on ``configs/data/capture_textured.yaml``: raw DoFP frames →
``nesp-capture`` → poses against ground truth → fields trained on recovered vs true poses →
the Duff seam in COLMAP's world vs the levelled one.

1. Render the preset (nesp-datagen; reused when present), copy its 33 raw frames into one
   folder (``cam_0000.png`` …, as a camera writes them), run the capture (``--up auto``,
   the preset's 3 test views held out by name), and compare the recovered cameras with the
   true ones (:func:`nesp_s2l2.eval.pose_errors.pose_errors`): rotation error (deg), camera-centre
   error in % of the scene size (the preset's scene box diagonal; also of the rig's extent),
   focal error in %, the stage timings.
2. The same Stokes images and masks with the TRUE cameras (the preset's poses, intrinsics and
   scene box): the S2L2 field trained on each for the same number of steps, s0 PSNR on the
   held-out views.
3. ``--up none`` (COLMAP's world as it comes: its own vertical, origin, scale; the SfM is
   reused) against ``--up auto``: both heads, the same budget; the Duff head's seam metrics
   (J, Jex) depend on the world's z axis, S2L2's should not. Where the Duff plane (the
   world xy-plane) crosses each held-out view in each world: the camera's look elevation and
   the pixel pairs that straddle it (the preset's test views look 18° down, across the
   levelled world's xy-plane).

Every field is trained for the same number of steps (``--steps``; on a machine shared with
other jobs a wall-clock budget gave runs of one field 90 to 1800 steps) with ``--seeds``
training seeds (``train.seed`` 0, 1, …; two single-thread ``nesp-train`` runs side by side),
so the spread over seeds measures the noise that differences between worlds or poses are
read against.

:func:`run_capture_benchmark` writes ``<out>/summary.json`` and ``<out>/summary.md``
(:func:`summary_table`); ``scripts/bench_capture.py`` is its command line (this 2-core machine:
≤ 15 min with the defaults, 10 runs of 150 steps, the render included).
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

from nesp_s2l2.capture.pipeline import CaptureSettings, dataset_from_raw
from nesp_s2l2.data import load_dataset
from nesp_s2l2.data.rays import view_rays
from nesp_s2l2.eval.metrics import MetricAccumulator
from nesp_s2l2.eval.pose_errors import pose_errors
from nesp_s2l2.experiments.study import PlannedRun, run_study
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic
from nesp_s2l2.io.commands import console_script

__all__ = ["FIELDS", "METRICS", "run_capture_benchmark", "summary_table"]

PRESET = "configs/data/capture_textured.yaml"
EXPERIMENT = "configs/experiments/demo.yaml"
METRICS = ("s0_psnr", "s1_psnr", "s2_psnr", "jump_score", "jump_excess", "steps")


def render_preset(root: Path, preset: Path) -> dict:
    if not (root / "transforms.json").is_file():
        cmd = [*console_script("nesp-datagen"), "--config", str(preset), "--out", str(root)]
        subprocess.run(cmd, check=True)
    return json.loads((root / "transforms.json").read_text())


def collect_raws(root: Path, meta: dict, raw: Path) -> tuple[np.ndarray, list[str]]:
    """Copy the raw frames into ``raw``; (true c2w (N, 4, 4), names of the test frames)."""
    raw.mkdir(parents=True, exist_ok=True)
    c2ws, test = [], []
    for i, frame in enumerate(meta["frames"]):
        name = f"cam_{i:04d}.png"
        shutil.copyfile(root / frame["raw_file_path"], raw / name)  # the preset may have changed
        c2ws.append(frame["transform_matrix"])
        if frame["split"] == "test":
            test.append(name)
    return np.array(c2ws, np.float64), test


def true_pose_dataset(captured: Path, meta: dict, true_c2w: np.ndarray, out: Path) -> Path:
    """The captured Stokes images and masks with the true cameras and scene box."""
    out.mkdir(parents=True, exist_ok=True)
    for name in ("images", "masks"):
        link = out / name
        if not link.exists():
            link.symlink_to((captured / name).resolve())
    doc = json.loads((captured / "transforms.json").read_text())
    for key in ("fl_x", "fl_y", "cx", "cy", "k1", "k2", "p1", "p2", "camera_model"):
        doc.pop(key, None)
    doc.update(
        {k: meta[k] for k in ("fl_x", "fl_y", "cx", "cy", "w", "h") if k in meta},
        camera_model="PINHOLE",
        scene_bbox=meta["scene_bbox"],
        world={"up": "true poses"},
    )
    for frame in doc["frames"]:
        frame["transform_matrix"] = true_c2w[int(frame["raw"][4:8])].tolist()
    write_json_atomic(out / "transforms.json", doc)
    return out


def seam_per_view(root: Path) -> list[dict]:
    """Where the Duff plane (the world xy-plane) crosses each held-out view of the dataset at
    ``root``, in that dataset's world: the camera's look elevation (deg) and the number of
    4-neighbour pixel pairs (s1, s2 observed) whose rays lie on opposite sides of it
    (:class:`nesp_s2l2.eval.metrics.MetricAccumulator`, the pairs J and Jex are measured on)."""
    rows = []
    for view in load_dataset(root).splits["test"]:
        scorer = MetricAccumulator()
        directions = view_rays(view).directions.reshape(view.height, view.width, 3)
        scorer.add(view.stokes, view.stokes, directions, view.mask)
        forward = -view.c2w[:3, 2].double()
        rows.append(
            {
                "view": view.name,
                "look_elevation_deg": math.degrees(math.asin(float(forward[2].clamp(-1, 1)))),
                "straddling_pairs": scorer.set_metrics("duff_plane")["straddling_pairs"],
            }
        )
    return rows


def _run(
    name: str, head: str, root: Path, out: Path, steps: int, seed: int, experiment: Path
) -> PlannedRun:
    overrides = [
        f"model.head={head}",
        f"name=bench_capture_{name}",
        f"data.root={root}",
        "data.generate=null",
        f"train.steps={steps}",
        "train.max_seconds=null",
        f"train.seed={seed}",
        "train.checkpoint_every=0",
    ]
    return PlannedRun(
        f"{name}_seed{seed}", experiment, out / "runs" / f"{name}_seed{seed}", overrides
    )


#: The fields each bench trains: name → (head, dataset folder under ``<out>``).
FIELDS = {
    "levelled_s2l2": ("s2l2", "captured_auto"),  # the recovered poses, --up auto
    "true_s2l2": ("s2l2", "true_poses"),
    "colmap_s2l2": ("s2l2", "captured_none"),
    "levelled_duff": ("duff", "captured_auto"),
    "colmap_duff": ("duff", "captured_none"),
}


def _mean_spread(values: list) -> dict:
    """Mean and spread (max − min) over seeds of one metric; None where any is missing."""
    if not values or any(v is None for v in values):
        return {"values": values, "mean": None, "spread": None}
    return {
        "values": values,
        "mean": float(np.mean(values)),
        "spread": float(max(values) - min(values)),
    }


def run_capture_benchmark(
    out: str | Path,
    data: str | Path = "data/capture_textured",
    steps: int = 150,
    seeds: int = 2,
    jobs: int = 2,
    repo: str | Path = ".",
) -> dict:
    """The benchmark (module docstring) into ``out``; the preset rendered into ``data``
    (reused when present), ``steps`` training steps per run (equal for every field), ``seeds``
    training seeds per field, ``jobs`` ``nesp-train`` runs side by side; the presets are read
    from the repository at ``repo``. Returns the summary it writes."""
    out, data, repo = Path(out), Path(data), Path(repo)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    meta = render_preset(data, repo / PRESET)
    render_s = time.perf_counter() - t0
    true_c2w, test_names = collect_raws(data, meta, out / "raw")

    summary: dict = {"preset": PRESET, "render_s": render_s}
    captures = {}
    for up in ("auto", "none"):
        target = out / f"captured_{up}"
        if up == "none" and not (target / "sfm").exists():  # reuse the finished SfM
            shutil.copytree(out / "captured_auto" / "sfm", target / "sfm")
        t = time.perf_counter()
        settings = CaptureSettings(sensor="IMX250MZR", up=up, holdout=tuple(test_names))
        result = dataset_from_raw(out / "raw", target, settings, progress=True)
        result["wall_s"] = time.perf_counter() - t
        captures[up] = result
    summary["capture"] = captures["auto"]
    summary["capture_none_world"] = {k: captures["none"][k] for k in ("sfm_reused", "wall_s")}

    doc = json.loads((out / "captured_auto" / "transforms.json").read_text())
    frames = doc["frames"]
    index = [int(f["raw"][4:8]) for f in frames]
    recovered = np.array([f["transform_matrix"] for f in frames])
    box = np.asarray(meta["scene_bbox"], np.float64)
    diagonal = float(np.linalg.norm(box[1] - box[0]))
    errors = pose_errors(recovered, true_c2w[index], scene_size=diagonal)
    rig = pose_errors(recovered, true_c2w[index])
    summary["poses"] = {
        "registered": f"{len(frames)} / {len(true_c2w)}",
        "rotation_deg_max": errors["rotation_deg_max"],
        "rotation_deg_mean": errors["rotation_deg_mean"],
        "centre_pct_of_box_diagonal_max": errors["centre_pct_max"],
        "centre_pct_of_box_diagonal_mean": errors["centre_pct_mean"],
        "centre_pct_of_rig_extent_max": rig["centre_pct_max"],
        "focal_x_pct": 100 * abs(doc["fl_x"] / meta["fl_x"] - 1),
        "focal_y_pct": 100 * abs(doc["fl_y"] / meta.get("fl_y", meta["fl_x"]) - 1),
        "distortion": {k: doc[k] for k in ("k1", "k2", "p1", "p2")},
    }
    true_pose_dataset(out / "captured_auto", meta, true_c2w, out / "true_poses")
    summary["seam"] = {
        "levelled": seam_per_view(out / "captured_auto"),
        "colmap": seam_per_view(out / "captured_none"),
    }

    seed_list = list(range(seeds))
    runs = [
        _run(name, head, out / folder, out, steps, seed, repo / EXPERIMENT)
        for seed in seed_list
        for name, (head, folder) in FIELDS.items()
    ]
    trained = run_study(runs, jobs=jobs, progress=True, announce="bench_capture")
    metrics = {name: {k: run.metrics.get(k) for k in METRICS} for name, run in trained.items()}
    summary["runs"] = metrics
    summary["fields"] = {
        field: {
            k: _mean_spread([metrics[f"{field}_seed{seed}"][k] for seed in seed_list])
            for k in METRICS
        }
        for field in FIELDS
    }
    gaps = [
        metrics[f"true_s2l2_seed{seed}"]["s0_psnr"]
        - metrics[f"levelled_s2l2_seed{seed}"]["s0_psnr"]
        for seed in seed_list
    ]
    summary["psnr_gap_db"] = _mean_spread(gaps)
    summary["steps_per_run"] = steps
    summary["experiment"] = EXPERIMENT
    summary["total_s"] = time.perf_counter() - t0
    write_json_atomic(out / "summary.json", summary)
    write_text_atomic(out / "summary.md", summary_table(summary))
    return summary


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def _cell(stat: dict) -> str:
    """``mean (a / b)``: the mean over seeds and each seed's value."""
    return f"{_fmt(stat['mean'])} ({' / '.join(_fmt(v) for v in stat['values'])})"


def summary_table(summary: dict) -> str:
    """The summary as ``summary.md``'s text: poses, timings, seam per view, fields."""
    p, c = summary["poses"], summary["capture"]
    lines = [
        f"registered {p['registered']}; rotation error max {p['rotation_deg_max']:.3f}° (mean "
        f"{p['rotation_deg_mean']:.3f}°); centre error max "
        f"{p['centre_pct_of_box_diagonal_max']:.3f} % "
        f"of the scene box diagonal ({p['centre_pct_of_rig_extent_max']:.3f} % of the rig's "
        f"extent); focal error {p['focal_x_pct']:.3f} % / {p['focal_y_pct']:.3f} % (x / y)",
        "stage timings (s): "
        + ", ".join(f"{k} {v:.1f}" for k, v in c["timings_s"].items())
        + f"; nesp-capture wall {c['wall_s']:.1f} s; rerun with --up none "
        f"{summary['capture_none_world']['wall_s']:.1f} s (SfM reused: "
        f"{summary['capture_none_world']['sfm_reused']}); render {summary['render_s']:.1f} s; "
        f"bench total {summary['total_s']:.0f} s",
        "",
        "Duff plane (world xy-plane) per held-out view: look elevation (deg), straddling pairs",
        "",
        "| view | levelled world | COLMAP's world |",
        "|---|---:|---:|",
    ]
    for lev, col in zip(summary["seam"]["levelled"], summary["seam"]["colmap"], strict=True):
        lines.append(
            f"| {lev['view']} | {lev['look_elevation_deg']:.1f}°, {lev['straddling_pairs']} | "
            f"{col['look_elevation_deg']:.1f}°, {col['straddling_pairs']} |"
        )
    lines += [
        "",
        f"fields ({summary['steps_per_run']} steps each, {summary['experiment']}): "
        "mean over seeds (each seed)",
        "",
        "| field | " + " | ".join(METRICS) + " |",
        "|---|" + "---:|" * len(METRICS),
    ]
    for name, stats in summary["fields"].items():
        lines.append(f"| {name} | " + " | ".join(_cell(stats[k]) for k in METRICS) + " |")
    lines.append("")
    lines.append(f"s0 PSNR, true − recovered poses (dB): {_cell(summary['psnr_gap_db'])}")
    return "\n".join(lines) + "\n"
