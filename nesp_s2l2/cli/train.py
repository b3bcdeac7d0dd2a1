"""``nesp-train``: fit a polarimetric radiance field and write a run folder.

Examples::

    nesp-train --config configs/experiments/tiny.yaml --out runs/tiny
    nesp-train --config configs/experiments/demo.yaml --out runs/demo_duff model.head=duff
    nesp-train --out runs/demo_duff --resume            # continue after Ctrl-C
    nesp-train --config configs/experiments/tiny.yaml --show-config train.lr=1e-3
    torchrun --nproc_per_node=2 --no-python nesp-train --config ... --out ...
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nesp_s2l2.cli._args import add_config_arguments, parse_config_args
from nesp_s2l2.eval.report import summary_line
from nesp_s2l2.io.config import config_yaml
from nesp_s2l2.train.config import load_config


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-train",
        description=(
            "Train a polarimetric radiance field (heads: s2l2, duff, duff_linear, theta_phi) on "
            "a Stokes dataset. Writes <out>/config.yaml (resolved config; data.root and "
            "data.generate saved absolute, so the run folder works from any folder), "
            "<out>/checkpoints/last.pt (and previous.pt, the one before), "
            "<out>/train_log.jsonl and <out>/metrics.json (held-out metrics incl. the "
            "singular-band jump metrics, timing, world_size). Ctrl-C saves the last "
            "checkpoint; continue with --resume."
        ),
        epilog=(
            "Overrides: key.sub=value pairs, values parsed as YAML (1e-3 is a float), e.g. "
            "model.head=duff train.steps=500 train.max_seconds=60 sampler.num_samples=64 "
            "(the syntax of nesp-datagen). Unknown keys are errors. Data-parallel: run under "
            "torchrun (gloo on CPU)."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--config", help="experiment YAML (default with --resume: <out>/config.yaml)"
    )
    parser.add_argument("--out", help="run folder to write (required unless --show-config)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue from <out>/checkpoints/last.pt (previous.pt when last.pt is damaged)",
    )
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="reuse a finished run of exactly this config in <out> (nothing is trained), "
        "resume an interrupted one, else train from scratch",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    add_config_arguments(
        parser,
        "print the resolved config (YAML, overrides applied; what <out>/config.yaml would "
        "hold) and exit",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parse_config_args(build_parser(), argv)
    config_path = args.config
    if args.out is None and not args.show_config:
        print("nesp-train: error: --out is required (the run folder)", file=sys.stderr)
        return 2
    if config_path is None:
        if not args.resume:
            print("nesp-train: error: --config is required (unless --resume)", file=sys.stderr)
            return 2
        config_path = str(Path(args.out) / "config.yaml")
        if not Path(config_path).is_file():
            print(
                f"nesp-train: error: --resume: {args.out} is not a run folder (no config.yaml)",
                file=sys.stderr,
            )
            return 2
    try:
        config = load_config(config_path, args.overrides)
    except (ValueError, FileNotFoundError) as exc:
        print(f"nesp-train: error: {exc}", file=sys.stderr)
        return 2
    from nesp_s2l2.train.runs import train_or_reuse

    if args.show_config:
        print(config_yaml(config), end="")
        return 0
    from nesp_s2l2.train.trainer import Trainer

    try:
        if args.reuse:
            run = train_or_reuse(config, args.out, progress=not args.no_progress)
            if run.reused:
                print(f"[nesp-train] {args.out}: reusing the finished run of this config")
            metrics = run.metrics
        else:
            trainer = Trainer(config, args.out, resume=args.resume, progress=not args.no_progress)
            metrics = trainer.train()
    except KeyboardInterrupt:
        return 130
    except (ValueError, FileNotFoundError) as exc:
        print(f"nesp-train: error: {exc}", file=sys.stderr)
        return 2
    finally:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            dist.destroy_process_group()
    if metrics:
        print(f"[nesp-train] {args.out}/metrics.json: {summary_line(metrics)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
