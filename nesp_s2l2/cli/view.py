"""``nesp-view``: a live viewer of trained runs in the browser (docs/viewer.md).

Examples::

    nesp-view --run runs/rf_demo/s2l2                           # then open http://localhost:8080
    nesp-view --run runs/rf_demo/s2l2 --run runs/rf_demo/duff --port 8081
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

INSTALL_HINT = "the viewer needs the 'viewer' extra: pip install -e '.[viewer]' (viser)"


def build_parser() -> argparse.ArgumentParser:
    from nesp_s2l2.cli._args import positive_int

    parser = argparse.ArgumentParser(
        prog="nesp-view",
        description=(
            "Serve a page (open the printed address in a browser) that renders one or two runs "
            "written by nesp-train from a camera you steer: orbit (drag), pan (right-drag), "
            "zoom (wheel), or snap to a dataset view (drop-down, or click its frustum). Panels "
            "s0 | DoP | AoLP | s1/s0 | s2/s0 per run, the difference of two runs and the "
            "ground truth of the nearest dataset view; a Duff-plane seam overlay; a "
            "wavelength slider for spectral runs. A coarse image follows each camera move, "
            "finer ones while it rests; at a dataset view the image is nesp-render's. "
            "Ctrl-C stops it."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "--run",
        action="append",
        required=True,
        help="run folder (config.yaml + checkpoints/); give it twice to compare two runs",
    )
    parser.add_argument("--port", type=int, default=8080, help="port (the next free one if taken)")
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0 serves every "
        "network interface, so anyone who can reach this machine sees the viewer; from another "
        "machine prefer an SSH tunnel: ssh -L 8080:localhost:8080 <host>)",
    )
    parser.add_argument(
        "--levels",
        type=positive_int,
        nargs="+",
        default=[32, 64],
        metavar="N",
        help="progressive image sizes, about N² pixels each, coarse first",
    )
    parser.add_argument("--device", default=None, help="override train.device (cpu, cuda, auto)")
    parser.add_argument("--chunk", type=int, default=16384, help="rays rendered at once")
    parser.add_argument(
        "--threads",
        type=positive_int,
        default=1,
        help="torch CPU threads (on a busy CPU one thread gives the coarse image several "
        "times sooner than two, docs/viewer.md)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if importlib.util.find_spec("viser") is None:
        print(f"nesp-view: error: {INSTALL_HINT}", file=sys.stderr)
        return 2
    import torch

    from nesp_s2l2.train.runs import load_run
    from nesp_s2l2.viewer.app import ViewerApp
    from nesp_s2l2.viewer.panels import ViewerRun

    torch.set_num_threads(args.threads)
    try:
        if not 0 <= args.port <= 65535:
            raise ValueError(f"--port: expected 0 … 65535, got {args.port}")
        runs = []
        dataset = None
        for run_dir in args.run:
            _, model, dataset = load_run(run_dir, args.device, dataset)
            runs.append(ViewerRun(Path(run_dir).name, model, dataset))
        device = next(runs[0].model.parameters()).device
        app = ViewerApp(runs, args.host, args.port, tuple(args.levels), args.chunk, device)
    except (ValueError, FileNotFoundError) as exc:
        print(f"nesp-view: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"[nesp-view] serving {', '.join(args.run)} at http://localhost:{app.port} (Ctrl-C stops)"
    )
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("[nesp-view] stopping")
    finally:
        app.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
