"""``nesp-export``: write a dataset in another project's layout (or ours).

Examples::

    nesp-export --format pandora --in data/singularity --out exports/singularity_pandora
    nesp-export --format nersp --in data/singularity --out exports/singularity_nersp
    nesp-export --format nesp --in exports/singularity_pandora --out data/from_pandora

The input is read with :func:`nesp_s2l2.data.load_dataset` (``--in-format``, default: detected),
so any readable layout converts into any writable one. The output folder is written under a
temporary name next to ``--out`` and renamed into place when complete (an existing ``--out`` is
replaced only with ``--overwrite``). Conventions per format: docs/formats.md.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import uuid
from pathlib import Path

WRITERS = ("pandora", "nersp", "pisr", "neisf", "nespof", "angles", "nesp")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="nesp-export",
        description=(
            "Write a dataset folder in the layout of another project (PANDORA, NeRSP, PISR, "
            "NeISF, NeSpoF) so that its own code can train on it, as images per polarizer "
            "angle (angles), or in ours (nesp). Stokes "
            "scale, Stokes frame and camera axes are converted to each project's conventions "
            "(docs/formats.md); nesp_export.json in the output keeps the splits and scale so "
            "that nesp-train reads the result back as it was."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--format", required=True, choices=WRITERS, help="layout to write")
    parser.add_argument("--in", dest="src", required=True, help="dataset folder to read")
    parser.add_argument(
        "--in-format",
        default="auto",
        help="layout of --in: auto (detected), nesp, nespof, pandora, nersp, neisf, pisr, angles",
    )
    parser.add_argument("--out", required=True, help="output folder (must not exist)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from nesp_s2l2.data import load_dataset
    from nesp_s2l2.data.formats import export_dataset

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        print(f"nesp-export: {out} exists (pass --overwrite to replace it)", file=sys.stderr)
        return 2
    tmp = out.with_name(f".{out.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        dataset = load_dataset(args.src, format=args.in_format)
        tmp.mkdir(parents=True)
        export_dataset(dataset, args.format, tmp)
        if out.exists():
            old = out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.old")
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except (FileNotFoundError, ValueError, ImportError) as exc:
        print(f"nesp-export: {exc}", file=sys.stderr)
        return 2
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    views = sum(len(v) for v in dataset.splits.values())
    print(f"nesp-export: wrote {views} views in the {args.format} layout to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
