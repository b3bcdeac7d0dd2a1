# Tiny speed/accuracy sweep for CI and development: the analytic scene (one polarizing sphere
# under a Rayleigh sky, no renderer, 12x12 views), four heads x two widths x two training
# lengths = 16 points, about 2-4 minutes on the shared 2-core CPU.
#   python scripts/sweep.py --spec configs/sweeps/tiny.yaml --out results/sweep_tiny
name: tiny
base_config: configs/experiments/demo.yaml
heads: [s2l2, duff, duff_linear, theta_phi]
overrides:
  - train.max_seconds=null
  - train.batch_rays=256
  - train.checkpoint_every=0
  - train.eval_every=0
  - train.bare_mlp_every=0
  - train.threads=1
  - sampler.num_samples=24
  - sampler.grid_resolution=24
  - sampler.grid_warmup=16
  - sampler.grid_update_every=8
  - model.skip=null
  - model.view_width=16
  - model.background_width=16
  - model.pos_frequencies=6
scenes:
  analytic: {source: analytic, size: 12}
grid:
  model.width: [16, 32]
  model.depth: [2]
  train.steps: [30, 90]
seeds: [0]
flops_rays: 256
select_head: s2l2
select_tolerance_db: 0.2
