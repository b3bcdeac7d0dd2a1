"""The radiance-field seam demo: dataset → train heads → render → side-by-side table + figure.

``run_rf_demo`` (and ``main``, the CLI of ``scripts/demo_rf.py``):

1. loads the default dataset (``configs/data/singularity.yaml``), generating it with
   ``nesp-datagen`` (a subprocess) when it is missing;
2. trains each head with the demo experiment (``configs/experiments/demo.yaml``) into
   ``<out>/<head>/`` (a finished run is reused unless ``--retrain``);
3. renders the test split of each run into ``<out>/<head>/render_test/`` (EXR, PNGs, metrics);
4. prints a side-by-side metrics table, writes ``<out>/summary.json`` / ``summary.md``, and
   saves ``<out>/rf_demo.png``: one test view (GT and every head; s0, DoP, AoLP, s1/s0, s2/s0)
   and the (s1, s2) profile down the image column that crosses the horizon, where the Duff
   frame flips.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.train.checkpoints import write_json

__all__ = ["run_rf_demo", "metrics_table", "seam_figure", "main"]

TABLE_ROWS = (
    ("s0_psnr", "s0 PSNR (dB)", "{:.2f}"),
    ("stokes_psnr", "Stokes PSNR (dB)", "{:.2f}"),
    ("s1_rmse", "s1 RMSE", "{:.4f}"),
    ("s2_rmse", "s2 RMSE", "{:.4f}"),
    ("s3_rmse", "s3 RMSE", "{:.4f}"),
    ("band_rmse", "band RMSE (s1,s2)", "{:.4f}"),
    ("outside_rmse", "outside RMSE (s1,s2)", "{:.4f}"),
    ("jump_score", "jump score J", "{:.2f}"),
    ("jump_excess", "excess jump Jex", "{:.3f}"),
    ("gt_jump_score", "J of ground truth", "{:.2f}"),
    ("bands.duff_plane.jump_score", "J at the Duff plane", "{:.2f}"),
    ("bands.duff_plane.jump_excess", "Jex at the Duff plane", "{:.3f}"),
    ("train_seconds", "train seconds", "{:.0f}"),
    ("steps", "steps", "{:d}"),
    ("samples_per_ray", "samples / ray", "{:.1f}"),
    ("samples_per_second", "samples / s", "{:.3g}"),
    ("throughput_ratio", "÷ bare-MLP samples/s", "{:.2f}"),
)


def metrics_table(results: dict[str, dict], markdown: bool = False) -> str:
    """Side-by-side table of ``{head: metrics}`` (plain text, or Markdown)."""
    heads = list(results)
    rows = []
    for key, label, fmt in TABLE_ROWS:
        cells = []
        for h in heads:
            v = results[h]
            for part in key.split("."):
                v = v.get(part) if isinstance(v, dict) else None
            cells.append("–" if v is None else fmt.format(v))
        rows.append((label, cells))
    if markdown:
        lines = ["| metric | " + " | ".join(heads) + " |", "|---|" + "---:|" * len(heads)]
        lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
        return "\n".join(lines)
    w = max(len(label) for label, _ in rows)
    cw = max(10, *(len(h) for h in heads))
    lines = [" " * w + "  " + "  ".join(h.rjust(cw) for h in heads)]
    lines += [
        label.ljust(w) + "  " + "  ".join(c.rjust(cw) for c in cells) for label, cells in rows
    ]
    return "\n".join(lines)


def _seam_column(directions: torch.Tensor, gt: np.ndarray) -> int:
    """The column that crosses the horizon (world z of the ray changes sign) where the ground
    truth is most polarized at the crossing: where a frame seam is most visible. Chosen from
    the ground truth only."""
    dz = directions[..., 2].numpy()
    best, best_col = -1.0, dz.shape[1] // 2
    for c in range(dz.shape[1]):
        rows = np.nonzero(np.diff(np.sign(dz[:, c])) != 0)[0]
        if not len(rows):
            continue
        r = int(rows[0])
        lin = float(np.square(gt[r : r + 2, c, :, 1:3]).sum(-1).mean())
        if lin > best:
            best, best_col = lin, c
    return best_col


def pick_view(views: list, max_elevation_deg: float = 1.0) -> int:
    """Index of the test view whose ground truth is most polarized at the horizon crossing
    (ground truth only), among views whose cameras look about horizontally."""
    from nesp_s2l2.data.rays import view_rays

    best, best_i = -1.0, 0
    for i, v in enumerate(views):
        fwd = -torch.as_tensor(v.c2w, dtype=torch.float64)[:3, 2]
        if abs(float(torch.asin(fwd[2].clamp(-1, 1)))) > np.radians(max_elevation_deg):
            continue
        d = view_rays(v).directions.reshape(v.height, v.width, 3)
        gt = np.asarray(v.stokes, dtype=np.float32)
        c = _seam_column(d, gt)
        rows = np.nonzero(np.diff(np.sign(d[:, c, 2].numpy())) != 0)[0]
        r = int(rows[0]) if len(rows) else v.height // 2
        lin = float(np.square(gt[r : r + 2, c, :, 1:3]).sum(-1).mean())
        if lin > best:
            best, best_i = lin, i
    return best_i


def seam_figure(
    renders: dict[str, dict], gt: np.ndarray, path: str | Path, title: str = ""
) -> None:
    """Figure: rows GT + heads × (s0, DoP, AoLP, s1/s0, s2/s0), and an (s1, s2) profile down
    the column crossing the horizon. ``renders``: head → :func:`render_view` output."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nesp_s2l2 import viz

    names = ["ground truth", *renders]
    images = [gt] + [r["stokes"].numpy() for r in renders.values()]
    some = next(iter(renders.values()))
    col = _seam_column(some["directions"], gt)
    dz = some["directions"][:, col, 2].numpy()
    panels = (
        ("s0", lambda s: viz.s0_image(s)),
        ("DoP", viz.dop_image),
        ("AoLP", viz.aolp_image),
        ("s1/s0", lambda s: viz.component_image(s, 1)),
        ("s2/s0 (±0.1)", lambda s: viz.component_image(s, 2, scale=0.1)),
    )
    n = len(names)
    fig = plt.figure(figsize=(2.0 * len(panels) + 4.2, 2.0 * n + 0.4), dpi=80)
    grid = fig.add_gridspec(n, len(panels) + 2)
    for i, (name, img) in enumerate(zip(names, images, strict=True)):
        for j, (label, make) in enumerate(panels):
            ax = fig.add_subplot(grid[i, j])
            ax.imshow(make(img), interpolation="nearest")
            ax.axvline(col, color="k", lw=0.4, ls=":")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(label, fontsize=9)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
    rows = np.arange(gt.shape[0])
    seam = np.nonzero(np.diff(np.sign(-dz)) != 0)[0]
    for k, comp in enumerate((1, 2)):
        ax = fig.add_subplot(grid[:, len(panels) + k])
        for name, img in zip(names, images, strict=True):
            style = dict(color="k", lw=2.0) if name == "ground truth" else dict(lw=1.0)
            ax.plot(img[:, col, :, comp].mean(-1), rows, label=name, **style)
        for s in seam:
            ax.axhline(s + 0.5, color="gray", lw=0.6, ls="--")
        ax.invert_yaxis()
        ax.set_title(f"s{comp} down column {col}", fontsize=9)
        ax.set_xlabel(f"s{comp} (mean RGB)", fontsize=8)
        ax.tick_params(labelsize=7)
        if k == 0:
            ax.set_ylabel("image row (dashed: world z of the ray changes sign)", fontsize=8)
            ax.legend(fontsize=7, loc="lower left")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    from nesp_s2l2.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def _train_heads(
    heads: list[str], out: Path, config: str, overrides: tuple[str, ...], jobs: int
) -> None:
    """Run ``nesp-train`` for each head, ``jobs`` at a time; logs in ``<out>/<head>.log``."""
    import subprocess
    import time

    from nesp_s2l2.train.trainer import console_script

    pending = list(heads)
    running: dict[str, subprocess.Popen] = {}
    exe = console_script("nesp-train")
    threads = ["train.threads=1"] if jobs > 1 else []
    while pending or running:
        while pending and len(running) < max(1, jobs):
            head = pending.pop(0)
            cmd = [
                *exe,
                "--config",
                config,
                "--out",
                str(out / head),
                "--no-progress",
                f"model.head={head}",
                f"name=rf_demo_{head}",
                *threads,
                *overrides,
            ]
            print(f"[rf-demo] training {head}: {' '.join(cmd)}", flush=True)
            log = open(out / f"{head}.log", "w")  # noqa: SIM115 (closed with the process)
            running[head] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
            running[head].log = log  # type: ignore[attr-defined]
        time.sleep(1.0)
        for head, proc in list(running.items()):
            if proc.poll() is not None:
                proc.log.close()  # type: ignore[attr-defined]
                del running[head]
                if proc.returncode != 0:
                    for p in running.values():
                        p.terminate()
                    raise RuntimeError(
                        f"nesp-train for head {head} failed ({proc.returncode}); see "
                        f"{out / f'{head}.log'}"
                    )
                print(f"[rf-demo] {head} done", flush=True)


