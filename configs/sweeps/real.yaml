# The real speed/accuracy sweep (about 15 minutes on one core of the 2-core CPU).
#   python scripts/sweep.py --spec configs/sweeps/real.yaml --out results/sweep_real
# Complex scene: the seam demo at the settings docs/evaluation.md was measured with
# (configs/experiments/demo_300s.yaml; configs/data/singularity.yaml: four spheres, floor,
# polarizing dome; 64x64, 52 train views), every head at two model sizes, S2L2 at a
# third; for S2L2 also twice the samples per ray and a longer training.
# Simple scene: the analytic one (a polarizing sphere under a Rayleigh sky, 32x32), S2L2 at
# four sizes, to show how much less capacity it needs.
# Every point trains a fixed number of steps (so training time grows with the model), on one
# CPU thread (fastest on a shared machine).
name: real
base_config: configs/experiments/demo_300s.yaml
heads: [s2l2, duff, duff_linear, theta_phi]
overrides:
  - train.max_seconds=null
  - train.steps=500
  - train.batch_rays=1024
  - train.checkpoint_every=100
  - train.eval_every=0
  - train.bare_mlp_every=0
  - train.threads=1
  - model.skip=1
  - sampler.num_samples=64
scenes:
  singularity:
    source: dataset
    overrides: [data.root=data/singularity, data.generate=configs/data/singularity.yaml]
  analytic:
    source: analytic
    size: 32
    heads: [s2l2]
grid:
  model.width: [32, 64]
  model.depth: [2]
points:
  - {model.width: 64, model.depth: 4, heads: [s2l2]}
  - {model.width: 16, model.depth: 2, scenes: [analytic]}
  - {model.width: 32, model.depth: 2, sampler.num_samples: 128, heads: [s2l2],
     scenes: [singularity]}
  - {model.width: 32, model.depth: 2, train.steps: 1500, heads: [s2l2],
     scenes: [singularity]}
seeds: [0]
flops_rays: 1024
select_head: s2l2
select_tolerance_db: 0.2
