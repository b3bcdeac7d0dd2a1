"""Speed-against-accuracy sweeps: a YAML spec → trained points → ``results.csv`` + chart.

A sweep spec (``configs/sweeps/<name>.yaml``) names a base experiment config, the heads, the
scenes and a grid of experiment-config values; every combination head × scene × grid point ×
seed is one *point*, trained with :class:`nesp_s2l2.train.trainer.Trainer` on the base config
plus the point's ``key.sub=value`` overrides (the same syntax as ``nesp-train``). Spec keys::

    name: tiny                         # label of the sweep
    base_config: configs/experiments/demo.yaml
    heads: [s2l2, duff]                # polarimetric heads to compare
    overrides: [train.bare_mlp_every=0]   # applied to every point (before the grid)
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

Modules: :mod:`.spec` (schema), :mod:`.points` (expansion), :mod:`.run` (training and
orchestration), :mod:`.results` (CSV, selection), :mod:`.report` (chart, Markdown).
"""

from nesp_s2l2.experiments.sweep.points import SweepPoint, expand_points
from nesp_s2l2.experiments.sweep.report import plot_pareto, summary_markdown
from nesp_s2l2.experiments.sweep.results import (
    parse_csv_rows,
    read_results,
    select_defaults,
    write_results_csv,
)
from nesp_s2l2.experiments.sweep.run import finish_sweep, run_point, run_sweep
from nesp_s2l2.experiments.sweep.spec import (
    RESULT_COLUMNS,
    SceneSpec,
    SweepSpec,
    load_sweep_spec,
    parse_sweep_spec,
)

__all__ = [
    "SceneSpec",
    "SweepSpec",
    "SweepPoint",
    "RESULT_COLUMNS",
    "load_sweep_spec",
    "parse_sweep_spec",
    "expand_points",
    "run_point",
    "run_sweep",
    "finish_sweep",
    "read_results",
    "write_results_csv",
    "parse_csv_rows",
    "select_defaults",
    "plot_pareto",
    "summary_markdown",
]
