"""Throughput of the training pipeline against the bare network: an optional measurement that
rides along a training run (a :class:`~nesp_s2l2.train.callbacks.Measurement`).

Every ``every`` training steps (after the occupancy-grid warm-up), :class:`ThroughputProbe`
trains a bare copy of ``model.field`` (same module: encodings, trunk, skip, view branch) in
plain torch on as many random samples as the last steps evaluated per step, and times it.
Probing between training steps means both rates see the same machine load (the CPU may be
shared), so their ratio is meaningful:

    throughput_ratio = (pipeline samples / pipeline seconds) ÷ (bare samples / bare seconds)

per process (under DDP: one rank's pipeline against one bare process).
"""

from __future__ import annotations

import copy
import time
from typing import Any

import torch

from nesp_s2l2.model.optim import adam
from nesp_s2l2.train.callbacks import Measurement

__all__ = ["BareMLP", "ThroughputProbe"]


class BareMLP:
    """A bare copy of a radiance field trained with the pipeline's Adam
    (:func:`nesp_s2l2.model.adam`) on MSE to random targets.

    Args:
        field: the :class:`~nesp_s2l2.fields.RadianceField` to copy (``field(x, d)`` → σ, raw).
        device: where the copy runs.
    """

    def __init__(self, field: torch.nn.Module, device: torch.device) -> None:
        self.field = copy.deepcopy(field).to(device).train()
        self.opt = adam(self.field.parameters(), 1e-4)  # the same optimizer as the pipeline
        self.device = device
        self.size = 0
        self.x = self.d = self.target = None

    def _inputs(self, n: int) -> None:
        if n > self.size:
            g = torch.Generator().manual_seed(0)
            self.size = int(n * 1.25) + 1
            self.x = (torch.rand(self.size, 3, generator=g) * 2 - 1).to(self.device)
            d = torch.randn(self.size, 3, generator=g)
            self.d = torch.nn.functional.normalize(d, dim=-1).to(self.device)
            k = self.field.num_outputs + 1
            self.target = torch.rand(self.size, k, generator=g).to(self.device)
            # a spectral field: one wavelength per sample, as the pipeline trains it
            self.wl = (450.0 + 200.0 * torch.rand(self.size, 1, generator=g)).to(self.device)

    def _step(self, n: int) -> None:
        if getattr(self.field, "spectral", False):
            sigma, raw = self.field(self.x[:n], self.d[:n], self.wl[:n])
            raw = raw[:, 0]
        else:
            sigma, raw = self.field(self.x[:n], self.d[:n])
        loss = ((torch.cat((sigma[:, None], raw), -1) - self.target[:n]) ** 2).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()

    def seconds(self, n: int, repeats: int = 2) -> float:
        """Wall time of ``repeats`` bare training steps on ``n`` samples (after one untimed)."""
        n = max(1, int(n))
        self._inputs(n)
        self._step(n)
        if self.device.type == "cuda":
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(repeats):
            self._step(n)
        if self.device.type == "cuda":
            torch.cuda.synchronize()
        return time.perf_counter() - t0


class ThroughputProbe(Measurement):
    """Trainer measurement: pipeline samples/s in the windows before each bare-network timing.

    Args:
        every: training steps between timings (after the grid warm-up).
        repeats: bare steps per timing.
    """

    name = "throughput"

    def __init__(self, every: int = 50, repeats: int = 2) -> None:
        if every < 1:
            raise ValueError(f"ThroughputProbe: every = {every!r}: must be positive")
        self.every = every
        self.repeats = repeats
        self.bare: BareMLP | None = None
        self.stats = {
            "pipe_samples": 0,
            "pipe_seconds": 0.0,
            "bare_samples": 0,
            "bare_seconds": 0.0,
        }
        self._window = [0, 0.0, 0]  # samples, seconds, steps since the last timing

    def on_step(self, trainer: Any, samples: int, seconds: float) -> None:
        """After one training step that evaluated ``samples`` network samples in ``seconds``."""
        if trainer.model.warming_up:
            return
        w = self._window
        w[0] += samples
        w[1] += seconds
        w[2] += 1
        if w[2] < self.every:
            return
        if self.bare is None:
            self.bare = BareMLP(trainer.model.field, trainer.device)
        per_step = w[0] / w[2]
        bare = self.bare.seconds(per_step, self.repeats)
        st = self.stats
        st["pipe_samples"] += w[0]
        st["pipe_seconds"] += w[1]
        st["bare_seconds"] += bare * w[2] / self.repeats
        st["bare_samples"] += w[0]
        self._window = [0, 0.0, 0]

    def metrics(self) -> dict:
        """``throughput_ratio`` and both rates, or ``throughput_ratio: None`` with the reason in
        ``throughput_unavailable`` when no timing window was completed."""
        st = self.stats
        if st["bare_seconds"] <= 0 or st["pipe_seconds"] <= 0 or st["bare_samples"] <= 0:
            return {
                "throughput_ratio": None,
                "throughput_unavailable": (
                    f"no probe window completed ({self.every} training steps after the "
                    "occupancy-grid warm-up with samples are needed per window)"
                ),
            }
        pipe = st["pipe_samples"] / st["pipe_seconds"]
        bare = st["bare_samples"] / st["bare_seconds"]
        return {
            "pipeline_samples_per_second_probed": pipe,
            "bare_mlp_samples_per_second": bare,
            "throughput_ratio": pipe / bare,
        }

    def state_dict(self) -> dict:
        return {"stats": dict(self.stats)}

    def load_state_dict(self, state: dict) -> None:
        self.stats.update(state.get("stats", {}))
