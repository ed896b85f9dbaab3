"""The paper examples run as they are, report small errors and save their figures."""

from __future__ import annotations

import importlib.util

import pytest

from conftest import ROOT

EXAMPLES = ROOT / "examples"


def _load(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


@pytest.mark.parametrize(
    ("name", "png", "tolerance"),
    [
        ("paper_valve", "paper_valve.png", 1e-8),
        ("paper_linear_inverse", "paper_fig4_linear_inverse.png", 1e-6),
    ],
)
def test_example_runs_and_saves_its_figure(tmp_path, capsys, name, png, tolerance):
    error = _load(name).main(tmp_path)
    assert error < tolerance
    assert (tmp_path / png).stat().st_size > 10_000
    assert "max" in capsys.readouterr().out
