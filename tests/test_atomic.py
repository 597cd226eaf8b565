"""Outputs are written atomically: an interrupted write leaves the previous file intact."""

import os

import pytest

from qvsym.atomic import write_text_atomic
from qvsym.cli import main


def test_interrupted_write_leaves_the_previous_file_and_no_debris(tmp_path, monkeypatch):
    path = tmp_path / "out.json"
    path.write_text("previous")

    def crash(src, dst):
        raise KeyboardInterrupt   # the process is stopped between writing and renaming

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(path, "new contents")
    assert path.read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_cli_json_and_figure_replace_the_old_files_only_when_complete(tmp_path, capsys, monkeypatch):
    js, fig = tmp_path / "f.json", tmp_path / "f.png"
    js.write_text("old")
    fig.write_bytes(b"old")
    argv = ["frc", "duffing", "--harmonics", "3", "--omega", "0.5:2.5", "--json", str(js), "--plot", str(fig),
            "--force", "--quiet"]
    assert main(argv) == 0
    assert js.read_text().startswith("{") and fig.read_bytes()[:4] == b"\x89PNG"
