"""Spectral evidence (docs/spectral.md): wavelength-conditioned S2L2 and Duff fields side by
side, held-out wavelengths, and λ-conditioned against band-as-channel fields at equal time.

:func:`run_spectral_evidence` on a spectral dataset (default: the 21-band seam scene
``configs/data/spectral_seam.yaml`` through ``configs/experiments/spectral_seam.yaml``):

1. trains, as ``nesp-train`` subprocesses side by side (one CPU thread each; a finished run of
   the same config is reused), for each head:
   - ``lambda_<head>``: λ-conditioned (``model.spectral``) on every band;
   - ``channels_<head>``: band-as-channel (one head channel per band) on every band, the same
     wall-clock budget;
   - ``heldout_<head>``: λ-conditioned on every other band (the even ones), scored at the others;
   - ``channels_even_<head>``: band-as-channel on the even bands, whose images are linearly
     interpolated in λ to the odd bands (the only way such a model reaches a band it lacks);
2. scores the test split per band (``per_channel``); the held-out runs also at their training
   bands, and linear interpolation of the ground truth itself between the even bands (how far
   a perfect channel model interpolated in λ gets);
3. writes ``summary.json`` / ``summary.md`` (every table) and the figures
   ``spectral_bands.png`` (per-band s0 PSNR, Stokes PSNR, J, Jex), ``spectral_time.png``
   (held-out-view PSNR against training seconds, λ-conditioned against band-as-channel),
   ``spectral_pixels.png`` (DoP and AoLP spectra at a few pixels: ground truth, both λ heads
   at every 5 nm, both band-as-channel heads at their bands) and ``spectral_seam.png`` (the
   seam figure of one band).

Modules: :mod:`.plan` (the runs), :mod:`.heldout` (interpolation in λ, held-out scores),
:mod:`.tables` (Markdown), :mod:`.charts` (figures), :mod:`.run` (the whole evidence, its runs
through :func:`nesp_s2l2.experiments.study.run_study`).
"""

from nesp_s2l2.experiments.spectral.heldout import interpolate_bands
from nesp_s2l2.experiments.spectral.plan import EvidenceRun, evidence_runs
from nesp_s2l2.experiments.spectral.run import run_spectral_evidence
from nesp_s2l2.experiments.spectral.tables import TABLE_METRICS

__all__ = [
    "EvidenceRun",
    "evidence_runs",
    "interpolate_bands",
    "run_spectral_evidence",
    "TABLE_METRICS",
]
