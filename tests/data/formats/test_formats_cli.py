"""nesp-export (atomic output folder, --overwrite, one-line errors), our own layout's writer,
and data.format through prepare_dataset."""

from __future__ import annotations

import pytest
import torch

from nesp_s2l2.cli.export import main
from nesp_s2l2.data import load_dataset, view_rays
from nesp_s2l2.data.config import DataConfig
from nesp_s2l2.data.formats import export_dataset
from nesp_s2l2.data.prepare import prepare_dataset
from nesp_s2l2.data.synthetic import analytic_scene


@pytest.fixture(scope="module")
def ours(tmp_path_factory):
    """The analytic scene written in our transforms.json layout."""
    dataset = analytic_scene(size=12, train_azimuths=4)
    root = tmp_path_factory.mktemp("ours")
    export_dataset(dataset, "nesp", root)
    return dataset, root


def test_our_writer_round_trips_exactly(ours):
    dataset, root = ours
    back = load_dataset(root)
    assert back.meta["layout"] == "transforms.json"
    for split, views in dataset.splits.items():
        for a, b in zip(views, back.splits[split], strict=True):
            assert a.name == b.name
            torch.testing.assert_close(b.stokes, a.stokes, atol=0, rtol=0)
            torch.testing.assert_close(
                view_rays(b).directions, view_rays(a).directions, atol=1e-6, rtol=0
            )


def test_cli_writes_atomically_and_refuses_to_overwrite(ours, tmp_path, capsys):
    _, root = ours
    out = tmp_path / "pandora"
    assert main(["--format", "pandora", "--in", str(root), "--out", str(out)]) == 0
    assert (out / "cameras.npz").is_file() and (out / "images_stokes" / "01_s0.hdr").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pandora"]  # no temporary left
    capsys.readouterr()
    assert main(["--format", "nersp", "--in", str(root), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"nesp-export: {out} exists (pass --overwrite to replace it)"
    assert main(["--format", "nersp", "--in", str(root), "--out", str(out), "--overwrite"]) == 0
    assert (out / "s0" / "0000.npy").is_file() and not (out / "images_stokes").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pandora"]
    # and back into ours from the NeRSP copy
    assert main(["--format", "nesp", "--in", str(out), "--out", str(tmp_path / "back")]) == 0
    assert len(load_dataset(tmp_path / "back").splits["test"]) == 3


def test_cli_errors_are_one_line(ours, tmp_path, capsys):
    _, root = ours
    assert (
        main(["--format", "pandora", "--in", str(tmp_path / "none"), "--out", str(tmp_path / "o")])
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("nesp-export: dataset folder not found") and "\n" not in err
    assert (
        main(
            [
                "--format",
                "pisr",
                "--in",
                str(root),
                "--in-format",
                "idr",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    assert "unknown dataset format 'idr'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    assert "docs/formats.md" in capsys.readouterr().out


def test_data_format_reaches_the_training_dataset(ours, tmp_path):
    source, root = ours
    out = tmp_path / "pandora"
    assert main(["--format", "pandora", "--in", str(root), "--out", str(out)]) == 0
    for fmt in ("pandora", "auto"):
        dataset = prepare_dataset(DataConfig(root=str(out), format=fmt))
        assert dataset.meta["format"] == "pandora"
        assert len(dataset.splits["train"]) == len(source.splits["train"]) == 8
        assert not dataset.splits["test"][0].mask[..., 3].any()  # s3 unobserved everywhere
    with pytest.raises(ValueError, match=r"^format: unknown dataset format 'PANDORA'"):
        load_dataset(out, format="PANDORA")