def run_rf_demo(
    out: str | Path = "runs/rf_demo",
    config: str = "configs/experiments/demo.yaml",
    heads: tuple[str, ...] = ("s2l2", "duff"),
    overrides: tuple[str, ...] = (),
    retrain: bool = False,
    view_index: int | None = None,
    figure: str | Path | None = None,
    jobs: int = 2,
) -> dict[str, dict]:
    """Train (or reuse), render and compare ``heads``; returns ``{head: metrics}``.

    Heads train as ``nesp-train`` subprocesses, ``jobs`` at a time with one CPU thread each
    (``train.threads=1``; on a 2-core CPU two single-thread runs side by side use the cores
    better than two-thread runs one after the other). On CUDA, use ``jobs=1``.
    """
    from nesp_s2l2.eval.export import render_split
    from nesp_s2l2.eval.views import render_view
    from nesp_s2l2.train.config import config_to_dict, load_config
    from nesp_s2l2.train.trainer import load_run, prepare_dataset

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(config, list(overrides))
    dataset = prepare_dataset(base.data)
    results: dict[str, dict] = {}
    renders: dict[str, dict] = {}
    test_views = dataset.splits[base.data.eval_split]
    if view_index is None:
        view_index = pick_view(test_views)
    view = test_views[min(view_index, len(test_views) - 1)]

    def finished(head: str) -> bool:
        """A finished run of exactly this config (else it is trained again)."""
        run = out / head
        if not (run / "metrics.json").is_file() or not (run / "config.yaml").is_file():
            return False
        want = load_config(config, [*overrides, f"model.head={head}", f"name=rf_demo_{head}"])
        have = load_config(run / "config.yaml")
        have.train.threads = want.train.threads  # how it ran, not what it is
        return config_to_dict(have) == config_to_dict(want)

    todo = [h for h in heads if retrain or not finished(h)]
    for h in heads:
        if h not in todo:
            print(f"[rf-demo] reusing the finished run {out / h} (--retrain to train again)")
    _train_heads(todo, out, config, overrides, jobs)
    for head in heads:
        run = out / head
        cfg = load_config(run / "config.yaml")
        train_metrics = json.loads((run / "metrics.json").read_text())
        _, model, _ = load_run(run, dataset=dataset)
        device = next(model.parameters()).device
        render_split(
            model,
            dataset,
            base.data.eval_split,
            run / "render_test",
            cfg.eval.chunk,
            cfg.eval.band_degrees,
            True,
            device,
        )
        results[head] = train_metrics
        renders[head] = render_view(model, view, cfg.eval.chunk, device)
    print()
    print(metrics_table(results))
    write_json(out / "summary.json", results)
    write_text_atomic(out / "summary.md", metrics_table(results, markdown=True) + "\n")
    fig_path = out / "rf_demo.png"
    seam_figure(
        renders,
        np.asarray(view.stokes, dtype=np.float32),
        fig_path,
        f"test view {view.name} — Duff seam where the rays cross the world xy-plane",
    )
    if figure:
        import shutil

        shutil.copyfile(fig_path, figure)
    print(f"\n[rf-demo] table: {out / 'summary.md'}; figure: {fig_path}")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="demo_rf",
        description=(
            "Seam demo of the polarimetric radiance field: generate the default dataset if "
            "missing (nesp-datagen), train the S2L2 and Duff heads, render the test views, "
            "print a side-by-side metrics table and save a figure."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", default="runs/rf_demo", help="output folder")
    parser.add_argument(
        "--config",
        default="configs/experiments/demo.yaml",
        help="experiment config (its data.root / data.generate pick the scene)",
    )
    parser.add_argument(
        "--heads",
        nargs="+",
        default=["s2l2", "duff"],
        choices=["s2l2", "duff", "duff_linear", "theta_phi"],
    )
    parser.add_argument("--all-heads", action="store_true", help="all four heads")
    parser.add_argument("--retrain", action="store_true", help="train even if a run exists")
    parser.add_argument(
        "--view",
        type=int,
        default=None,
        help="test view shown in the figure (default: the horizontal view "
        "whose ground truth is most polarized where rays cross the horizon)",
    )
    parser.add_argument("--figure", help="also copy the figure here")
    parser.add_argument(
        "--jobs", type=int, default=2, help="heads trained at once (one CPU thread each when > 1)"
    )
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="key.sub=value",
        help="config overrides for every head, e.g. train.max_seconds=120",
    )
    args = parser.parse_args(argv)
    heads = ("s2l2", "duff", "duff_linear", "theta_phi") if args.all_heads else tuple(args.heads)
    try:
        run_rf_demo(
            args.out,
            args.config,
            heads,
            tuple(args.overrides),
            args.retrain,
            args.view,
            args.figure,
            args.jobs,
        )
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"demo_rf: error: {exc}", file=sys.stderr)
        return 2
    return 0
