"""``nesp-datagen``: render a synthetic polarized multi-view dataset with Mitsuba 3."""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
from pathlib import Path

import yaml

from data_gen.config import ConfigError, load_dataset_config
from nesp_s2l2.cli._args import add_config_arguments, parse_config_args
from nesp_s2l2.io.config import config_yaml

__all__ = ["main", "PRESET_DIR", "list_presets", "resolve_config"]

PRESET_DIR = Path(__file__).resolve().parents[1] / "configs" / "data"


def list_presets() -> dict[str, str]:
    """Preset name → first line of its description (configs/data/*.yaml)."""
    out: dict[str, str] = {}
    for path in sorted(PRESET_DIR.glob("*.yaml")):
        try:
            data = yaml.safe_load(path.read_text()) or {}
            desc = str(data.get("description", "")).strip().splitlines()
        except (yaml.YAMLError, OSError, AttributeError):
            desc = ["(unreadable)"]
        out[path.stem] = desc[0] if desc else ""
    return out


def resolve_config(name_or_path: str) -> Path:
    """A config path, or a preset name (``tiny`` → configs/data/tiny.yaml)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    preset = PRESET_DIR / f"{name_or_path}.yaml"
    if preset.is_file():
        return preset
    raise ConfigError(
        f"{name_or_path}: no such config file or preset (presets: {sorted(list_presets())})"
    )


def _parser() -> argparse.ArgumentParser:
    presets = list_presets()
    lines = "\n".join(
        textwrap.fill(desc, 96, initial_indent=f"  {name:<13} ", subsequent_indent=" " * 16)
        for name, desc in presets.items()
    )
    parser = argparse.ArgumentParser(
        prog="nesp-datagen",
        description=textwrap.fill(
            "Render a polarized multi-view dataset with Mitsuba 3 (stokes integrator over "
            "path): one EXR per view with channels S0.R ... S3.B in the Mitsuba camera frame, "
            "PNG previews, and a Blender-style transforms.json (OpenGL camera-to-world, "
            "stokes_frame, scene_bbox, world pose, variant). Read it with "
            "nesp_s2l2.data.load_dataset.",
            96,
        ),
        epilog=(
            f"presets (configs/data/; pass the name or a path):\n{lines or '  (none)'}\n\n"
            "overrides: key.sub=value pairs (anywhere after the command), values parsed as\n"
            "YAML, the syntax of nesp-train; applied in order, then the convenience flags:\n"
            "  nesp-datagen --config tiny --out data/t render.spp=64 "
            "'world_pose.euler_xyz_deg=[0, 0, 90]'\n"
            "--res, --spp, --seed, --variant, --world-pose, --views stand for render.width and\n"
            "render.height, render.spp, render.seed, render.variant, world_pose.euler_xyz_deg,\n"
            "cameras.groups. Unknown keys are errors; --show-config prints the result.\n\n"
            "example: nesp-datagen --config tiny --out data/tiny"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--config", required=True, help="YAML config file or preset name")
    parser.add_argument(
        "--out", help="output folder (refused if not empty; required unless --show-config)"
    )
    parser.add_argument(
        "--views", type=int, help="number of TRAIN views (spread over the train camera groups)"
    )
    parser.add_argument("--res", type=int, help="image width in pixels (height keeps aspect)")
    parser.add_argument("--spp", type=int, help="samples per pixel")
    parser.add_argument("--seed", type=int, help="base random seed (cameras and renders)")
    parser.add_argument(
        "--variant",
        help="Mitsuba variant (default from the config, usually 'auto': "
        "llvm_ad_spectral_polarized when a working libLLVM >= 17 is found, else "
        "scalar_spectral_polarized)",
    )
    parser.add_argument(
        "--world-pose",
        metavar="AX,AY,AZ",
        help="rotate scene and cameras together: Euler angles in degrees about the world x, "
        "then y, then z (the paper's Fig. 13 experiment); overrides the config's world_pose",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset")
    parser.add_argument(
        "--resume", action="store_true", help="render only the views missing from --out"
    )
    parser.add_argument(
        "--shard",
        metavar="K/N",
        help="render only views i with i %% N == K into --out (run N processes, K = 0..N-1, "
        "on one or several machines sharing the folder); implies --resume. Under torchrun "
        "(RANK / WORLD_SIZE set) the shard is taken from the environment. The shard that "
        "completes the set writes transforms.json",
    )
    parser.add_argument(
        "--renders-from",
        metavar="DIR",
        help="read each view's clean Stokes from the EXRs of DIR (a dataset generated with "
        "the same settings, the capture aside) instead of rendering: only the capture "
        "(e.g. another capture.exposure) is simulated",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="render nothing: exit 0 if --out holds a complete dataset of these settings, "
        "else 1 and say why (its manifest, data_gen.manifest)",
    )
    parser.add_argument("--no-previews", action="store_true", help="skip the PNG previews")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_arguments(parser, "print the resolved config (YAML, overrides applied) and exit")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parse_config_args(_parser(), argv)
    try:
        from data_gen.config import with_overrides
        from data_gen.dataset import generate
        from data_gen.flags import flag_overrides, parse_shard
        from data_gen.manifest import dataset_mismatch
        from nesp_s2l2.io.manifest import source_fingerprint

        shard = None
        if args.shard is not None:
            shard = parse_shard(args.shard)
        elif int(os.environ.get("WORLD_SIZE", "1")) > 1 and "RANK" in os.environ:
            shard = parse_shard(f"{os.environ['RANK']}/{os.environ['WORLD_SIZE']}")

        config_path = resolve_config(args.config)
        cfg = load_dataset_config(config_path, args.overrides)
        pose = None
        if args.world_pose is not None:
            try:
                pose = [float(a) for a in args.world_pose.split(",")]
            except ValueError as exc:
                raise ValueError(
                    f"--world-pose: expected AX,AY,AZ in degrees, got {args.world_pose!r}"
                ) from exc
        flags = flag_overrides(
            cfg,
            views=args.views,
            res=args.res,
            spp=args.spp,
            seed=args.seed,
            variant=args.variant,
            world_pose=pose,
        )
        cfg = with_overrides(cfg, flags)
        if args.show_config:
            print(config_yaml(cfg.to_yaml_dict()), end="")
            return 0
        if args.check:
            if args.out is None:
                raise ValueError("--check needs --out (the dataset folder to check)")
            problem = dataset_mismatch(cfg, args.out)
            print(problem or f"{args.out}: up to date with {cfg.source}")
            return 0 if problem is None else 1
        result = generate(
            cfg,
            args.out,
            overwrite=args.overwrite,
            resume=args.resume,
            previews=not args.no_previews,
            progress=not args.quiet,
            shard=shard,
            renders_from=args.renders_from,
            source_fingerprint=source_fingerprint(config_path, [*args.overrides, *flags]),
        )
    except (ConfigError, ValueError, RuntimeError, FileNotFoundError) as exc:
        print(f"nesp-datagen: error: {exc}", file=sys.stderr)
        return 2
    if args.renders_from is not None:
        print(
            f"{result.out}: {result.views_rendered}/{result.views_total} views captured from "
            f"the renders of {args.renders_from} in {result.seconds_total:.1f} s"
        )
        return 0
    print(
        f"{result.out}: {result.views_rendered}/{result.views_total} views rendered "
        f"({result.width}x{result.height}, {result.spp} spp, {result.variant}) in "
        f"{result.seconds_total:.1f} s; {result.seconds_per_view:.3f} s/view, "
        f"{result.samples_per_second / 1e6:.2f} M samples/s"
        + ("" if shard is None else f" [shard {shard[0]}/{shard[1]}]")
    )
    if not result.complete:
        print(f"{result.out}: other shards still missing; their last one writes transforms.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
