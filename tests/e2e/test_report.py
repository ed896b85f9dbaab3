"""``backsim report``: one self-contained HTML page per output folder, loaded in a real
headless browser (Debian's chromium; CI installs it, see .ci/run)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from backsim.errors import BacksimError
from backsim.studies.report import FolderError, build_report, read_folder
from conftest import SERVO_CASE, invoke

CASE = SERVO_CASE
CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None
)
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None,
    reason="chromium is not installed (apt-get install chromium; CI installs it in .ci/run)",
)


def load_in_browser(page: Path, profile: Path) -> tuple[str, list[str]]:
    """The DOM of ``page`` after its scripts ran, and the console messages."""
    assert CHROMIUM is not None
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    return proc.stdout, console


@pytest.fixture(scope="module")
def compare_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("compare")
    code, _, err = invoke("compare", str(CASE), "--out", str(out), "--no-figures")
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def compare_report(compare_folder: Path) -> tuple[Path, str, str]:
    code, stdout, err = invoke("report", str(compare_folder))
    assert code == 0, err
    return compare_folder / "report.html", stdout, err


def test_report_is_written_atomically_and_its_path_printed(
    compare_report: tuple[Path, str, str],
) -> None:
    page, stdout, _ = compare_report
    assert stdout.strip() == str(page)
    assert page.stat().st_size > 1_000_000  # plotly's JavaScript is inside
    assert not list(page.parent.glob(".report.html.*"))  # no temporary file left


def test_report_is_self_contained(compare_report: tuple[Path, str, str]) -> None:
    text = compare_report[0].read_text(encoding="utf-8")
    # No external script, stylesheet or image: it works offline.
    assert not re.search(r"<script[^>]+src=", text)
    assert not re.search(r"<link[^>]+href=", text)
    # Outside the inlined scripts (plotly.js carries URLs in its strings), no markup
    # refers to anything on a network.
    markup = re.sub(r"<script\b[^>]*>.*?</script>", "", text, flags=re.S)
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", markup)
    for needle in ('id="series-select"', 'id="energy-plot"', 'id="violations"', "table1"):
        assert needle in text, needle


def test_report_contents_of_a_compare_folder(compare_folder: Path) -> None:
    c = read_folder(compare_folder)
    assert c.kinds == ("compare",)
    assert list(c.runs) == ["table1", "table2"]
    assert [s.run for s in c.series] == ["table1", "table2"]
    assert c.display_units["p_A"] == "bar"
    page = build_report(c)
    # The two violations of Table 1 (valve opening beyond +-100 %), in display units.
    assert page.count("valve opening within 100 %") == 2
    assert "137.21 %" in page  # the peak located between output points (137.18 on the grid)


@needs_chromium
@pytest.mark.slow
def test_report_renders_in_a_headless_browser(
    compare_report: tuple[Path, str, str], tmp_path: Path
) -> None:
    dom, console = load_in_browser(compare_report[0], tmp_path / "profile")
    errors = [c for c in console if "Uncaught" in c or "Error" in c]
    assert not errors, errors
    assert 'data-ready="yes"' in dom
    # Time series, energy per phase and energy balance: 3 plots, each plotly SVG.
    assert int(re.search(r'data-plots="(\d+)"', dom).group(1)) == 3
    assert dom.count('class="main-svg"') >= 3
    assert 'id="js-errors"></div>' in dom  # the page's own error box stayed empty


def _fake_sweep(folder: Path) -> None:
    """A small sweep table as ``backsim sweep`` writes it (columns and manifest)."""
    rng = np.random.default_rng(1)
    n = 30
    a_p = rng.uniform(5e-4, 9e-4, n)
    alpha = rng.uniform(0.5, 1.0, n)
    energy = 2e7 * a_p * 0.23 * (1 + alpha) + rng.normal(0, 50, n)
    table = pd.DataFrame(
        {
            "variant_id": [f"{i:06d}-abc" for i in range(n)],
            "index": range(n),
            "A_p": a_p,
            "alpha": alpha,
            "ok": [i != 3 for i in range(n)],
            "feasible": a_p > 6e-4,
            "violations": (a_p <= 6e-4).astype(int),
            "error": ["" if i != 3 else "the integrator failed" for i in range(n)],
            "energy_in_J": np.where(np.arange(n) == 3, np.nan, energy),
        }
    )
    table.to_parquet(folder / "sweep.parquet")
    manifest = {
        "format": "backsim-sweep/1",
        "case": str(CASE),
        "method": "lhs",
        "samples": n,
        "seed": 0,
        "base_variant": "table1",
        "parameters": [
            {"name": "A_p", "low": 5e-4, "high": 9e-4, "levels": None, "unit": "m^2"},
            {"name": "alpha", "low": 0.5, "high": 1.0, "levels": None, "unit": "1"},
        ],
    }
    (folder / "sweep.json").write_text(json.dumps(manifest), encoding="utf-8")
    pareto = {
        "x": {"name": "A_p", "unit": "m^2", "goal": "minimize"},
        "y": {"name": "energy_in_J", "unit": "J", "goal": "minimize"},
        "points": [{"row": 0, "x": 6e-4, "y": 4000.0}, {"row": 1, "x": 7e-4, "y": 3900.0}],
        "front": [{"row": 0, "x": 6e-4, "y": 4000.0}, {"row": 1, "x": 7e-4, "y": 3900.0}],
    }
    (folder / "pareto.json").write_text(json.dumps(pareto), encoding="utf-8")


def test_report_of_a_sweep_folder(tmp_path: Path) -> None:
    _fake_sweep(tmp_path)
    c = read_folder(tmp_path)
    assert c.kinds == ("sweep", "pareto")
    page = build_report(c)
    for needle in ('id="sweep-plot-0"', 'id="sweep-plot-1"', 'id="pareto-plot"'):
        assert needle in page, needle
    assert "Best feasible variants" in page
    if CHROMIUM is not None:
        (tmp_path / "report.html").write_text(page, encoding="utf-8")
        dom, console = load_in_browser(tmp_path / "report.html", tmp_path / "profile")
        assert not [line for line in console if "Uncaught" in line or "Error" in line]
        assert 'data-ready="yes"' in dom
        assert int(re.search(r'data-plots="(\d+)"', dom).group(1)) == 3


def test_report_of_a_folder_without_results_exits_2(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("nothing here", encoding="utf-8")
    code, stdout, err = invoke("report", str(tmp_path))
    assert code == 2
    assert stdout == ""
    assert "not an output folder of backsim" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "report.html").exists()


# -- a folder the page cannot be built from: FolderError, naming the file -----------------


def test_a_missing_folder_or_a_file_is_a_folder_error(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x", encoding="utf-8")
    for path, words in ((tmp_path / "none", "no such folder"), (tmp_path / "file", "is a file")):
        with pytest.raises(FolderError, match=words) as info:
            read_folder(path)
        assert info.value.path == path
        assert isinstance(info.value, BacksimError)


@pytest.mark.parametrize(
    ("name", "content", "key"),
    [
        ("summary.json", {"variants": 5}, "'variants'"),
        ("summary.json", {"variants": {"a": 5}}, "'variants.a'"),
        ("summary.json", {"variants": {"a": {"violations": 3}}}, "'variants.a.violations'"),
        ("summary.json", {"variants": {"a": {"losses_J": [1]}}}, "'variants.a.losses_J'"),
        (
            "summary.json",
            {"variants": {"a": {"violations": [{"variable": ["x"]}]}}},
            "'variants.a.violations[0].variable'",
        ),
        ("summary.json", {"variants": {"a": {}}, "comparison": 3}, "'comparison'"),
        ("summary.json", {"variants": {"a": {}}, "phases": [1]}, "'phases'"),
        ("optimum.json", {"summary": 3}, "'summary'"),
        ("optimum.json", {"summary": {}, "variant_summaries": {"t": []}}, "'variant_summaries.t'"),
    ],
)
def test_read_folder_names_the_file_and_key_of_a_wrong_shape(
    tmp_path: Path, name: str, content: object, key: str
) -> None:
    (tmp_path / name).write_text(json.dumps(content), encoding="utf-8")
    with pytest.raises(FolderError) as info:
        read_folder(tmp_path)
    assert info.value.path == tmp_path / name
    assert f"{key} does not have the shape backsim writes" in str(info.value)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("optimum.json", {"summary": {"energy_in_J": 1.0}, "method": 3}),
        ("optimum.json", {"summary": {"energy_in_J": 1.0}, "design": {"A_p": "x"}}),
        ("pareto.json", {"points": [{"x": "a", "y": 1}]}),
        ("pareto.json", {"x": 3}),
        ("sweep.json", {"parameters": 3}),
    ],
)
def test_build_report_names_the_file_of_a_wrong_shape(
    tmp_path: Path, name: str, content: object
) -> None:
    # Valid JSON that read_folder accepts, of a shape the page cannot show: the file is
    # named (the command line shows the message, never a TypeError's traceback).
    (tmp_path / name).write_text(json.dumps(content), encoding="utf-8")
    with pytest.raises(FolderError, match="does not have the shape backsim writes") as info:
        build_report(read_folder(tmp_path))
    assert info.value.path == tmp_path / name


def test_report_of_a_folder_of_the_wrong_shape_exits_2_naming_the_file(tmp_path: Path) -> None:
    (tmp_path / "pareto.json").write_text('{"x": 3}', encoding="utf-8")
    code, stdout, err = invoke("report", str(tmp_path))
    assert code == 2
    assert stdout == ""
    assert err.startswith(f"backsim: error: {tmp_path / 'pareto.json'}: ")
    assert "shape backsim writes" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "report.html").exists()


def test_the_report_imports_neither_the_case_reader_nor_the_command_line(
    compare_folder: Path,
) -> None:
    # A folder is data: building its page reads no case (the case reader is not even
    # imported), and the report layer lies below the command line.
    script = (
        "import sys\n"
        "from backsim.studies.report import build_report, read_folder\n"
        f"build_report(read_folder({str(compare_folder)!r}))\n"
        "print(sorted(m for m in sys.modules if m.startswith(('backsim.studies.case', "
        "'backsim.cli'))))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == "[]"
