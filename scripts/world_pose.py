#!/usr/bin/env python3
"""World-pose sweep (paper Fig. 13): the same scene under many world rotations
(:func:`nesp_s2l2.experiments.world_rotation.run_world_pose_sweep`).

1. Direction-only: a small MLP of the direction fits a Rayleigh sky through every head,
   under --poses world poses (all poses train at once as one batched network) and, at the
   identity pose, under --seeds initialization seeds (the noise level). Writes
   direction_only.json / .md and world_pose_direction.png (band RMSE per pose).
2. Full training (skip with --no-field): the dataset config --data-config rendered by
   nesp-datagen under each --field-pose (world_pose.euler_xyz_deg; ≥ 3), each --field-heads
   head trained on each for --train-seconds (or --train-steps). Writes field_poses.json / .md and
   world_pose_field.png. Datasets go to <out>/data/pose_<k>, runs to <out>/runs/<head>_<k>;
   finished runs are reused when the command is repeated.

    python scripts/world_pose.py --out results/world_pose
    python scripts/world_pose.py --out results/world_pose_quick --quick
"""

from __future__ import annotations

import argparse
import sys

from nesp_s2l2.experiments.world_rotation import WorldPoseSweep, run_world_pose_sweep

DEFAULT_FIELD_POSES = "0,0,0;0,0,22.5;35,0,0;20,-30,50"


def _poses(text: str) -> list[list[float]]:
    out = []
    for item in text.split(";"):
        vals = [float(v) for v in item.split(",")]
        if len(vals) != 3:
            raise argparse.ArgumentTypeError(f"pose {item!r}: expected three angles x,y,z")
        out.append(vals)
    return out


def _names(text: str) -> list[str]:
    return [h for h in text.split(",") if h]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add = p.add_argument
    # fmt: off
    add("--out", default="results/world_pose", help="output folder")
    add("--quick", action="store_true", help="CI sizes: 12 poses, 4 seeds, 150 steps; field "
        "part on the tiny preset, 3 poses, 2 heads, 25 s each")
    add("--heads", type=_names, default="s2l2,duff,duff_linear,theta_phi",
        help="heads of the direction-only part")
    add("--poses", type=int, default=50, help="direction-only world poses")
    add("--seeds", type=int, default=8, help="direction-only seeds at pose 0")
    add("--steps", type=int, default=300, help="direction-only Adam steps")
    add("--no-field", action="store_true", help="skip the full-training part")
    add("--no-direction", action="store_true",
        help="skip the direction-only part (keep its earlier outputs)")
    add("--data-config", default="configs/data/singularity.yaml",
        help="nesp-datagen config rendered under each field pose")
    add("--datagen-args", type=str.split, default="",
        help="extra nesp-datagen arguments, e.g. '--spp 64 --views 24'")
    add("--experiment", default="configs/experiments/demo.yaml",
        help="experiment config trained on each pose")
    add("--field-poses", type=_poses, default=DEFAULT_FIELD_POSES,
        help="';'-separated x,y,z euler angles in degrees (default: %(default)s)")
    add("--field-heads", type=_names, default="s2l2,duff", help="heads of the full training")
    add("--train-seconds", type=float, default=75.0, help="training budget per head and pose")
    add("--train-steps", type=int, default=300, help="steps per head and pose: the same "
        "work at every pose whatever the machine's load (0: train for --train-seconds instead)")
    add("--threads", type=int, default=1,
        help="torch CPU threads (1 is fastest on a shared machine)")
    # fmt: on
    a = p.parse_args(argv)
    sweep = WorldPoseSweep(
        a.heads, a.poses, a.seeds, a.steps, not a.no_direction, not a.no_field, a.data_config,
        a.datagen_args, a.experiment, a.field_poses, a.field_heads, a.train_seconds,
        a.train_steps, a.threads, a.quick,
    )  # fmt: skip
    run_world_pose_sweep(sweep, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
