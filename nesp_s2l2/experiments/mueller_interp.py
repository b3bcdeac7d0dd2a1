"""A tabulated pBRDF interpolated near frame-field singularities (docs/mueller.md, Application 1).

A pBRDF evaluator ``fn`` (signature of :data:`nesp_s2l2.mueller_table.MuellerFunction`: local
directions, normal +z, frame_in z = −ω_i, frame_out z = ω_o) is tabulated on θφ node grids
(:class:`nesp_s2l2.mueller_table.MuellerTable`) and evaluated between the nodes four ways:

- ``theta_phi``: 4 × 4 entries interpolated in θφ frames (singular at the world poles ±ẑ);
- ``duff``: the same in Duff frames (singular across the world xy-plane);
- ``frame_free``: M̃ = A(F_o) M A(F_i)ᵀ interpolated, read out with from_s2l2_mueller;
- ``frame_free_renorm``: the same with the spin-2 rows/columns renormalized.

Error: ‖M_interp − M_exact‖_F with both in the SAME pair of frames (the lookup's output frames;
the Frobenius norm is unchanged by turning either frame about its z, so the error does not
depend on which frames), divided by the largest ‖M‖_F over the table's nodes (relative to the
table's max norm, not to ‖M_exact‖, which vanishes far from the lobe).

Singular-set distances use WORLD directions (the table's normal is tilted by ``tilt_deg``
about world y, so both sets cross the outgoing hemisphere): θφ: angle to the nearer of ±ẑ,
acos|z|; Duff: |asin z|. Where ω_i varies (set-up ii) the distance of a pair is the smaller
of those of ω_o and of −ω_i (the incident light's direction of travel).

Set-ups: (i) fixed ω_i, ω_o on an equirect grid over the hemisphere (map queries for the
figure) plus queries concentrated within 10° of either singular set (statistics);
(ii) a coarse grid over both ω_i and ω_o, random query pairs, again with extra ones near
the singular sets.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from nesp_s2l2.frames import duff_frame
from nesp_s2l2.io.atomic import save_figure_atomic, write_json_atomic, write_text_atomic
from nesp_s2l2.mueller_table import (
    DirectionGrid,
    MuellerFunction,
    MuellerTable,
    transport,
)
from nesp_s2l2.rotations import rot_y, rot_z

__all__ = [
    "METHODS",
    "BIN_EDGES_DEG",
    "StudySpec",
    "SetupResult",
    "ANALYTIC_BSDFS",
    "analytic_evaluator",
    "regularized",
    "singular_distances",
    "run_setup",
    "run_study",
    "binned_table",
    "summary_markdown",
    "plot_study",
    "write_study",
    "storage_benchmark",
]

#: method → (storage frame field, lookup method, renormalize)
METHODS: dict[str, tuple[str, str, bool]] = {
    "theta_phi": ("theta_phi", "frame", False),
    "duff": ("duff", "frame", False),
    "frame_free": ("duff", "frame_free", False),
    "frame_free_renorm": ("duff", "frame_free", True),
}
FRAME_METHODS = ("theta_phi", "duff")
FREE_METHODS = ("frame_free", "frame_free_renorm")
BIN_EDGES_DEG = (0.0, 1.0, 2.0, 5.0, 10.0, 30.0, 180.0)
BIN_LABELS = ("0-1°", "1-2°", "2-5°", "5-10°", "10-30°", ">30°")
D = torch.float64
WI_MODES = ("fixed", "pole", "plane")
#: Queries whose exact ‖M‖_F is at least this share of the largest node norm count as lit.
LIT_SHARE = 0.1


@dataclass(frozen=True)
class StudySpec:
    """Sizes of the study. Grid steps are 90°/(n_theta − 1) in θ and 360°/n_phi in φ."""

    tilt_deg: float = 40.0
    #: ω_i of set-up (i): "fixed" (wi_theta_deg, wi_phi_deg), "pole" (its mirror direction is
    #: the world pole, so the specular lobe sits on the θφ singularity) or "plane" (its mirror
    #: direction lies on the world xy-plane where the Duff frame's jump turns Stokes vectors
    #: by 180°, so the lobe sits on the Duff seam at its strongest).
    wi_mode: str = "fixed"
    wi_theta_deg: float = 30.0
    wi_phi_deg: float = 0.0
    grid1: tuple[int, int] = (19, 72)  # set-up (i) ω_o grid: 5° steps
    map1: tuple[int, int] = (90, 360)  # set-up (i) equirect query map (cell centres)
    near1: int = 3000  # set-up (i) extra queries near each singular set
    grid2: tuple[int, int] = (10, 36)  # set-up (ii) ω_i and ω_o grids: 10° steps
    queries2: int = 12000  # set-up (ii) random pairs
    near2: int = 3000  # set-up (ii) extra pairs near each singular set
    seed: int = 0
    world_yaw_deg: float = 0.0  # an extra world rotation about world z (moves no singular set)

    def __post_init__(self) -> None:
        if self.wi_mode not in WI_MODES:
            raise ValueError(f"wi_mode: expected one of {WI_MODES}, got {self.wi_mode!r}")
        if not 0.0 <= self.tilt_deg < 90.0:
            raise ValueError(f"tilt_deg: expected a value in [0, 90), got {self.tilt_deg!r}")
        if not 0.0 <= self.wi_theta_deg < 90.0:
            raise ValueError(
                f"wi_theta_deg: expected a value in [0, 90), got {self.wi_theta_deg!r}"
            )
        for name in ("grid1", "map1", "grid2"):
            n_t, n_p = getattr(self, name)
            if n_t < 2 or n_p < 2:
                raise ValueError(f"{name}: need at least 2 × 2 nodes, got {(n_t, n_p)}")
        for name in ("near1", "queries2", "near2"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: expected a count >= 0, got {getattr(self, name)}")

    @property
    def to_world(self) -> torch.Tensor:
        """Local → world: Rz(world_yaw) · Ry(tilt): the normal tilted by ``tilt_deg``."""
        return rot_z(math.radians(self.world_yaw_deg)) @ rot_y(math.radians(self.tilt_deg))


@dataclass
class SetupResult:
    """Per-query errors of one set-up: ``errors[method]`` ``(Q,)``, distances ``(Q,)`` (deg),
    ``is_map`` ``(Q,)`` bool (the equirect map queries, set-up i), ``wo`` ``(Q, 3)`` local."""

    name: str
    errors: dict[str, torch.Tensor]
    dist_theta_phi: torch.Tensor
    dist_duff: torch.Tensor
    wo: torch.Tensor
    is_map: torch.Tensor
    map_shape: tuple[int, int] | None
    scale: float
    exact_norm: torch.Tensor  # (Q,) ‖M_exact‖_F / scale
    pairs: int
    seconds: dict[str, float] = field(default_factory=dict)
    invariance: float = 0.0


#: Library-only stand-ins of the studied BSDFs (:func:`nesp_s2l2.mueller_table.analytic_pbrdf`).
ANALYTIC_BSDFS: dict[str, dict[str, Any]] = {
    "pplastic": {"eta": 1.5, "roughness": 0.35, "diffuse": 0.2},
    "roughconductor": {"eta": complex(0.4, 2.5), "roughness": 0.3, "diffuse": 0.0},
}


def analytic_evaluator(bsdf: str) -> MuellerFunction:
    """The library-only pBRDF standing in for Mitsuba's ``bsdf`` (a key of ANALYTIC_BSDFS)."""
    from functools import partial

    from nesp_s2l2.mueller_table import analytic_pbrdf

    if bsdf not in ANALYTIC_BSDFS:
        raise ValueError(f"bsdf: expected one of {sorted(ANALYTIC_BSDFS)}, got {bsdf!r}")
    return partial(analytic_pbrdf, **ANALYTIC_BSDFS[bsdf])


