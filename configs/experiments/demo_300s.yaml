# The seam demo as it was before the time-to-quality retune (docs/time_to_quality.md): 300 s
# per head, 1024 rays per step, an exponential lr schedule, 8 position frequencies and an
# occupancy grid decaying by 0.7, refreshed every 32 steps. The measurements of
# docs/evaluation.md (the real and budget sweeps, the right-sized-model rule) and the 128²
# variant (demo128.yaml) were made with these settings; their sweeps and presets build on this
# file so that they keep reproducing them. (The retune also changed code: the grid's cells
# are drawn with replacement since then, so runs differ from the old ones in that.)
#   nesp-s2l2 rf-demo --config configs/experiments/demo_300s.yaml --out runs/rf_demo_300s
base: demo.yaml
name: demo_300s
model:
  pos_frequencies: 8
sampler:
  grid_decay: 0.7          # forget early transient densities quickly (short budgets)
  grid_update_every: 32     # a quarter of the cells every 32 steps: ~4 % of a step (16: ~9 %)
train:
  steps: 8000              # the cap the time budget ran under (demo.yaml has a step budget)
  max_seconds: 300         # the budget per head; the lr schedule follows the time
  batch_rays: 1024
  lr_schedule: exponential
