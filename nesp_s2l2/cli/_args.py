"""argparse value types and arguments shared by the command-line tools."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from nesp_s2l2.experiments.envmap.common import SPONZA_PATTERN, load_sponza


def add_config_arguments(parser: argparse.ArgumentParser, show_help: str) -> None:
    """The config arguments every config-driven tool takes: ``key.sub=value`` overrides
    (anywhere after the options) and ``--show-config`` (``show_help`` says what it prints);
    parse with :func:`parse_config_args`."""
    parser.add_argument("--show-config", action="store_true", help=show_help)
    parser.add_argument("overrides", nargs="*", metavar="key.sub=value", help="config overrides")


def parse_config_args(
    parser: argparse.ArgumentParser, argv: list[str] | None
) -> argparse.Namespace:
    """Parse a tool with :func:`add_config_arguments` (overrides may be mixed with options);
    ``--out`` is required unless ``--show-config``."""
    args = parser.parse_intermixed_args(argv)
    if args.out is None and not args.show_config:
        parser.error("the following arguments are required: --out")
    return args


def positive_int(text: str) -> int:
    """argparse ``type=``: an integer ≥ 1, with an error that repeats the bad value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def positive_int_list(text: str) -> list[int]:
    """argparse ``type=``: comma-separated integers ≥ 1 (``"4,8,16"``)."""
    values = [v.strip() for v in text.split(",")]
    if not all(values):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated positive integers, got {text!r}"
        )
    return [positive_int(v) for v in values]


def sponza_cubemap(pattern: str) -> np.ndarray:
    """argparse ``type=``: the PSH Sponza cubemap ``(6, 64, 64, 3, 4)`` read from a ``%d``
    pattern (:func:`~nesp_s2l2.experiments.envmap.common.load_sponza`); a missing file is a
    usage error naming it."""
    try:
        return load_sponza(pattern)
    except (FileNotFoundError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_sponza_argument(parser: argparse.ArgumentParser, repo: str | Path) -> None:
    """``--sponza PATTERN`` (read by :func:`sponza_cubemap`); default: the copy vendored in the
    repository at ``repo``."""
    parser.add_argument(
        "--sponza",
        type=sponza_cubemap,
        default=str(Path(repo) / SPONZA_PATTERN),
        metavar="PATTERN",
        help="the PSH Sponza cubemap files, %%d = 0..3 (default: %(default)s)",
    )
