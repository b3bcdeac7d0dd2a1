# Fixed-time follow-up of the real sweep, to choose the demo's model size: S2L2 at three
# sizes, each trained for 300 s on one thread with the pre-retune demo's batch and schedule
# (configs/experiments/demo_300s.yaml, the settings docs/evaluation.md was measured with).
# About 16 minutes (3 points x 300 s + evaluation).
#   python scripts/sweep.py --spec configs/sweeps/budget.yaml --out results/sweep_budget
name: budget
base_config: configs/experiments/demo_300s.yaml
heads: [s2l2]
overrides:
  - train.max_seconds=300
  - train.steps=100000
  - train.checkpoint_every=200
  - train.eval_every=0
  - train.bare_mlp_every=0
  - train.threads=1
scenes:
  singularity:
    source: dataset
    overrides: [data.root=data/singularity, data.generate=configs/data/singularity.yaml]
points:
  - {model.width: 32, model.depth: 2, model.skip: null, sampler.num_samples: 64}
  - {model.width: 64, model.depth: 2, model.skip: null, sampler.num_samples: 64}
  - {model.width: 64, model.depth: 4, model.skip: 2, sampler.num_samples: 64}
seeds: [0]
flops_rays: 1024
select_head: s2l2
select_tolerance_db: 0.2