def regularized(fn: MuellerFunction, eps: float = 1e-7) -> MuellerFunction:
    """``fn`` with non-finite results (e.g. Mitsuba's pplastic at ω_o = ω_i, where its s/p
    basis is undefined although M is continuous) replaced by fn at ω_o turned by ``eps`` rad,
    re-expressed in the requested frames (:func:`nesp_s2l2.mueller_table.transport`, exact
    to O(eps²)). The wrapper counts the replaced pairs in ``.replaced``."""

    def wrapped(wi, wo, frame_in, frame_out):
        m = torch.as_tensor(np.asarray(fn(wi, wo, frame_in, frame_out)), dtype=D).clone()
        bad = ~torch.isfinite(m).all(dim=-1).all(dim=-1)
        if bool(bad.any()):
            wo_b = torch.as_tensor(wo, dtype=D)[bad]
            side = frame_out[bad][..., :, 0]
            wo_p = _unit(wo_b + eps * torch.as_tensor(side, dtype=D))
            f_p = duff_frame(wo_p)
            m_p = torch.as_tensor(np.asarray(fn(wi[bad], wo_p, frame_in[bad], f_p)), dtype=D)
            m[bad] = transport(f_p, frame_out[bad]) @ m_p
            wrapped.replaced += int(bad.sum())  # type: ignore[attr-defined]
        return m

    wrapped.replaced = 0  # type: ignore[attr-defined]
    return wrapped


