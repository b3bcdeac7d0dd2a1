"""Finished points read back, ``results.csv`` written and read, and the right-sized-model rule
(fewest FLOPs per ray within a tolerance of the best s0 PSNR)."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import typing
from pathlib import Path
from typing import Any

from nesp_s2l2.eval.pareto import pareto_front, select_within
from nesp_s2l2.experiments.sweep.points import SweepPoint
from nesp_s2l2.experiments.sweep.spec import RESULT_COLUMNS
from nesp_s2l2.io.atomic import write_text_atomic

__all__ = ["read_results", "write_results_csv", "parse_csv_rows", "select_defaults"]


def read_results(out: str | os.PathLike, points: list[SweepPoint] | None = None) -> list[dict]:
    """Rows (point.json contents) of the finished points under ``out/points`` (only those of
    ``points`` when given, in that order)."""
    root = Path(out) / "points"
    if points is not None:
        paths = [root / p.point_id / "point.json" for p in points]
    else:
        paths = sorted(root.glob("*/point.json"))
    rows = []
    for p in paths:
        if p.is_file():
            with open(p) as fh:
                rows.append(json.load(fh))
    return rows


def write_results_csv(rows: list[dict], path: str | os.PathLike) -> Path:
    """``results.csv`` with :data:`RESULT_COLUMNS` (missing values empty), atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=RESULT_COLUMNS, extrasaction="ignore")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in RESULT_COLUMNS})
    path = Path(path)
    write_text_atomic(path, buf.getvalue())
    return path


def _num(v: Any) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return math.nan
    return f


def select_defaults(
    rows: list[dict], tolerance_db: float = 0.2, cost: str = "flops_per_ray"
) -> dict[str, dict[str, dict]]:
    """Per scene and head: the cheapest point (by ``cost``) within ``tolerance_db`` of the
    best s0 PSNR (:func:`nesp_s2l2.eval.pareto.select_within`), with the best point and the
    front. Returns ``{scene: {head: {"selected", "best", "front": [point ids]}}}``."""
    out: dict[str, dict[str, dict]] = {}
    for scene in sorted({r["scene"] for r in rows}):
        out[scene] = {}
        for head in sorted({r["head"] for r in rows if r["scene"] == scene}):
            sub = [r for r in rows if r["scene"] == scene and r["head"] == head]
            c = [_num(r.get(cost)) for r in sub]
            a = [_num(r.get("s0_psnr")) for r in sub]
            front = pareto_front(c, a)
            sel = select_within(c, a, tolerance_db)
            if sel is None:
                continue
            best = max(front, key=lambda i: a[i])
            out[scene][head] = {
                "selected": sub[sel],
                "best": sub[best],
                "front": [sub[i]["point_id"] for i in front],
                "cost_key": cost,
                "tolerance_db": tolerance_db,
            }
    return out


# typing helper for tools reading the CSV back
def parse_csv_rows(path: str | os.PathLike) -> list[dict[str, typing.Any]]:
    """results.csv rows with numbers converted back to float (empty → None)."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            conv: dict[str, Any] = {}
            for k, v in r.items():
                if v == "":
                    conv[k] = None
                    continue
                try:
                    conv[k] = float(v) if k not in ("point_id", "scene", "head", "overrides") else v
                except ValueError:
                    conv[k] = v
            rows.append(conv)
    return rows
