#!/usr/bin/env python
"""Time breakdown of one training step of an experiment config (torch.profiler, one thread).

Builds the model of ``--config`` on its dataset, trains ``--warmup`` steps (past the
occupancy-grid warm-up, so the grid prunes as it does in a real run), then profiles ``--steps``
training steps exactly as :class:`nesp_s2l2.train.trainer.Trainer` runs them (grid schedule,
ray batch, forward, loss, backward, Adam) and, right after, as many steps of the bare network
(:class:`nesp_s2l2.eval.throughput.BareMLP`) on the same number of samples. Writes a markdown
report: the phases of a step (ms per step, share), the operators with the most self time, and
the pipeline ÷ bare samples/s ratio of the profiled steps.

    python scripts/profile_step.py --config configs/experiments/demo.yaml --out docs/profiles/x.md

The forward phases are labelled by wrapping the pipeline's stages in ``record_function`` here,
in the script (the library carries no profiling code).
"""

from __future__ import annotations

import argparse
import functools
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import nesp_s2l2.model.pipeline as pipeline
from nesp_s2l2.eval.throughput import BareMLP
from nesp_s2l2.io.atomic import write_text_atomic
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.trainer import Trainer

PHASES = (
    "grid schedule",
    "ray batch",
    "forward",
    "  sample_rays",
    "  field",
    "  render_weights",
    "  head.composite",
    "  background",
    "  head.to_camera",
    "loss",
    "backward",
    "optimizer",
)


def _labelled(name: str, fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with record_function(name):
            return fn(*args, **kwargs)

    return wrapper


def _label_stages(model) -> None:
    for name in ("sample_rays", "render_weights"):
        setattr(pipeline, name, _labelled(f"  {name}", getattr(pipeline, name)))
    model.field.forward = _labelled("  field", model.field.forward)
    model.head.composite = _labelled("  head.composite", model.head.composite)
    model.head.to_camera = _labelled("  head.to_camera", model.head.to_camera)
    if model.background is not None:
        model.background.forward = _labelled("  background", model.background.forward)


def _step(tr: Trainer) -> int:
    """One training step as Trainer.train runs it, with phase labels; returns samples."""
    with record_function("grid schedule"):
        tr.model.before_train_step(tr.step, tr.grid_gen)
    with record_function("ray batch"):
        rays = tr.batcher.next_train(tr.step)
    with record_function("forward"):
        pred, stats = tr.model(rays.origins, rays.directions, rays.camera_frames, True, tr.ray_gen)
    with record_function("loss"):
        loss = tr.model.loss(pred, rays.target, rays.mask)
    with record_function("backward"):
        tr.optimizer.zero_grad(set_to_none=True)
        loss.backward()
    with record_function("optimizer"):
        tr.optimizer.step()
    tr.step += 1
    return stats["samples"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/experiments/demo.yaml")
    parser.add_argument("--out", required=True, help="markdown report")
    parser.add_argument("--warmup", type=int, default=400, help="untimed steps first")
    parser.add_argument("--steps", type=int, default=48, help="profiled steps")
    parser.add_argument("--title", default="")
    parser.add_argument("overrides", nargs="*", metavar="key.sub=value")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(args.config, ["train.threads=1", "train.bare_mlp_every=0", *args.overrides])
    tr = Trainer(cfg, Path("runs") / "_profile", progress=False, callbacks=[])
    for _ in range(args.warmup):
        _step(tr)
    bare = BareMLP(tr.model.field, torch.device("cpu"))  # a copy made before the labels
    _label_stages(tr.model)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        samples = sum(_step(tr) for _ in range(args.steps))
        pipe_s = time.perf_counter() - t0
    with profile(activities=[ProfilerActivity.CPU]):  # the same profiler overhead
        bare_s = bare.seconds(samples / args.steps, args.steps)
    events = {e.key: e for e in prof.key_averages()}
    step_ms = pipe_s * 1e3 / args.steps
    lines = [f"# Training-step profile{': ' + args.title if args.title else ''}", ""]
    lines += [
        f"`python scripts/profile_step.py --config {args.config} "
        + " ".join(args.overrides)
        + f"` — {args.warmup} untimed steps, then {args.steps} profiled steps, one thread, "
        f"torch {torch.__version__}.",
        "",
        f"- samples / ray: {samples / args.steps / cfg.train.batch_rays:.1f} "
        f"({samples / args.steps:.0f} network samples per step of {cfg.train.batch_rays} rays)",
        f"- pipeline step: {step_ms:.1f} ms wall (profiler on); bare-MLP step on the same "
        f"samples: {bare_s * 1e3 / args.steps:.1f} ms → ratio {bare_s / pipe_s:.2f}",
        "",
        "| phase | ms / step | share of the step |",
        "|---|---:|---:|",
    ]
    for name in PHASES:
        if name in events:
            ms = events[name].cpu_time_total / 1e3 / args.steps
            lines.append(
                f"| {name.strip() if name[0] != ' ' else '↳ ' + name.strip()} "
                f"| {ms:.2f} | {ms / step_ms:.0%} |"
            )
    lines += ["", "Operators with the most self CPU time (pipeline steps):", ""]
    lines += ["| operator | calls / step | self ms / step |", "|---|---:|---:|"]
    ops = [e for e in prof.key_averages() if e.key not in PHASES]
    ops.sort(key=lambda e: e.self_cpu_time_total, reverse=True)
    for e in ops[:18]:
        per_step = e.self_cpu_time_total / 1e3 / args.steps
        lines.append(f"| `{e.key}` | {e.count / args.steps:.1f} | {per_step:.2f} |")
    write_text_atomic(Path(args.out), "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
