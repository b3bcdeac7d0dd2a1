"""nesp-view's one-line errors: a run that cannot be loaded (as nesp-render says it), no
viser installed, a bad port."""

from __future__ import annotations

import importlib.util

from nesp_s2l2.cli import render as render_cli
from nesp_s2l2.cli import view as view_cli


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_unloadable_run_is_nesp_renders_one_line_error(tmp_path, capsys):
    missing = tmp_path / "no_such_run"
    assert render_cli.main(["--run", str(missing)]) == 2
    render_line = _error_line(capsys)
    assert view_cli.main(["--run", str(missing), "--port", "0"]) == 2
    view_line = _error_line(capsys)
    assert render_line.startswith("nesp-render: error: ") and str(missing) in render_line
    assert view_line == render_line.replace("nesp-render", "nesp-view", 1)


def test_without_viser_says_how_to_install(monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "viser" else real(name, *a)
    )
    assert view_cli.main(["--run", "anything"]) == 2
    line = _error_line(capsys)
    assert line.startswith("nesp-view: error:") and "pip install" in line and "[viewer]" in line


def test_bad_port_is_one_line(capsys, tmp_path):
    assert view_cli.main(["--run", str(tmp_path), "--port", "70000"]) == 2
    assert "--port" in _error_line(capsys)


def test_ctrl_c_stops_the_server(monkeypatch, capsys):
    """Ctrl-C (KeyboardInterrupt in the serving loop) exits 0 and frees the port (an
    untrained model stands in for a run)."""
    import socket
    import types

    from nesp_s2l2.data.synthetic import analytic_scene
    from nesp_s2l2.train import runs
    from nesp_s2l2.train.experiment import model_of

    from .conftest import need, tiny_config

    need(importlib.util.find_spec("viser") is not None, "viser (pip install -e '.[viewer]')")

    config = tiny_config("duff")
    scene = analytic_scene(size=8, train_azimuths=2, test_azimuths=(22.0,))
    model = model_of(config, scene.scene_bbox, 3).eval()
    monkeypatch.setattr(
        runs, "load_run", lambda run_dir, device=None, dataset=None: (config, model, scene)
    )

    def interrupt(_seconds):
        raise KeyboardInterrupt

    monkeypatch.setattr(view_cli, "time", types.SimpleNamespace(sleep=interrupt))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert view_cli.main(["--run", "stand_in", "--host", "127.0.0.1", "--port", str(port)]) == 0
    out = capsys.readouterr().out
    assert f"http://localhost:{port}" in out and "stopping" in out
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))  # the server let go of its port


def test_the_viewer_listens_on_this_machine_only_unless_told():
    """No --host: the loopback address (a viewer on 0.0.0.0 is open to the whole network)."""
    import inspect

    from nesp_s2l2.viewer.app import ViewerApp

    assert view_cli.build_parser().parse_args(["--run", "r"]).host == "127.0.0.1"
    assert view_cli.build_parser().parse_args(["--run", "r", "--host", "0.0.0.0"]).host == "0.0.0.0"
    assert inspect.signature(ViewerApp).parameters["host"].default == "127.0.0.1"
