"""The semantic mutants of ``tests/mutation/mutation_test.py``: small, plausible bugs, each
with the tests that must catch it.

A mutant is one or more exact source edits (``find`` must occur exactly once in its file,
after the edits before it) and the pytest paths or node ids run against the mutated copy. A
refactor that moves a snippet or a test makes the mutant stale: ``python
tests/mutation/mutation_test.py --check`` (run by tests/test_mutants.py) names it and its
file.
``listed`` marks the mutants named by the test audit (the review that found the suite's blind
spots); the others are our own, spread over the math core, heads, renderer,
loader, data generation, environment maps, trainer and metrics.

Add a mutant when a bug slips through review: name what it breaks, point it at the tests
that should have failed, and run ``python tests/mutation/mutation_test.py --only <name>``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Edit", "Mutant", "MUTANTS"]


@dataclass(frozen=True)
class Edit:
    """Replace the one occurrence of ``find`` in ``file`` (repository-relative) by ``replace``."""

    file: str
    find: str
    replace: str


@dataclass(frozen=True)
class Mutant:
    """A named semantic mutation and the tests that must kill it."""

    name: str
    area: str  # math core, heads, renderer, model, loader, data generation, envmap, ...
    what: str  # the bug, in words
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]
    listed: bool = False  # named by the test audit


def _m(name, area, what, file, find, replace, tests, listed=False) -> Mutant:
    return Mutant(name, area, what, (Edit(file, find, replace),), tuple(tests), listed)


CORE = ("tests/core",)
HEADS = ("tests/fields/test_heads.py",)
MODEL = ("tests/model",)
VOLUME = ("tests/render/test_volume.py",)
RESUME = ("tests/train/test_resume.py",)
DDP = (
    "tests/train/test_ddp_equivalence.py::"
    "test_trainer_steps_under_ddp_draw_different_rays_and_keep_ranks_identical",
)
GRIDS = ("tests/envmap/test_envmap_grids.py",)
MUELLER = ("tests/core/test_mueller.py",)

MUTANTS: list[Mutant] = [
    # ------------------------------------------------------------ named by the test audit
    _m(
        "stokes_rotation_conjugated",
        "math core",
        "rotate_stokes turns (s1, s2) by +2ψ instead of −2ψ",
        "nesp_s2l2/frames.py",
        "    r1 = s1 * cos2 - s2 * sin2\n    r2 = s1 * sin2 + s2 * cos2\n",
        "    r1 = s1 * cos2 + s2 * sin2\n    r2 = -s1 * sin2 + s2 * cos2\n",
        ("tests/core/test_core_frames.py", *HEADS),
        listed=True,
    ),
    Mutant(
        "s2_sign_flipped",
        "math core",
        "S2L2 and S2L2Inv both use s1 − i s2 (consistent, so round trips still pass)",
        (
            Edit("nesp_s2l2/s2l2.py", "    c_im = 0.5 * c_im\n", "    c_im = -0.5 * c_im\n"),
            Edit(
                "nesp_s2l2/s2l2.py",
                "parts = (comps[0], 0.5 * s1, 0.5 * s2, comps[11])",
                "parts = (comps[0], 0.5 * s1, -0.5 * s2, comps[11])",
            ),
        ),
        CORE,
        listed=True,
    ),
    _m(
        "s2l2_m_plus_minus_1_swapped",
        "math core",
        "₂Y₂,₋₁ and ₂Y₂,₁ exchanged (an orthonormal basis still: identities hold)",
        "nesp_s2l2/s2l2.py",
        "        (torch.addcmul(u * x2, v, y2, value=-1), torch.addcmul(u * y2, v, x2)),\n"
        "        (_SQRT_3_2 * torch.addcmul(x2 * x2, y2, y2,"
        " value=-1), (2 * _SQRT_3_2) * (x2 * y2)),\n"
        "        (torch.addcmul(q * y2, p, x2, value=-1),"
        " torch.addcmul(-(p * y2), q, x2, value=-1)),\n",
        "        (torch.addcmul(q * y2, p, x2, value=-1),"
        " torch.addcmul(-(p * y2), q, x2, value=-1)),\n"
        "        (_SQRT_3_2 * torch.addcmul(x2 * x2, y2, y2,"
        " value=-1), (2 * _SQRT_3_2) * (x2 * y2)),\n"
        "        (torch.addcmul(u * x2, v, y2, value=-1), torch.addcmul(u * y2, v, x2)),\n",
        ("tests/core/test_core_vectors.py",),
        listed=True,
    ),
    _m(
        "cube_faces_mirrored",
        "envmap",
        "cubemap columns grow to the camera's left (every face mirrored)",
        "nesp_s2l2/envmap/grids.py",
        "    return k - 1, 1 - k\n",
        "    return 1 - k, 1 - k\n",
        GRIDS,
        listed=True,
    ),
    _m(
        "dop_scaled_1_05",
        "math core",
        "degree_of_polarization 5 % too large",
        "nesp_s2l2/stokes.py",
        "    return safe_divide(safe_sqrt((stokes[..., 1:] ** 2).sum(-1)), stokes[..., 0])\n",
        "    return 1.05 * safe_divide(safe_sqrt((stokes[...,"
        " 1:] ** 2).sum(-1)), stokes[..., 0])\n",
        CORE,
        listed=True,
    ),
    _m(
        "inclusive_transmittance",
        "renderer",
        "T_i includes sample i's own optical depth",
        "nesp_s2l2/render/volume.py",
        "    exclusive = csum - tau.double()\n",
        "    exclusive = csum\n",
        VOLUME,
        listed=True,
    ),
    _m(
        "alpha_of_previous_sample",
        "renderer",
        "off by one: sample i's opacity from its predecessor's optical depth",
        "nesp_s2l2/render/volume.py",
        "    weights = trans * (1.0 - torch.exp(-tau))\n",
        "    weights = trans * (1.0 - torch.exp(-torch.cat((tau[:1], tau[:-1]))))\n",
        ("tests/render/test_volume.py::test_weights_match_hand_computed_values",),
        listed=True,
    ),
    _m(
        "forward_d_instead_of_minus_d",
        "model",
        "PolarRadianceModel.forward passes d, not z = −d, to head.to_camera",
        "nesp_s2l2/model/pipeline.py",
        "return self.head.to_camera(lin, -directions, camera_frames), stats",
        "return self.head.to_camera(lin, directions, camera_frames), stats",
        MODEL,
        listed=True,
    ),
    _m(
        "forward_d_instead_of_minus_d__sweep",
        "model",
        "the same bug, against the sweep test alone (the Duff head fed the wrong direction)",
        "nesp_s2l2/model/pipeline.py",
        "return self.head.to_camera(lin, -directions, camera_frames), stats",
        "return self.head.to_camera(lin, directions, camera_frames), stats",
        (
            "tests/experiments/test_sweep.py::test_micro_sweep_writes_results_and_skips_finished_points",
        ),
        listed=True,
    ),
    _m(
        "background_without_transmittance",
        "model",
        "the background is added without the ray's remaining transmittance T",
        "nesp_s2l2/model/pipeline.py",
        "            weights = torch.cat((weights, trans))\n",
        "            weights = torch.cat((weights, torch.ones_like(trans)))\n",
        MODEL,
        listed=True,
    ),
    _m(
        "resume_drops_optimizer_state",
        "trainer",
        "resume restarts Adam (moments and step counts lost)",
        "nesp_s2l2/train/trainer.py",
        '        self.optimizer.load_state_dict(state["optimizer"])\n',
        "",
        RESUME,
        listed=True,
    ),
    _m(
        "resume_drops_rng_state",
        "trainer",
        "resume restarts the ray-choice and grid generators from their seeds",
        "nesp_s2l2/train/trainer.py",
        '        if self.world_size == int(state.get("world_size", 1)):\n'
        '            self.ray_gen.set_state(state["ray_gen"].cpu())\n'
        '        self.grid_gen.set_state(state["grid_gen"].cpu())\n',
        "",
        RESUME,
        listed=True,
    ),
    _m(
        "resume_drops_model_and_optimizer",
        "trainer",
        "resume keeps the step counter but neither the weights nor Adam's state",
        "nesp_s2l2/train/trainer.py",
        '        self.model.load_state_dict(state["model"])\n'
        '        self.optimizer.load_state_dict(state["optimizer"])\n',
        "",
        RESUME,
        listed=True,
    ),
    _m(
        "train_step_bypasses_ddp",
        "trainer",
        "train_step calls the bare model, not the DDP wrapper: no gradient averaging",
        "nesp_s2l2/train/trainer.py",
        "        net = self.ddp if self.ddp is not None else self.model\n",
        "        net = self.model\n",
        DDP,
        listed=True,
    ),
    _m(
        "same_ray_seed_on_every_rank",
        "trainer",
        "every data-parallel rank draws the same rays",
        "nesp_s2l2/train/trainer.py",
        "config.train.seed * 1000 + self.rank + 1",
        "config.train.seed * 1000 + 1",
        DDP,
        listed=True,
    ),
    _m(
        "perspective_fov_doubled",
        "envmap",
        "perspective views use tan(fov) where tan(fov/2) belongs",
        "nesp_s2l2/envmap/grids.py",
        "        half_w = math.tan(math.radians(self.fov_deg) / 2)\n",
        "        half_w = math.tan(math.radians(self.fov_deg))\n",
        GRIDS,
        listed=True,
    ),
    _m(
        "s2l2_head_dop_over_bound",
        "heads",
        "the S2L2 head's polarized part 10 % too long: DoP up to 1.1",
        "nesp_s2l2/fields/heads.py",
        "        return _bounded_stokes(self._split(raw)).flatten(-2)\n",
        "        return (_bounded_stokes(self._split(raw)) * torch.tensor([1.0] + [1.1] * 11)"
        ").flatten(-2)\n",
        HEADS,
        listed=True,
    ),
    _m(
        "throughput_zero_division",
        "metrics",
        "the probe divides by zero when no window was completed (the guard removed)",
        "nesp_s2l2/train/throughput.py",
        '        if st["bare_seconds"] <= 0 or'
        ' st["pipe_seconds"] <= 0 or st["bare_samples"] <= 0:\n',
        "        if False:\n",
        ("tests/train/test_throughput.py",),
        listed=True,
    ),
    _m(
        "viz_dop_squared",
        "viz",
        "the DoP panel maps DoP² (monotone: brighter still means more polarized)",
        "nesp_s2l2/viz.py",
        "    return _to_uint8(_colormap(colormap, dop))\n",
        "    return _to_uint8(_colormap(colormap, dop * dop))\n",
        ("tests/data/test_viz_panels.py",),
        listed=True,
    ),
    _m(
        "envmap_emitter_upside_down",
        "data generation",
        "environment maps get Rx(−90°): their sky ends up below the horizon",
        "data_gen/scene.py",
        "_ENVMAP_Z_UP = euler_xyz_matrix([90.0, 0.0, 0.0])",
        "_ENVMAP_Z_UP = euler_xyz_matrix([-90.0, 0.0, 0.0])",
        ("tests/data_gen/test_datagen_scene.py",),
        listed=True,
    ),
    _m(
        "bench_ratio_inverted",
        "scripts",
        "the benchmark reports rotation / round trip",
        "nesp_s2l2/experiments/s2l2_cost.py",
        '        a / b for a, b in zip(times["round_trip"], times["rotate"], strict=True)\n',
        '        b / a for a, b in zip(times["round_trip"], times["rotate"], strict=True)\n',
        ("tests/core/test_core_cli.py",),
        listed=True,
    ),
    _m(
        "fig6c_script_swaps_grid_arguments",
        "scripts",
        "scripts/fig6c.py passes --angles as the axes and --dirs as the angles",
        "scripts/fig6c.py",
        "run_fig6c(d, args.dirs, args.angles)",
        "run_fig6c(d, args.angles, args.dirs)",
        ("tests/core/test_core_cli.py",),
        listed=True,
    ),
    # ------------------------------------------------------------ our own
    _m(
        "duff_sign_branch_at_plane",
        "math core",
        "the Duff frame takes the lower branch on the plane n.z = 0 itself",
        "nesp_s2l2/frames.py",
        "    sign = torch.where(nz >= 0, torch.ones_like(nz), -torch.ones_like(nz))\n",
        "    sign = torch.where(nz > 0, torch.ones_like(nz), -torch.ones_like(nz))\n",
        CORE,
    ),
    _m(
        "aolp_arguments_swapped",
        "math core",
        "AoLP = ½ atan2(s1, s2)",
        "nesp_s2l2/stokes.py",
        "    return 0.5 * torch.atan2(stokes[..., 2], stokes[..., 1])\n",
        "    return 0.5 * torch.atan2(stokes[..., 1], stokes[..., 2])\n",
        CORE,
    ),
    _m(
        "project_physical_saturates_everything",
        "math core",
        "project_physical scales every polarized part to DoP 1, valid or not",
        "nesp_s2l2/stokes.py",
        "    scale = torch.where(norm > s0, safe_divide(s0, norm), torch.ones_like(norm))\n",
        "    scale = safe_divide(s0, norm)\n",
        CORE,
    ),
    _m(
        "angle_head_s3_half_angle",
        "heads",
        "the angle heads' s3 uses sin χ instead of sin 2χ (DoP no longer sigmoid(a1))",
        "nesp_s2l2/fields/heads.py",
        "s0 * rho * torch.sin(2 * chi)),",
        "s0 * rho * torch.sin(chi)),",
        HEADS,
    ),
    _m(
        "angle_head_psi_half_range",
        "heads",
        "ψ = (π/2)·sigmoid: half the angles of linear polarization unreachable",
        "nesp_s2l2/fields/heads.py",
        "        psi = math.pi * torch.sigmoid(a[3])\n",
        "        psi = 0.5 * math.pi * torch.sigmoid(a[3])\n",
        HEADS,
    ),
    _m(
        "duff_linear_in_theta_phi_frame",
        "heads",
        "duff_linear's Stokes live in the θφ frame field, not Duff's",
        "nesp_s2l2/fields/heads.py",
        '    name = "duff_linear"\n    frame_field = "duff"\n',
        '    name = "duff_linear"\n    frame_field = "theta_phi"\n',
        HEADS,
    ),
    _m(
        "alpha_first_order",
        "renderer",
        "opacity σδ instead of 1 − exp(−σδ)",
        "nesp_s2l2/render/volume.py",
        "    weights = trans * (1.0 - torch.exp(-tau))\n",
        "    weights = trans * tau\n",
        VOLUME,
    ),
    _m(
        "ray_box_behind_origin",
        "renderer",
        "rays starting inside the box are sampled behind their origin too",
        "nesp_s2l2/render/samplers.py",
        "    t_near = torch.minimum(t0, t1).amax(-1).clamp_min(0.0)\n",
        "    t_near = torch.minimum(t0, t1).amax(-1)\n",
        VOLUME,
    ),
    _m(
        "sampler_ignores_jitter",
        "renderer",
        "training samples sit at the bin centres (no stratified jitter)",
        "nesp_s2l2/render/samplers.py",
        "    if jitter:  # one offset per ray",
        "    if False:  # one offset per ray",
        VOLUME,
    ),
    _m(
        "occupancy_update_axes_transposed",
        "renderer",
        "the grid estimates cell (i, j, k) but stores it at (k, j, i)",
        "nesp_s2l2/render/samplers.py",
        "        ijk = torch.stack((cells // (r * r), (cells //"
        " r) % r, cells % r), dim=-1).float()\n",
        "        ijk = torch.stack((cells % r, (cells // r) % r,"
        " cells // (r * r)), dim=-1).float()\n",
        VOLUME,
    ),
    _m(
        "grid_schedule_ignores_warmup_offset",
        "model",
        "grid refreshes every N steps counted from 0, not from the end of the warm-up",
        "nesp_s2l2/render/samplers.py",
        "        if self.warming_up(step) or (step - self.warmup_steps) % self.update_every:\n",
        "        if self.warming_up(step) or step % self.update_every:\n",
        RESUME,
    ),
    _m(
        "resume_drops_grid_state",
        "trainer",
        "resume restores the weights but starts a fresh occupancy grid",
        "nesp_s2l2/train/trainer.py",
        '        self.model.load_state_dict(state["model"])\n',
        '        self.model.load_state_dict({k: v for k, v in state["model"].items() '
        'if not k.startswith("grid.")}, strict=False)\n',
        RESUME,
    ),
    _m(
        "resume_drops_grid_generator",
        "trainer",
        "resume restores the ray generator but not the grid-update generator",
        "nesp_s2l2/train/trainer.py",
        '        self.grid_gen.set_state(state["grid_gen"].cpu())\n',
        "",
        RESUME,
    ),
    _m(
        "lr_schedule_reversed",
        "trainer",
        "the learning rate grows from lr_final to lr",
        "nesp_s2l2/train/schedule.py",
        "lr = t.lr * (t.lr_final / t.lr) ** p\n",
        "lr = t.lr * (t.lr_final / t.lr) ** (1 - p)\n",
        RESUME,
    ),
    _m(
        "batch_not_split_across_ranks",
        "trainer",
        "every rank draws the full train.batch_rays (the global batch grows with the world)",
        "nesp_s2l2/train/trainer.py",
        "            config.train.batch_rays // self.world_size,\n",
        "            config.train.batch_rays,\n",
        DDP,
    ),
    _m(
        "pixel_rows_upside_down",
        "loader",
        "camera rays: row 0 at the bottom of the image",
        "nesp_s2l2/data/rays.py",
        "    d_cam = torch.stack((xx, -yy, -torch.ones_like(xx)), dim=-1)",
        "    d_cam = torch.stack((xx, yy, -torch.ones_like(xx)), dim=-1)",
        ("tests/data/test_data_loaders.py",),
    ),
    _m(
        "pixel_aspect_ignored",
        "loader",
        "camera rays: the vertical field of view equals the horizontal one",
        "nesp_s2l2/data/types.py",
        "        return cls(focal, focal, 0.5 * width, 0.5 * height)\n",
        "        return cls(focal, focal * height / width, 0.5 * width, 0.5 * height)\n",
        ("tests/data/test_data_loaders.py", "tests/data_gen/test_datagen_rays_vs_mitsuba.py"),
    ),
    _m(
        "exr_reader_swaps_s1_s2",
        "loader",
        "Stokes EXRs read with S1 and S2 exchanged",
        "nesp_s2l2/io/exr.py",
        "[np.stack([data[found[c][k]] for k in range(4)], axis=-1) for c in colours]",
        "[np.stack([data[found[c][k]] for k in (0, 2, 1, 3)], axis=-1) for c in colours]",
        ("tests/data",),
    ),
    _m(
        "euler_order_reversed",
        "data generation",
        "world-pose Euler angles composed Rx·Ry·Rz instead of Rz·Ry·Rx",
        "data_gen/cameras.py",
        "    return rz @ ry @ rx\n",
        "    return rx @ ry @ rz\n",
        ("tests/data_gen/test_datagen_cameras.py", "tests/data_gen/test_datagen_scene.py"),
    ),
    _m(
        "opengl_to_mitsuba_mirrored",
        "data generation",
        "Mitsuba's camera gets the OpenGL x axis (images mirrored left–right)",
        "data_gen/cameras.py",
        "OPENGL_TO_MITSUBA = np.diag([-1.0, 1.0, -1.0, 1.0])",
        "OPENGL_TO_MITSUBA = np.diag([1.0, 1.0, -1.0, 1.0])",
        (
            "tests/data_gen/test_datagen_rays_vs_mitsuba.py",
            "tests/data_gen/test_datagen_cameras.py",
        ),
    ),
    _m(
        "equirect_phi_offset",
        "envmap",
        "equirect column 0 at φ = 0 instead of φ = −π",
        "nesp_s2l2/envmap/grids.py",
        "    phi = -math.pi + (torch.arange(2 * res, dtype=torch.float64) + 0.5) * math.pi / res\n",
        "    phi = (torch.arange(2 * res, dtype=torch.float64) + 0.5) * math.pi / res\n",
        GRIDS,
    ),
    _m(
        "psnr_20_log10",
        "metrics",
        "PSNR = 20 log10(peak² / MSE)",
        "nesp_s2l2/eval/metrics.py",
        "10.0 * math.log10(peak * peak / mse)",
        "20.0 * math.log10(peak * peak / mse)",
        ("tests/eval/test_metrics.py",),
    ),
    _m(
        "band_rmse_not_per_component",
        "metrics",
        "band / outside RMSE of (s1, s2) summed over the two components, not averaged",
        "nesp_s2l2/eval/metrics.py",
        "            st.band_sq += float(err_lin[band].sum()) / 2\n",
        "            st.band_sq += float(err_lin[band].sum())\n",
        ("tests/eval/test_metrics.py",),
    ),
    _m(
        "jump_steps_of_s0_s1",
        "metrics",
        "jump steps measured on (s0, s1) instead of (s1, s2)",
        "nesp_s2l2/eval/metrics.py",
        "                step = (pred[a][..., 1:3] - pred[b][..., 1:3]).norm(dim=-1).mean(-1)\n",
        "                step = (pred[a][..., 0:2] - pred[b][..., 0:2]).norm(dim=-1).mean(-1)\n",
        ("tests/eval/test_metrics.py",),
    ),
    _m(
        "throughput_bare_time_per_repeat",
        "metrics",
        "the bare network's time per timing not divided by its repeats",
        "nesp_s2l2/train/throughput.py",
        '        st["bare_seconds"] += bare * w[2] / self.repeats\n',
        '        st["bare_seconds"] += bare * w[2]\n',
        ("tests/train/test_throughput.py",),
    ),
    _m(
        "fused_composite_weight_gradient_drops_s0",
        "heads",
        "the fused S2L2 compositing's weight gradient forgets the s0 term (g0 · s0)",
        "nesp_s2l2/fields/heads.py",
        "            grad_w = torch.addcmul(g0 * s0, c, vg) @ select_t.new_ones",
        "            grad_w = (c * vg) @ select_t.new_ones",
        HEADS,
    ),
    _m(
        "fused_composite_polarized_gradient_sign",
        "heads",
        "the fused S2L2 compositing's gradient of v adds the r² (v·g) v term instead of taking "
        "it away",
        "nesp_s2l2/fields/heads.py",
        "            grad_a.addcmul_(a, (wc * r * r * vg) @ select, value=-1.0)\n",
        "            grad_a.addcmul_(a, (wc * r * r * vg) @ select, value=1.0)\n",
        HEADS,
    ),
    _m(
        "fused_angle_composite_psi_gradient_swapped",
        "heads",
        "the fused angle-head compositing's ψ gradient takes cos2ψ g1 − sin2ψ g2 (components "
        "swapped)",
        "nesp_s2l2/fields/heads.py",
        "torch.addcmul(cos_psi * g[2], sin_psi, g[1], value=-1.0)",
        "torch.addcmul(cos_psi * g[1], sin_psi, g[2], value=-1.0)",
        HEADS,
    ),
    _m(
        "occupancy_along_axes_transposed",
        "renderer",
        "the ray-space occupancy lookup flattens cells as (k, j, i) instead of (i, j, k)",
        "nesp_s2l2/render/samplers.py",
        "        for axis, stride in enumerate((r * r, r, 1)):\n",
        "        for axis, stride in enumerate((1, r, r * r)):\n",
        VOLUME,
    ),
    # ------------------------------------------------------- frame-free Mueller matrices
    _m(
        "mueller_rotation_action_transposed",
        "math core",
        "rotation_action returns Q(R)ᵀ = Q(R⁻¹) (still orthogonal and block diagonal)",
        "nesp_s2l2/mueller.py",
        "    return torch.linalg.solve(gram, (b_all @ a_all.transpose(-1, -2)).transpose(-1, -2))"
        ".transpose(\n        -1, -2\n    )\n",
        "    return torch.linalg.solve(gram, (b_all @ a_all.transpose(-1, -2)).transpose(-1, -2))"
        "\n",
        MUELLER,
    ),
    _m(
        "mueller_fresnel_rp_sign",
        "math core",
        "r_p taken in the other sign convention, (cos θ_t − η cos θ_i)/(…), with our s/p frames",
        "nesp_s2l2/mueller.py",
        "    r_p = (e * ci - ct) / (e * ci + ct)\n",
        "    r_p = (ct - e * ci) / (e * ci + ct)\n",
        MUELLER,
    ),
    _m(
        "mueller_rotated_element_inverted",
        "math core",
        "an element at angle θ is built as C(θ) M₀ C(−θ): its axis at −θ",
        "nesp_s2l2/mueller.py",
        "    return rotator(-angle) @ element @ rotator(angle)\n",
        "    return rotator(angle) @ element @ rotator(-angle)\n",
        MUELLER,
    ),
    _m(
        "mueller_transmission_without_eta",
        "math core",
        "the transmitted irradiance factor drops η: cos θ_t / cos θ_i",
        "nesp_s2l2/mueller.py",
        "e * ct / torch.where(none, 1, ci)",
        "ct / torch.where(none, 1, ci)",
        MUELLER,
    ),
    _m(
        "mueller_incident_frame_z_sign_dropped",
        "math core",
        "the incident s/p frame takes z = ω_i (towards the light) instead of the direction of "
        "travel −ω_i (right-handed still: y flips with z)",
        "nesp_s2l2/mueller.py",
        "frame_from_columns(s, y_in, direction_in)",
        "frame_from_columns(s, -y_in, -direction_in)",
        MUELLER,
    ),
    _m(
        "mueller_retarder_s3_sign",
        "math core",
        "linear_retarder couples s2 and s3 with the other sign (Mitsuba's retarder at −δ)",
        "nesp_s2l2/mueller.py",
        "[zero, zero, c, s], [zero, zero, -s, c]]",
        "[zero, zero, c, -s], [zero, zero, s, c]]",
        ("tests/data_gen/test_datagen_mueller.py",),
    ),
    _m(
        "mitsuba_mueller_incident_basis_z_sign",
        "data generation",
        "Mitsuba's incident Stokes basis read as the Duff frame of ω_i, not of −ω_i (the "
        "direction the incident light travels)",
        "data_gen/mueller.py",
        "return np.asarray(duff_frame(-wi)), np.asarray(duff_frame(wo))",
        "return np.asarray(duff_frame(wi)), np.asarray(duff_frame(wo))",
        ("tests/data_gen/test_datagen_mueller.py",),
    ),
    _m(
        "mueller_table_incident_node_frames_on_wi",
        "math core",
        "the table's incident node frames are built about ω_i instead of the incident light's "
        "direction of travel −ω_i",
        "nesp_s2l2/mueller_table.py",
        "dir_in, f_in = _node_frames(grid_in, -1.0, rot, frame_field)",
        "dir_in, f_in = _node_frames(grid_in, 1.0, rot, frame_field)",
        ("tests/core/test_mueller_table.py",),
    ),
    _m(
        "mueller_table_query_frames_on_wi",
        "math core",
        "the table's incident query frames take z = ω_i, not −ω_i",
        "nesp_s2l2/mueller_table.py",
        "f_in = r.T @ field_frames((-wi) @ r.T, self.frame_field)",
        "f_in = r.T @ field_frames(wi @ r.T, self.frame_field)",
        ("tests/core/test_mueller_table.py",),
    ),
    _m(
        "sampler_bins_off_by_one",
        "renderer",
        "packed samples sit one bin further along the ray than the bins tested for occupancy",
        "nesp_s2l2/render/samplers.py",
        "    bin_idx = (flat - ray_idx * num_samples).to(origins.dtype)\n",
        "    bin_idx = (flat - ray_idx * num_samples + 1).to(origins.dtype)\n",
        VOLUME,
    ),
    _m(
        "seam_limit_probes_on_one_side",
        "metrics",
        "both seam-limit probes of a pair lie on the same side of the Duff plane",
        "nesp_s2l2/eval/seam_limit.py",
        "    for side in (-1.0, 1.0):\n        s = t + side * offset\n",
        "    for side in (-1.0, 1.0):\n        s = t - 1.5 * offset + 0.5 * side * offset\n",
        ("tests/eval/test_seam_limit.py",),
    ),
    _m(
        "seam_limit_reference_from_one_pixel",
        "metrics",
        "the ground truth at the crossing is the first pixel's, not the interpolation",
        "nesp_s2l2/eval/seam_limit.py",
        "g0 = torch.lerp(ga, gb, t[:, None, None])",
        "g0 = ga",
        ("tests/eval/test_seam_limit.py",),
    ),
    _m(
        "seam_limit_floor_halved_denominator",
        "metrics",
        "the floor of a continuous Duff head divides the branch gap by 4 instead of 8",
        "nesp_s2l2/eval/seam_limit.py",
        "floor = math.sqrt(self.gap_sq / (8 * self.pair_entries))",
        "floor = math.sqrt(self.gap_sq / (4 * self.pair_entries))",
        ("tests/eval/test_seam_limit.py",),
    ),
    # ------------------------------------------------------------ unbounded scenes
    _m(
        "contraction_not_normalized",
        "renderer",
        "the scene contraction scales x by 2 − 1/‖x‖ without dividing by ‖x‖ (unbounded image)",
        "nesp_s2l2/render/samplers.py",
        "    return torch.where(rho <= 1.0, x, (2.0 - 1.0 / outside) * (x / outside))\n",
        "    return torch.where(rho <= 1.0, x, (2.0 - 1.0 / outside) * x)\n",
        ("tests/render/test_contraction.py",),
    ),
    _m(
        "unbounded_disparity_origin_in_world_units",
        "renderer",
        "the outside bins are linear in 1/(1 + δ) world units, not 1/(ρ₀/g + δ) (box units)",
        "nesp_s2l2/render/samplers.py",
        "        return b * delta / (h + delta)\n",
        "        return b * delta / (1.0 + delta)\n",
        ("tests/render/test_contraction.py",),
    ),
    _m(
        "contracted_grid_step_not_stretched",
        "renderer",
        "a contracted grid thresholds far cells with the box's step, not their world bin length",
        "nesp_s2l2/render/samplers.py",
        "        step = step_size if self.step_scale is None else step_size * self.step_scale\n",
        "        step = step_size\n",
        ("tests/render/test_contraction.py",),
    ),
    _m(
        "empty_grid_guard_off",
        "model",
        "an update that prunes every cell is left alone: training goes on with the background",
        "nesp_s2l2/model/pipeline.py",
        "        if self.grid is None or not self.grid.empty:\n",
        "        if True:\n",
        MODEL,
    ),
    # ------------------------------------------------------------ real captures
    _m(
        "planes_summed_not_multiplied",
        "fields",
        "the plane encoding adds its three plane reads instead of multiplying them (K-Planes')",
        "nesp_s2l2/fields/encodings.py",
        "            out.append(looked.squeeze(-1).prod(0).t())\n",
        "            out.append(looked.squeeze(-1).sum(0).t())\n",
        ("tests/fields/test_plane_encoding.py",),
    ),
    _m(
        "near_keeps_the_close_samples",
        "renderer",
        "sampler.near drops the samples beyond it instead of those closer than it",
        "nesp_s2l2/render/samplers.py",
        "        valid &= t_mid >= near\n",
        "        valid &= t_mid <= near\n",
        ("tests/render/test_contraction.py",),
    ),
    _m(
        "turned_ball_box_of_the_corners",
        "loader",
        "a turned world boxes the turned corners of a box that stands for a ball (√3 larger)",
        "nesp_s2l2/data/world.py",
        "    if ball is None:\n        return rotated_box(box, rotation)\n",
        "    if True:\n        return rotated_box(box, rotation)\n",
        ("tests/data/test_world.py",),
    ),
    # ------------------------------------------------------------ regularizers, ray draws
    _m(
        "distortion_without_its_bins_own_spread",
        "renderer",
        "the distortion loss drops its second term, each bin's own spread w² l / 3",
        "nesp_s2l2/render/volume.py",
        "    return out.index_add(0, ray_indices, inter + intra).to(weights.dtype)\n",
        "    return out.index_add(0, ray_indices, inter).to(weights.dtype)\n",
        ("tests/render/test_volume.py",),
    ),
    _m(
        "unbounded_spans_from_zero_not_the_origin",
        "renderer",
        "an unbounded ray's bins on its s-axis are not counted from the ray's origin",
        "nesp_s2l2/render/samplers.py",
        "    span_s = torch.stack((lower, upper), -1) - s_near[:, None, None]\n",
        "    span_s = torch.stack((lower, upper), -1)\n",
        ("tests/render/test_contraction.py",),
    ),
    _m(
        "plane_tv_along_one_axis",
        "fields",
        "the planes' total variation sees the changes along one plane axis only",
        "nesp_s2l2/fields/encodings.py",
        "            total = total + (across + along).sum()\n",
        "            total = total + (2 * along).sum()\n",
        ("tests/fields/test_plane_encoding.py",),
    ),
    _m(
        "downscaled_ray_through_the_blocks_corner",
        "loader",
        "a coarse-to-fine block's ray goes through its first pixel, not its centre",
        "nesp_s2l2/data/rays.py",
        "        centre = 0.5 * (f - 1)\n",
        "        centre = 0.0\n",
        ("tests/data/test_split_rays.py",),
    ),
    _m(
        "coarse_stage_one_step_too_long",
        "trainer",
        "a coarse-to-fine stage goes on at its own share of the budget",
        "nesp_s2l2/train/trainer.py",
        " if p < until), 1)\n",
        " if p <= until), 1)\n",
        ("tests/train/test_ray_draws.py",),
    ),
    _m(
        "error_tiles_drawn_uniformly",
        "loader",
        "the error-driven draws ignore the tiles' errors",
        "nesp_s2l2/data/batches.py",
        "        weights = self.error.nan_to_num(nan=fill).clamp_min(0.0)\n",
        "        weights = torch.ones_like(self.error)\n",
        ("tests/data/test_error_tiles.py",),
    ),
]