def singular_distances(
    directions: torch.Tensor, to_world: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(θφ distance, Duff distance) in degrees of local directions of travel ``(..., 3)``."""
    z = (directions @ to_world.T)[..., 2].clamp(-1.0, 1.0)
    return torch.rad2deg(torch.acos(z.abs())), torch.rad2deg(torch.asin(z).abs())


def _unit(v: torch.Tensor) -> torch.Tensor:
    return v / torch.linalg.vector_norm(v, dim=-1, keepdim=True)


def _sph(theta: torch.Tensor, phi: torch.Tensor) -> torch.Tensor:
    return torch.stack((theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()), dim=-1)


def _upper_uniform(n: int, g: torch.Generator) -> torch.Tensor:
    d = torch.randn(n, 3, generator=g, dtype=D)
    d[:, 2] = d[:, 2].abs()
    return _unit(d)


def _near_singular(
    n: int, to_world: torch.Tensor, g: torch.Generator, sign: float = 1.0
) -> torch.Tensor:
    """Local directions, ``sign`` · d in the upper hemisphere, half within 10° of the world
    poles and half within 10° of the world xy-plane, distances uniform in [0, 10°]."""
    half = n // 2
    world_z = torch.tensor([0.0, 0.0, 1.0], dtype=D)
    pole = sign * (to_world.T @ world_z)  # local world pole, on the side ``sign`` points to
    pole = pole if float(pole[2]) > 0 else -pole
    dist = torch.deg2rad(torch.rand(half, generator=g, dtype=D) * 10.0)
    az = torch.rand(half, generator=g, dtype=D) * 2 * math.pi
    a = _unit(torch.linalg.cross(pole, torch.tensor([0.0, 1.0, 0.0], dtype=D), dim=0))
    b = torch.linalg.cross(pole, a, dim=0)
    near_pole = dist.cos()[:, None] * pole + dist.sin()[:, None] * (
        az.cos()[:, None] * a + az.sin()[:, None] * b
    )
    # Near the plane: uniform upper directions, pushed to a random |asin z_world| in [0, 10°].
    d = _upper_uniform(4 * (n - half), g) @ to_world.T  # world
    lat = torch.deg2rad(torch.rand(d.shape[0], generator=g, dtype=D) * 10.0)
    lat = lat * torch.where(torch.rand(d.shape[0], generator=g, dtype=D) < 0.5, -1.0, 1.0)
    horiz = _unit(d[:, :2])
    d = torch.cat((lat.cos()[:, None] * horiz, lat.sin()[:, None]), dim=-1) @ to_world
    d = d[sign * d[:, 2] > 0.02][: n - half]
    out = torch.cat((near_pole, d))
    return sign * out


def _evaluate(
    table_by_field: dict[str, MuellerTable],
    fn: MuellerFunction,
    wi: torch.Tensor,
    wo: torch.Tensor,
) -> tuple[dict[str, torch.Tensor], float, dict[str, float], torch.Tensor]:
    """Absolute Frobenius errors per method; returns (errors, frame-free invariance, seconds,
    ‖M_exact‖_F per query)."""
    errors: dict[str, torch.Tensor] = {}
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    ref = table_by_field["duff"]
    q_in, q_out = ref.query_frames(wi, wo)  # Duff frames at the queries
    exact = torch.as_tensor(np.asarray(fn(wi, wo, q_in, q_out)), dtype=D)
    tp_in, tp_out = table_by_field["theta_phi"].query_frames(wi, wo)
    exact_tp = transport(q_out, tp_out) @ exact @ transport(tp_in, q_in)
    seconds["exact"] = time.perf_counter() - t0
    for name, (storage_field, method, renormalize) in METHODS.items():
        t0 = time.perf_counter()
        m, _, _ = table_by_field[storage_field].lookup(
            wi,
            wo,
            method,
            q_in if method == "frame_free" else None,
            q_out if method == "frame_free" else None,
            renormalize,
        )
        target = exact_tp if storage_field == "theta_phi" and method == "frame" else exact
        errors[name] = torch.linalg.matrix_norm(m - target)
        seconds[name] = time.perf_counter() - t0
    # The frame-free result must not depend on the storage frame field.
    m_tp = table_by_field["theta_phi"].lookup(wi, wo, "frame_free", q_in, q_out)[0]
    m_duff = ref.lookup(wi, wo, "frame_free", q_in, q_out)[0]
    return errors, float((m_tp - m_duff).abs().max()), seconds, torch.linalg.matrix_norm(exact)


def _tables(
    fn: MuellerFunction, grid_in: DirectionGrid, grid_out: DirectionGrid, to_world: torch.Tensor
) -> tuple[dict[str, MuellerTable], float]:
    t0 = time.perf_counter()
    duff = MuellerTable.from_function(fn, grid_in, grid_out, "duff", to_world)
    # The θφ table holds the same physical matrices, re-expressed (no second evaluation).
    tp = MuellerTable(
        grid_in, grid_out, torch.zeros(grid_in.size, grid_out.size, 4, 4), "theta_phi", to_world
    )
    assert duff.mueller is not None and tp.mueller is not None
    tp.mueller = (
        transport(duff.frames_out, tp.frames_out)[None]
        @ duff.mueller
        @ transport(tp.frames_in, duff.frames_in)[:, None]
    )
    return {"duff": duff, "theta_phi": tp}, time.perf_counter() - t0


def _mirror(d: torch.Tensor) -> torch.Tensor:
    """The mirror direction of local ``d`` about the normal +z."""
    return torch.stack((-d[0], -d[1], d[2]))


def incident_direction(spec: StudySpec) -> torch.Tensor:
    """Local ω_i ``(3,)`` of set-up (i) for ``spec.wi_mode``.

    The Duff frames on the two sides of the world xy-plane, at world azimuth a, differ by a
    turn of π − 2a about z, which turns Stokes vectors by 4a: the seam vanishes at a = 0°,
    90°, … and flips the linear polarization (a 180° turn of (s1, s2)) at a = 45°, 135°, ….
    "plane" mirrors the plane direction at one of those four azimuths that lies highest over
    the tilted surface.
    """
    if spec.wi_mode == "fixed":
        return _sph(
            torch.tensor(math.radians(spec.wi_theta_deg), dtype=D),
            torch.tensor(math.radians(spec.wi_phi_deg), dtype=D),
        )
    to_world = spec.to_world
    if spec.wi_mode == "pole":
        pole = to_world.T @ torch.tensor([0.0, 0.0, 1.0], dtype=D)
        return _mirror(pole if float(pole[2]) > 0 else -pole)
    azimuths = torch.deg2rad(torch.tensor([45.0, 135.0, 225.0, 315.0], dtype=D))
    on_plane = torch.stack((azimuths.cos(), azimuths.sin(), torch.zeros_like(azimuths)), -1)
    local = on_plane @ to_world  # rows: to_worldᵀ · d
    return _mirror(local[int(local[:, 2].argmax())])


def run_setup(fn: MuellerFunction, spec: StudySpec, setup: str) -> SetupResult:
    """Run set-up ``"i"`` (fixed ω_i) or ``"ii"`` (grid over both)."""
    g = torch.Generator().manual_seed(spec.seed)
    to_world = spec.to_world
    if setup == "i":
        wi_dir = incident_direction(spec)
        grid_in = DirectionGrid.single(wi_dir)
        grid_out = DirectionGrid.hemisphere(*spec.grid1)
        n_t, n_p = spec.map1
        theta = (torch.arange(n_t, dtype=D) + 0.5) * (math.pi / 2) / n_t
        phi = (torch.arange(n_p, dtype=D) + 0.5) * (2 * math.pi) / n_p
        tt, pp = torch.meshgrid(theta, phi, indexing="ij")
        wo_map = _sph(tt.reshape(-1), pp.reshape(-1))
        wo_near = _near_singular(spec.near1, to_world, g)
        wo = torch.cat((wo_map, wo_near))
        wi = grid_in.directions().reshape(1, 3).expand_as(wo).contiguous()
        is_map = torch.arange(wo.shape[0]) < wo_map.shape[0]
        map_shape: tuple[int, int] | None = (n_t, n_p)
    elif setup == "ii":
        grid_in = grid_out = DirectionGrid.hemisphere(*spec.grid2)
        n, m = spec.queries2, spec.near2
        wo = torch.cat((_upper_uniform(n, g), _near_singular(m, to_world, g), _upper_uniform(m, g)))
        wi_near = -_near_singular(m, to_world, g, sign=-1.0)  # −ω_i near the singular sets
        wi = torch.cat((_upper_uniform(n + m, g), wi_near[:m]))
        k = min(wo.shape[0], wi.shape[0])
        wo, wi = wo[:k], wi[:k]
        is_map = torch.zeros(k, dtype=torch.bool)
        map_shape = None
    else:
        raise ValueError(f"setup: expected 'i' or 'ii', got {setup!r}")
    tables, build_s = _tables(fn, grid_in, grid_out, to_world)
    errors, invariance, seconds, exact_norm = _evaluate(tables, fn, wi, wo)
    seconds["tabulate"] = build_s
    duff = tables["duff"]
    assert duff.mueller is not None
    scale = float(torch.linalg.matrix_norm(duff.mueller).amax())
    errors = {k: v / scale for k, v in errors.items()}
    tp_o, duff_o = singular_distances(wo, to_world)
    if setup == "ii":
        tp_i, duff_i = singular_distances(-wi, to_world)
        tp_o, duff_o = torch.minimum(tp_o, tp_i), torch.minimum(duff_o, duff_i)
    return SetupResult(
        name=setup,
        errors=errors,
        dist_theta_phi=tp_o,
        dist_duff=duff_o,
        wo=wo,
        is_map=is_map,
        map_shape=map_shape,
        scale=scale,
        exact_norm=exact_norm / scale,
        pairs=grid_in.size * grid_out.size,
        seconds=seconds,
        invariance=invariance,
    )


def _bin_stats(err: torch.Tensor, dist: torch.Tensor) -> list[dict[str, Any]]:
    rows = []
    for k, label in enumerate(BIN_LABELS):
        sel = (dist >= BIN_EDGES_DEG[k]) & (dist < BIN_EDGES_DEG[k + 1])
        e = err[sel]
        rows.append(
            {
                "bin": label,
                "n": int(sel.sum()),
                "median": float(e.median()) if e.numel() else float("nan"),
                "p95": float(torch.quantile(e, 0.95)) if e.numel() else float("nan"),
            }
        )
    return rows


def binned_table(result: SetupResult) -> dict[str, Any]:
    """Binned errors per singular set and method, the within-5° ratios and target checks."""
    out: dict[str, Any] = {"bins": {}, "ratio_within_5deg": {}, "checks": {}}
    for set_name, dist in (("theta_phi", result.dist_theta_phi), ("duff", result.dist_duff)):
        out["bins"][set_name] = {m: _bin_stats(e, dist) for m, e in result.errors.items()}
        ratios = {}
        for subset, sel in (
            ("all", dist < 5.0),
            ("lit", (dist < 5.0) & (result.exact_norm >= LIT_SHARE)),
        ):
            if not bool(sel.any()):
                continue
            own = result.errors[set_name][sel]
            for free in FREE_METHODS:
                e_free = result.errors[free][sel]
                ratios[f"{set_name}/{free} ({subset})"] = {
                    "median_ratio": float(own.median() / e_free.median()),
                    "p95_ratio": float(torch.quantile(own, 0.95) / torch.quantile(e_free, 0.95)),
                    "n": int(sel.sum()),
                }
        out["ratio_within_5deg"][set_name] = ratios
    checks = {}
    for free in FREE_METHODS:
        for framed in FRAME_METHODS:
            ef, eb = result.errors[free], result.errors[framed]
            worse = ef > eb * (1 + 1e-9) + 1e-12
            checks[f"{free}<={framed}"] = {
                "fraction_of_queries_where_frame_free_is_worse": float(worse.float().mean()),
                "max_excess_over_frame_based": float((ef - eb).amax()),
                "bins_where_median_worse": [
                    f"{set_name}:{r['bin']}"
                    for set_name in ("theta_phi", "duff")
                    for r, rb in zip(
                        out["bins"][set_name][free], out["bins"][set_name][framed], strict=True
                    )
                    if r["n"] and r["median"] > rb["median"]
                ],
            }
    out["checks"] = checks
    out["max_error"] = {m: float(e.amax()) for m, e in result.errors.items()}
    return out


def run_study(fn: MuellerFunction, spec: StudySpec | None = None) -> dict[str, SetupResult]:
    """Both set-ups."""
    spec = StudySpec() if spec is None else spec
    return {s: run_setup(fn, spec, s) for s in ("i", "ii")}


def summary_markdown(results: dict[str, SetupResult], spec: StudySpec, label: str) -> str:
    """Markdown: binned median / p95 per method, the within-5° ratios, the target checks."""
    lines = [
        f"# Mueller-table interpolation study: {label}",
        "",
        f"Normal tilted {spec.tilt_deg:g}° against world z. Error: ‖M_interp − M_exact‖_F in the "
        "same frames / max node ‖M‖_F. Distances from WORLD singular sets (θφ: poles ±z; "
        "Duff: xy-plane); set-up (ii): the smaller of ω_o's and −ω_i's.",
        "",
    ]
    for name, res in results.items():
        tab = binned_table(res)
        if name == "i":
            wi_t, wi_p = _local_angles(incident_direction(spec))
            desc = (
                f"fixed ω_i ({spec.wi_mode}: local θ={float(wi_t):.1f}°, φ={float(wi_p):.1f}°), "
                f"ω_o grid {spec.grid1}"
            )
        else:
            desc = f"ω_i and ω_o grids {spec.grid2}"
        lines += [
            f"## Set-up ({name}): {desc}, {res.errors['frame_free'].numel()} queries, "
            f"{res.pairs} node pairs",
            "",
            f"Frame-free invariance to the storage frame field: max |Δ| = {res.invariance:.2e}.",
            "",
        ]
        for set_name in ("theta_phi", "duff"):
            lines += [
                f"Distance from the {set_name} singular set — median / p95 per bin:",
                "",
                "| method | " + " | ".join(BIN_LABELS) + " |",
                "|---|" + "---:|" * len(BIN_LABELS),
            ]
            for method, rows in tab["bins"][set_name].items():
                cells = " | ".join(f"{r['median']:.2e} / {r['p95']:.2e} (n={r['n']})" for r in rows)
                lines.append(f"| {method} | {cells} |")
            lines.append("")
        lines += [
            "Ratio frame-based / frame-free within 5° of its own singular set (all queries, and "
            f"the lit ones: exact ‖M‖_F ≥ {LIT_SHARE:g} × the largest node norm):",
            "",
        ]
        for ratios in tab["ratio_within_5deg"].values():
            for key, r in ratios.items():
                lines.append(
                    f"- {key}: median ×{r['median_ratio']:.3g}, p95 ×{r['p95_ratio']:.3g} "
                    f"(n={r['n']})"
                )
        lines += ["", "Target 'frame-free ≤ frame-based everywhere':", ""]
        for key, c in tab["checks"].items():
            lines.append(
                f"- {key}: worse at {100 * c['fraction_of_queries_where_frame_free_is_worse']:.1f}%"
                f" of queries (max excess {c['max_excess_over_frame_based']:.2e}); bins with a "
                f"worse median: {', '.join(c['bins_where_median_worse']) or 'none'}"
            )
        lines.append("")
    return "\n".join(lines) + "\n"


def _local_angles(d: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    theta = torch.rad2deg(torch.atan2(torch.linalg.vector_norm(d[..., :2], dim=-1), d[..., 2]))
    phi = torch.rad2deg(torch.remainder(torch.atan2(d[..., 1], d[..., 0]), 2 * math.pi))
    return theta.numpy(), phi.numpy()


def plot_study(results: dict[str, SetupResult], spec: StudySpec, label: str):  # -> Figure
    """Error maps over the ω_o hemisphere (set-up i) per method with the singular curves, and
    the 95th percentile of the error against distance from each singular set (both set-ups:
    a frame's seam corrupts the cells it crosses, a tail that medians over a whole bin hide)."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 8.2))
    gs = fig.add_gridspec(2, 4, height_ratios=[1.0, 1.0], hspace=0.42)
    res = results["i"]
    assert res.map_shape is not None
    n_t, n_p = res.map_shape
    sel = res.is_map
    maps = {m: e[sel].reshape(n_t, n_p).numpy() for m, e in res.errors.items()}
    vmax = max(float(v.max()) for v in maps.values())
    vmin = max(vmax * 1e-6, min(float(v[v > 0].min()) for v in maps.values()))
    world_z = (res.wo[sel] @ spec.to_world.T)[:, 2].reshape(n_t, n_p).numpy()
    pole_local = spec.to_world.T @ torch.tensor([0.0, 0.0, 1.0], dtype=D)
    pt, pp = _local_angles(pole_local)
    extent = (0.0, 360.0, 90.0, 0.0)
    image = None
    for k, (method, img) in enumerate(maps.items()):
        ax = fig.add_subplot(gs[0, k])
        image = ax.imshow(
            np.clip(img, vmin, None),
            extent=extent,
            aspect="auto",
            cmap="magma",
            norm=LogNorm(vmin=vmin, vmax=vmax),
        )
        theta_c = np.linspace(0, 90, n_t, endpoint=False) + 45 / n_t
        phi_c = np.linspace(0, 360, n_p, endpoint=False) + 180 / n_p
        ax.contour(phi_c, theta_c, world_z, levels=[0.0], colors="cyan", linewidths=1.0)
        ax.plot([pp], [pt], "o", mfc="none", mec="lime", ms=9, mew=1.5)
        ax.set_title(f"{method}\nmax {img.max():.2e}", fontsize=9)
        ax.set_xlabel("φ_o (local, deg)")
        if k == 0:
            ax.set_ylabel("θ_o (local, deg)")
    if image is not None:
        fig.colorbar(image, ax=fig.axes[:4], shrink=0.85, label="relative Frobenius error")
    centers = [0.5, 1.5, 3.5, 7.5, 20.0, 60.0]
    for col, (setup, set_name) in enumerate(
        [("i", "theta_phi"), ("i", "duff"), ("ii", "theta_phi"), ("ii", "duff")]
    ):
        ax = fig.add_subplot(gs[1, col])
        r = results[setup]
        dist = r.dist_theta_phi if set_name == "theta_phi" else r.dist_duff
        for method, e in r.errors.items():
            p95 = [row["p95"] for row in _bin_stats(e, dist)]
            ax.plot(centers, p95, "o-", label=method, lw=1.3, ms=4)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"distance from {set_name} singular set (deg)")
        ax.set_title(f"set-up ({setup}): 95th percentile of the error per bin", fontsize=9)
        ax.grid(alpha=0.3, which="both")
        if col == 0:
            ax.set_ylabel("relative Frobenius error")
            ax.legend(fontsize=7)
    fig.suptitle(
        f"Tabulated pBRDF interpolation, {label}: normal tilted {spec.tilt_deg:g}°; cyan: Duff "
        "plane (world z = 0), green ring: θφ pole (world +z)",
        fontsize=10,
    )
    return fig


def storage_benchmark(
    fn: MuellerFunction, n_queries: int = 100_000, grid: tuple[int, int] = (10, 36), seed: int = 0
) -> dict[str, Any]:
    """Memory (bytes per pair, total) and frame-free lookup time per million pairs, compact vs
    full storage, on a grid × grid table (ω_i and ω_o both varying)."""
    g = torch.Generator().manual_seed(seed)
    grid_t = DirectionGrid.hemisphere(*grid)
    wi, wo = _upper_uniform(n_queries, g), _upper_uniform(n_queries, g)
    out: dict[str, Any] = {
        "grid": list(grid),
        "queries": n_queries,
        "threads": torch.get_num_threads(),
    }
    results = {}
    for storage in ("compact", "full"):
        table = MuellerTable.from_function(fn, grid_t, grid_t, "duff", storage=storage)
        table.lookup(wi[:1000], wo[:1000], "frame_free")  # warm-up
        t0 = time.perf_counter()
        m = table.lookup(wi, wo, "frame_free")[0]
        dt = time.perf_counter() - t0
        results[storage] = m
        per_pair = table.mueller if table.mueller is not None else table.mueller_ff
        assert per_pair is not None
        out[storage] = {
            "numbers_per_pair": table.numbers_per_pair(),
            "bytes_per_pair": per_pair.element_size() * per_pair[0, 0].numel(),
            "table_bytes": table.nbytes,
            "pairs": grid_t.size**2,
            "seconds_per_million_lookups": dt * 1e6 / n_queries,
        }
    out["max_abs_difference"] = float((results["compact"] - results["full"]).abs().max())
    return out


def _to_json(results: dict[str, SetupResult], spec: StudySpec, label: str) -> dict[str, Any]:
    return {
        "label": label,
        "spec": {k: getattr(spec, k) for k in spec.__dataclass_fields__},
        "error": (
            "Frobenius norm of M_interp - M_exact in the same frames / max node Frobenius norm"
        ),
        "setups": {
            name: {
                "queries": int(r.errors["frame_free"].numel()),
                "node_pairs": r.pairs,
                "scale_max_node_norm": r.scale,
                "frame_free_storage_field_invariance": r.invariance,
                "seconds": r.seconds,
                **binned_table(r),
            }
            for name, r in results.items()
        },
    }


def write_study(
    results: dict[str, SetupResult],
    spec: StudySpec,
    out_dir: str | os.PathLike[str],
    label: str,
    figure: str | os.PathLike[str] | None = None,
    extra: dict[str, Any] | None = None,
    dpi: int = 90,
) -> dict[str, Path]:
    """Write ``mueller_interp_<label>.json`` / ``.md`` (and the figure) atomically."""
    out = Path(out_dir)
    data = _to_json(results, spec, label)
    md = summary_markdown(results, spec, label)
    if extra:
        data.update(extra)
        if "storage" in extra:
            s = extra["storage"]
            md += f"## Storage (frame-free lookup, ω_i and ω_o grids {s['grid']})\n\n"
            for k in ("compact", "full"):
                md += (
                    f"- {k}: {s[k]['numbers_per_pair']} numbers ({s[k]['bytes_per_pair']} B) per "
                    f"pair, table {s[k]['table_bytes'] / 1e6:.2f} MB for {s[k]['pairs']} pairs, "
                    f"{s[k]['seconds_per_million_lookups']:.2f} s per 10⁶ lookups "
                    f"({s['threads']} threads)\n"
                )
            md += f"- max |compact − full| = {s['max_abs_difference']:.2e}\n"
    paths = {
        "json": write_json_atomic(out / f"mueller_interp_{label}.json", data),
        "markdown": write_text_atomic(out / f"mueller_interp_{label}.md", md),
    }
    fig_path = out / f"mueller_interp_{label}.png" if figure is None else Path(figure)
    paths["figure"] = save_figure_atomic(plot_study(results, spec, label), fig_path, dpi=dpi)
    return paths
