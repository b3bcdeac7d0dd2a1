#!/usr/bin/env python3
"""World-pose sweep (paper Fig. 13): the same scene under many world rotations.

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
import json
import sys
import time
from pathlib import Path

import torch

from nesp_s2l2.experiments.direction_only import DirectionOnlyConfig
from nesp_s2l2.experiments.world_pose import (
    direction_only_table,
    field_pose_table,
    generate_pose_dataset,
    plot_direction_only,
    plot_field_poses,
    pose_dataset_overrides,
    run_direction_only_poses,
    train_on_pose,
)
from nesp_s2l2.io.atomic import write_json_atomic, write_text_atomic

DEFAULT_FIELD_POSES = "0,0,0;0,0,22.5;35,0,0;20,-30,50"


def _poses(text: str) -> list[list[float]]:
    out = []
    for item in text.split(";"):
        vals = [float(v) for v in item.split(",")]
        if len(vals) != 3:
            raise argparse.ArgumentTypeError(f"pose {item!r}: expected three angles x,y,z")
        out.append(vals)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--out", default="results/world_pose", help="output folder")
    p.add_argument(
        "--quick",
        action="store_true",
        help="CI sizes: 12 poses, 4 seeds, 150 steps; field part on the tiny "
        "preset, 3 poses, 2 heads, 25 s each",
    )
    p.add_argument(
        "--heads",
        default="s2l2,duff,duff_linear,theta_phi",
        help="heads of the direction-only part",
    )
    p.add_argument("--poses", type=int, default=50, help="direction-only world poses")
    p.add_argument("--seeds", type=int, default=8, help="direction-only seeds at pose 0")
    p.add_argument("--steps", type=int, default=300, help="direction-only Adam steps")
    p.add_argument("--no-field", action="store_true", help="skip the full-training part")
    p.add_argument(
        "--no-direction",
        action="store_true",
        help="skip the direction-only part (keep its earlier outputs)",
    )
    p.add_argument(
        "--data-config",
        default="configs/data/singularity.yaml",
        help="nesp-datagen config rendered under each field pose",
    )
    p.add_argument(
        "--datagen-args",
        default="",
        help="extra nesp-datagen arguments, e.g. '--spp 64 --views 24'",
    )
    p.add_argument(
        "--experiment",
        default="configs/experiments/demo.yaml",
        help="experiment config trained on each pose",
    )
    p.add_argument(
        "--field-poses",
        type=_poses,
        default=_poses(DEFAULT_FIELD_POSES),
        help="';'-separated x,y,z euler angles in degrees (default: %(default)s)",
    )
    p.add_argument("--field-heads", default="s2l2,duff", help="heads of the full training")
    p.add_argument(
        "--train-seconds", type=float, default=75.0, help="training budget per head and pose"
    )
    p.add_argument(
        "--train-steps",
        type=int,
        default=300,
        help="steps per head and pose: the same work at every pose whatever the machine's "
        "load (0: train for --train-seconds instead)",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch CPU threads (1 is fastest on a shared machine)",
    )
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    heads = [h for h in args.heads.split(",") if h]
    field_heads = [h for h in args.field_heads.split(",") if h]
    overrides = [
        f"train.max_seconds={args.train_seconds}",
        "train.steps=100000",
        f"train.threads={args.threads}",
        "train.bare_mlp_every=0",
        "train.checkpoint_every=500",
    ]
    poses, seeds, steps = args.poses, args.seeds, args.steps
    field_poses, data_config = args.field_poses, args.data_config
    datagen_args = args.datagen_args.split()
    if args.train_steps:
        overrides[:2] = ["train.max_seconds=null", f"train.steps={args.train_steps}"]
    if args.quick:
        poses, seeds, steps = min(poses, 12), min(seeds, 4), min(steps, 150)
        field_poses = field_poses[:3]
        data_config = (
            "configs/data/tiny.yaml" if data_config.endswith("singularity.yaml") else data_config
        )
        field_heads = field_heads[:2]
        overrides[0] = f"train.max_seconds={min(args.train_seconds, 25.0)}"
        overrides += ["train.batch_rays=1024", "sampler.num_samples=64"]

    t0 = time.perf_counter()
    if not args.no_direction:
        cfg = DirectionOnlyConfig(steps=steps)
        result = run_direction_only_poses(heads, poses, seeds, cfg)
        write_json_atomic(out / "direction_only.json", result)
        table = direction_only_table(result)
        write_text_atomic(out / "direction_only.md", table)
        plot_direction_only(result, out / "world_pose_direction.png")
        print(table)
        print(f"[world_pose] direction-only part: {time.perf_counter() - t0:.0f} s")

    if args.no_field:
        return 0
    if len(field_poses) < 3:
        print("world_pose: warning: fewer than 3 field poses", file=sys.stderr)
    t1 = time.perf_counter()
    results: dict[str, list[dict]] = {h: [] for h in field_heads}
    for k, pose in enumerate(field_poses):
        data_root = generate_pose_dataset(
            data_config,
            out / "data" / f"pose_{k}",
            datagen_args,
            pose_dataset_overrides(data_config, pose),
        )
        for head in field_heads:
            m = train_on_pose(
                args.experiment, data_root, head, out / "runs" / f"{head}_{k}", overrides
            )
            m = {**m, "pose_euler_xyz_deg": pose}
            results[head].append(m)
            print(
                f"[world_pose] pose {k} {pose} {head}: s0 PSNR {m['s0_psnr']:.2f} dB, "
                f"band RMSE {m['band_rmse']}, J {m['jump_score']}, Jex {m['jump_excess']}"
            )
    write_json_atomic(out / "field_poses.json", {"poses": field_poses, "results": results})
    ftable = field_pose_table(results)
    write_text_atomic(out / "field_poses.md", ftable)
    plot_field_poses(results, field_poses, out / "world_pose_field.png")
    print(ftable)
    print(
        f"[world_pose] full-training part: {time.perf_counter() - t1:.0f} s; {json.dumps(str(out))}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
