"""Where a training step's time goes, measured from outside the library's code:

- :func:`profile_training_step`: one training step of an experiment config under
  torch.profiler (one thread). It builds the model of the config on its dataset, trains
  ``warmup`` steps (past the occupancy-grid warm-up, so the grid prunes as it does in a real
  run), then profiles ``steps`` training steps as :class:`nesp_s2l2.train.trainer.Trainer` runs
  them (grid schedule, ray batch, forward, loss, backward, Adam) and, right after, as many
  steps of the bare network (:class:`nesp_s2l2.train.throughput.BareMLP`) on the same number of
  samples. The report: the phases of a step (ms per step, share), the operators with the most
  self time, and the pipeline ÷ bare samples/s ratio of the profiled steps. The forward
  phases are labelled by wrapping the pipeline's stages in ``record_function`` here (the
  model carries no profiling code).
- :func:`step_part_timings`: one-thread timings of the per-ray parts of a training step outside
  the network, and the machine's matmul rate (to compare this CPU with others): the
  occupancy-grid refresh of ``sampler.grid_update_fraction`` of the cells, the trunk's density
  on 65 536 points (the bulk of a refresh), and ``sample_rays`` of ``train.batch_rays`` rays
  with and without the grid, for an untrained model of the config (docs/history.md,
  "Throughput"), and each head's fused compositing against the unfused chain. Times are means
  over ``repeats`` calls after one untimed call; compare them only within one run.

``scripts/profile_step.py`` and ``scripts/bench_step_parts.py`` are their command lines.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile, record_function

import nesp_s2l2.model.pipeline as pipeline
from nesp_s2l2.fields.heads import PolarHead, build_head
from nesp_s2l2.model.pipeline import build_model
from nesp_s2l2.render.samplers import sample_rays
from nesp_s2l2.train.config import load_config
from nesp_s2l2.train.throughput import BareMLP
from nesp_s2l2.train.trainer import Trainer

__all__ = ["PHASES", "profile_training_step", "step_part_timings"]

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
        loss = tr.model.loss(pred, rays.target, rays.mask, stats)
    with record_function("backward"):
        tr.optimizer.zero_grad(set_to_none=True)
        loss.backward()
    with record_function("optimizer"):
        tr.optimizer.step()
    tr.step += 1
    return stats["samples"]


def profile_training_step(
    config: str, overrides: list[str] = (), warmup: int = 400, steps: int = 48, title: str = ""
) -> str:
    """The markdown profile of ``steps`` training steps of the experiment ``config`` (with
    ``overrides``) after ``warmup`` untimed ones (module docstring)."""
    torch.set_num_threads(1)
    cfg = load_config(config, ["train.threads=1", "train.bare_mlp_every=0", *overrides])
    tr = Trainer(cfg, Path("runs") / "_profile", progress=False, measurements=[])
    for _ in range(warmup):
        _step(tr)
    bare = BareMLP(tr.model.field, torch.device("cpu"))  # a copy made before the labels
    _label_stages(tr.model)
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        t0 = time.perf_counter()
        samples = sum(_step(tr) for _ in range(steps))
        pipe_s = time.perf_counter() - t0
    with profile(activities=[ProfilerActivity.CPU]):  # the same profiler overhead
        bare_s = bare.seconds(samples / steps, steps)
    events = {e.key: e for e in prof.key_averages()}
    step_ms = pipe_s * 1e3 / steps
    lines = [f"# Training-step profile{': ' + title if title else ''}", ""]
    lines += [
        f"`python scripts/profile_step.py --config {config} "
        + " ".join(overrides)
        + f"` — {warmup} untimed steps, then {steps} profiled steps, one thread, "
        f"torch {torch.__version__}.",
        "",
        f"- samples / ray: {samples / steps / cfg.train.batch_rays:.1f} "
        f"({samples / steps:.0f} network samples per step of {cfg.train.batch_rays} rays)",
        f"- pipeline step: {step_ms:.1f} ms wall (profiler on); bare-MLP step on the same "
        f"samples: {bare_s * 1e3 / steps:.1f} ms → ratio {bare_s / pipe_s:.2f}",
        "",
        "| phase | ms / step | share of the step |",
        "|---|---:|---:|",
    ]
    for name in PHASES:
        if name in events:
            ms = events[name].cpu_time_total / 1e3 / steps
            lines.append(
                f"| {name.strip() if name[0] != ' ' else '↳ ' + name.strip()} "
                f"| {ms:.2f} | {ms / step_ms:.0%} |"
            )
    lines += ["", "Operators with the most self CPU time (pipeline steps):", ""]
    lines += ["| operator | calls / step | self ms / step |", "|---|---:|---:|"]
    ops = [e for e in prof.key_averages() if e.key not in PHASES]
    ops.sort(key=lambda e: e.self_cpu_time_total, reverse=True)
    for e in ops[:18]:
        per_step = e.self_cpu_time_total / 1e3 / steps
        lines.append(f"| `{e.key}` | {e.count / steps:.1f} | {per_step:.2f} |")
    return "\n".join(lines) + "\n"


def _ms(fn: Callable[[], object], repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats * 1e3


def step_part_timings(config: str, repeats: int = 10) -> None:
    """Print the timings of the parts of a step of the experiment ``config`` (module
    docstring), each a mean over ``repeats`` calls."""
    cfg = load_config(config)
    a = torch.randn(4096, 4096)
    for threads in (2, 1):
        torch.set_num_threads(threads)
        seconds = _ms(lambda: a @ a, 3) / 1e3
        print(f"4096² matmul, {threads} thread(s): {2 * 4096**3 / seconds / 1e9:.0f} GFLOP/s")
    torch.set_num_threads(1)
    box = torch.tensor([[-2.5, -2.5, -0.05], [2.5, 2.5, 1.75]])  # the singularity scene's box
    model = build_model(cfg.model, cfg.sampler, box, 3)
    gen = torch.Generator().manual_seed(0)
    model.update_grid(gen, 1.0)  # every cell estimated once, as after the grid warm-up
    fraction = cfg.sampler.grid_update_fraction
    refresh = _ms(lambda: model.update_grid(gen, fraction), repeats)
    print(
        f"grid refresh ({fraction:g} of the cells): {refresh:.1f} ms, every "
        f"{cfg.sampler.grid_update_every} steps = {refresh / cfg.sampler.grid_update_every:.1f}"
        " ms per step"
    )
    points = torch.rand(65536, 3) * 2 - 1
    with torch.no_grad():
        print(
            f"trunk density on 65 536 points: {_ms(lambda: model.field.density(points), 5):.1f} ms"
        )
    n = cfg.train.batch_rays
    origins = torch.tensor([0.0, -4.0, 1.0]).expand(n, 3).contiguous()
    dirs = torch.nn.functional.normalize(
        torch.randn(n, 3, generator=gen) * 0.2 + torch.tensor([0.0, 1.0, 0.0]), dim=-1
    )
    s = cfg.sampler.num_samples
    with_grid = _ms(
        lambda: sample_rays(origins, dirs, model.aabb, s, model.grid, True, gen), repeats
    )
    without = _ms(lambda: sample_rays(origins, dirs, model.aabb, s, None, True, gen), repeats)
    print(
        f"sample_rays, {n} rays x {s} bins: {with_grid:.1f} ms with the grid, "
        f"{without:.1f} ms without"
    )
    _compositing(repeats)


def _composite_step(composite, head, raw, z, w, ray_indices, rays, up) -> None:
    composite(head, raw, z, w, ray_indices, rays).backward(up)


def _compositing(repeats: int, samples: int = 14000, rays: int = 1024) -> None:
    """Forward + backward of each head's fused ``composite`` against the unfused chain it
    replaces (``PolarHead.composite``: ``linear``, then ``accumulate``), interleaved."""
    g = torch.Generator().manual_seed(1)
    ray_indices = torch.sort(torch.randint(rays, (samples,), generator=g))[0]
    z = torch.nn.functional.normalize(torch.randn(samples, 3, generator=g), dim=-1)
    for name in ("s2l2", "duff"):
        head = build_head(name, 3)
        raw = torch.randn(samples, head.num_outputs, generator=g).requires_grad_()
        w = torch.rand(samples, generator=g).requires_grad_()
        up = torch.randn(rays, head.num_linear, generator=g)
        ways = {"fused": type(head).composite, "unfused": PolarHead.composite}
        times = dict.fromkeys(ways, 0.0)
        for _ in range(repeats):
            for key, composite in ways.items():
                args = (composite, head, raw, z, w, ray_indices, rays, up)
                times[key] += _ms(lambda a=args: _composite_step(*a), 1)
        print(
            f"{name} compositing, {samples} samples, forward + backward: "
            f"{times['fused'] / repeats:.1f} ms fused, {times['unfused'] / repeats:.1f} ms unfused"
        )
