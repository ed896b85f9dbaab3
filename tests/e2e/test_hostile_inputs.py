"""Hostile and careless input: every case ends with a clear message and its exit code.

The classes of issue 10: names that would escape ``--out``, case files that would run
code, folders shared by two commands, arithmetic in quantities, broken contracts
(memory, malformed result files, unusable ``--out``), nonsense physics. Each case runs
the command line in this process (a hang guard ends it after 120 s) from a scratch
folder and checks: the exit code, a one-paragraph ``backsim: error:`` message naming the
key, no traceback, and nothing written outside ``--out``.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from backsim.cli import main
from backsim.io import OutputFolder, inside, name_problem
from backsim.units import UnitError, parse_quantity
from conftest import SERVO_CASE

SERVO = SERVO_CASE
HANG_GUARD_S = 120
#: The servo case's position reference read from ``x.csv`` beside the case instead.
CSV_DUTY_CYCLE = {
    r"^points = \[\[0\.0, 0\.0\].*$": 'csv = "x.csv"\ntime_column = "t"\nvalue_column = "x"'
}


class _Hang(BaseException):
    pass


@contextlib.contextmanager
def _guard() -> Iterator[None]:
    """Fail (instead of hanging the suite) if the body takes longer than the guard."""

    def alarm(signum: int, frame: object) -> None:
        raise _Hang(f"no answer after {HANG_GUARD_S} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(HANG_GUARD_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _tree(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


def _servo(tmp: Path, replace: dict[str, str] | None = None, append: str = "") -> Path:
    """The servo case in ``tmp/case/case.toml``, with ``replace`` (regex -> text) applied
    and ``append`` added; a short cycle keeps the runs fast."""
    text = SERVO.read_text(encoding="utf-8")
    for pattern, new in (replace or {}).items():
        text, n = re.subn(pattern, new, text, count=1, flags=re.M)
        assert n == 1, pattern
    folder = tmp / "case"
    folder.mkdir(exist_ok=True)
    path = folder / "case.toml"
    path.write_text(text + append, encoding="utf-8")
    return path


def _cli(
    tmp: Path,
    capsys: pytest.CaptureFixture[str],
    *argv: str,
    out: str | None = "out",
    writes: str | None = None,
) -> tuple[int, str, str]:
    """Run ``backsim ARGV [--out tmp/work/out]`` from ``tmp/work``; check that nothing
    appears outside ``--out`` (or ``writes``, for report) and that no traceback is shown."""
    work = tmp / "work"
    work.mkdir(exist_ok=True)
    before = _tree(tmp)
    cwd = os.getcwd()
    os.chdir(work)
    try:
        with _guard():
            code = main([*argv, *(["--out", out] if out else [])])
    finally:
        os.chdir(cwd)
    captured = capsys.readouterr()
    target = out or writes
    outside = {
        p
        for p in _tree(tmp) - before
        if not (target and (p == work / target or (work / target) in p.parents))
    }
    assert not outside, f"written outside --out: {sorted(map(str, outside))}"
    assert "Traceback" not in captured.err
    return code, captured.out, captured.err


def _one_error(err: str, *words: str) -> None:
    lines = [line for line in err.splitlines() if line.startswith("backsim: error:")]
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], (w, lines[0])


# -- 1. names that would escape --out ---------------------------------------------------

BAD_VARIANTS = [
    "../../x",
    "/abs/path",
    "..",
    ".",
    "",
    "a/b",
    "a\\\\b",
    "summary.json",
    "Summary.JSON",
    ".hidden",
    "trailing.",
    "with space",
    "x" * 80,
    "comparison.png",
    "parts",
]


@pytest.mark.parametrize("name", BAD_VARIANTS)
def test_variant_names_that_would_leave_out_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    case = _servo(tmp_path, append=f'\n[variants."{name}"]\nlabel = "bad"\n')
    code, _, err = _cli(tmp_path, capsys, "compare", str(case), "--no-figures")
    assert code == 2
    _one_error(err, "variants.", "cannot name an output folder")
    assert not (tmp_path / "work" / "out").exists()


@pytest.mark.parametrize(
    ("name", "ok"),
    [("table1", True), ("design-2.5", True), ("a_b-C.d", True), ("a..b", False), ("é", False)],
)
def test_name_rule(name: str, ok: bool) -> None:
    assert (name_problem(name) is None) is ok


def test_every_write_is_proven_inside_the_folder(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    os.symlink(tmp_path, tmp_path / "out" / "link")
    for rel in ("../x", "/etc/passwd", "link/x", "a/../../x", ""):
        with pytest.raises(OSError, match="--out"):
            inside(tmp_path / "out", rel)
    assert inside(tmp_path / "out", "a/b.csv") == tmp_path / "out" / "a" / "b.csv"


# -- 2. a case file is data -------------------------------------------------------------

EVIL = "from pathlib import Path\nPath(__file__).with_name('RAN').write_text('x')\n"


@pytest.mark.parametrize(
    "model",
    [
        'name = "os:abort"',
        'name = "builtins:breakpoint"',
        'name = "evil:Drive"',
        'name = "subprocess:run"',
    ],
)
def test_a_case_file_does_not_import_modules(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], model: str
) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': model})
    (case.parent / "evil.py").write_text(EVIL, encoding="utf-8")
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "evil.py").write_text(EVIL, encoding="utf-8")  # the current folder
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "model.name", "does not import modules")
    assert not (case.parent / "RAN").exists() and not (tmp_path / "work" / "RAN").exists()


@pytest.mark.parametrize(
    ("file", "words"),
    [
        ('"../evil.py"', ("model.file", "inside the case file's folder")),
        ('"/etc/passwd"', ("model.file", "inside the case file's folder")),
        ('"missing.py"', ("model.file", "no such file")),
        ('"notes.txt"', ("model.file", "not a Python file")),
        ('"drive.py"', ("model.name", "defines no 'Drivee'", "did you mean Drive")),
        ("42", ("model.file", "expected a Python file")),
    ],
)
def test_model_files_are_named_explicitly_next_to_the_case(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], file: str, words: tuple[str, ...]
) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': f'name = "Drivee"\nfile = {file}'})
    (tmp_path / "evil.py").write_text(EVIL, encoding="utf-8")
    (case.parent / "notes.txt").write_text("x", encoding="utf-8")
    (case.parent / "drive.py").write_text(
        "from backsim.library.servo import FlatServoDrive\n"
        "class Drive(FlatServoDrive):\n    pass\n",
        encoding="utf-8",
    )
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, *words)
    assert not (tmp_path / "RAN").exists()


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ("def Drive():\n    return 1\n", ("is function, not a Component class",)),
        (
            "import backsim as bs\nclass Drive(bs.Component):\n"
            "    def __init__(self):\n        raise RuntimeError('no pump')\n",
            ("Drive() failed: RuntimeError: no pump",),
        ),
        ("raise SystemExit(3)\n", ("called exit()",)),
        ("def (:\n", ("failed to load: SyntaxError",)),
    ],
)
def test_a_broken_model_file_is_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], body: str, words: tuple[str, ...]
) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': 'name = "Drive"\nfile = "drive.py"'})
    (case.parent / "drive.py").write_text(body, encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, *words)


def test_a_model_file_next_to_the_case_is_used(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': 'name = "Drive"\nfile = "drive.py"'})
    (case.parent / "drive.py").write_text(
        "from backsim.library.servo import FlatServoDrive\n"
        "class Drive(FlatServoDrive):\n    pass\n",
        encoding="utf-8",
    )
    code, out, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 0, err
    assert "drive.py:Drive" in out


def test_report_reads_data_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A crafted result folder whose summary names a case with a model file that runs
    # code: report builds the page from the JSON and never reads the case.
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': 'name = "Drive"\nfile = "evil.py"'})
    (case.parent / "evil.py").write_text(EVIL, encoding="utf-8")
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    crafted = {
        "title": "crafted",
        "case": str(case),
        "variants": {"a": {"label": "a"}},
        "display_units": {"p_A": "bar"},
        "limits": [],
    }
    (out / "summary.json").write_text(json.dumps(crafted), encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "report", "out", out=None, writes="out")
    assert code == 0, err
    assert (out / "report.html").is_file()
    assert not (case.parent / "RAN").exists()


# -- 3. one folder, one run ------------------------------------------------------------


def test_a_folder_held_by_another_command_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    out = tmp_path / "work" / "out"
    with OutputFolder(out, marker="summary.json"):
        code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 2
    _one_error(err, "another backsim command", f"pid {os.getpid()}")
    assert not (out / "summary.json").exists()


def test_leftovers_of_a_killed_run_are_cleaned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # What a run killed mid-write leaves: a staging folder, a temporary file, an old
    # summary beside a time series of another run (a file the new run does not write).
    out = tmp_path / "work" / "out"
    (out / ".staging-123-abc" / "table1").mkdir(parents=True)
    (out / ".summary.json.xyz.tmp").write_text("{", encoding="utf-8")
    (out / "old").mkdir()
    (out / "old" / "timeseries.csv").write_text("t\n0\n", encoding="utf-8")
    (out / ".backsim-files.json").write_text('{"files": ["old/timeseries.csv"]}')
    (out / "mine.txt").write_text("not backsim's", encoding="utf-8")
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 0, err
    names = {p.relative_to(out).as_posix() for p in out.rglob("*")}
    assert not any(n.startswith(".staging") or n.endswith(".tmp") for n in names), names
    assert "old/timeseries.csv" not in names  # the previous run's file, not rewritten
    assert "mine.txt" in names  # a file backsim did not write stays
    assert {"summary.json", "table1/timeseries.csv", "table1/timeseries.parquet"} <= names
    mode = (out / "summary.json").stat().st_mode & 0o777
    assert mode == 0o666 & ~_umask()


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# -- 5. quantities are read, not evaluated ---------------------------------------------


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('"9**9**9 kg"', ("parameters.m", "arithmetic", "not evaluated")),
        ('"9**9**6 kg"', ("parameters.m", "not evaluated")),
        ('"2*3 kg"', ("parameters.m", "not evaluated")),
        ('"1e999 kg"', ("parameters.m", "not finite")),
        ('"nan kg"', ("parameters.m", "not a number with a unit")),
        ('"50 banana"', ("parameters.m", "'banana' is not a unit")),
        ('"50 kg^99"', ("parameters.m", "out of range")),
        ('"50 kg**kg"', ("parameters.m", "must stand between two units")),
        ('"50 (kg"', ("parameters.m", "without its ')'")),
        ('"50 m"', ("parameters.m", "dimension")),
        ('"' + "1" * 300 + ' kg"', ("parameters.m", "longer than")),
    ],
)
def test_quantities_follow_a_strict_grammar(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, words: tuple[str, ...]
) -> None:
    case = _servo(tmp_path, {r"^m = .*$": f"m = {text}"})
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, *words)


def test_quantity_grammar_reads_what_engineers_write() -> None:
    for text, si in [
        ("150 bar", 1.5e7),
        ("3cm^2", 3e-4),
        ("100 N*s/m", 100.0),
        ("2 N.m", 2.0),
        ("1 kg/(m*s^2)", 1.0),
        ("5 L/min", 5e-3 / 60),
        ("1200/s", 1200.0),
        ("2.5 %", 0.025),
        ("1 m^3/(s*Pa^0.5)", 1.0),
        ("4 Ohm", 4.0),
    ]:
        value, unit = parse_quantity(text)
        from backsim.units import to_si

        assert to_si(value, unit) == pytest.approx(si, rel=1e-12), text
    with pytest.raises(UnitError):
        parse_quantity("9**9**9 kg")


def test_a_constraint_with_arithmetic_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(
        tmp_path,
        capsys,
        "optimize",
        str(case),
        "--design",
        "A_p=3cm^2:10cm^2",
        "--constraint",
        "max(p_A) <= 9**9**9 bar",
    )
    assert code == 2
    _one_error(err, "--constraint", "not evaluated")
    assert not (tmp_path / "work" / "out").exists()


def test_a_sweep_range_with_arithmetic_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "sweep", str(case), "--param", "m=1kg:9**9**9kg:3")
    assert code == 2
    _one_error(err, "--param", "not evaluated")


# -- 7. contracts ----------------------------------------------------------------------


def test_an_output_grid_too_fine_is_refused_before_building(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "1 ns"'})
    code, _, err = _cli(tmp_path, capsys, "run", str(case))
    assert code == 2
    _one_error(err, "simulation.output_step", "output points")
    assert not (tmp_path / "work" / "out").exists()


@pytest.mark.parametrize("command", ["run", "compare", "optimize"])
def test_out_that_is_a_file_is_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    case = _servo(tmp_path)
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "out").write_text("precious", encoding="utf-8")
    extra = ["--design", "A_p=3cm^2:10cm^2"] if command == "optimize" else []
    code, stdout, err = _cli(tmp_path, capsys, command, str(case), *extra)
    assert code == 2
    _one_error(err, "--out", "is a file")
    assert stdout == ""  # refused before anything was built or simulated
    assert (tmp_path / "work" / "out").read_text(encoding="utf-8") == "precious"


@pytest.mark.parametrize(
    ("name", "content", "words"),
    [
        ("summary.json", '{"title": "x", "vari', ("summary.json", "not valid JSON")),
        ("summary.json", "[1, 2]", ("summary.json", "not an object")),
        ("summary.json", b"\xff\xfe", ("summary.json", "not UTF-8")),
        ("summary.json", '{"variants": 5}', ("shape backsim writes",)),
        ("summary.json", '{"variants": {}, "limits": 3}', ("'limits' is not a list",)),
        ("optimum.json", '{"summary": [}', ("optimum.json", "not valid JSON")),
        ("a/timeseries.parquet", b"PAR1 not really", ("timeseries.parquet", "Parquet")),
        ("sweep.parquet", b"garbage", ("sweep.parquet", "Parquet")),
    ],
)
def test_report_on_a_damaged_folder(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    content: str | bytes,
    words: tuple[str, ...],
) -> None:
    out = tmp_path / "work" / "out"
    (out / name).parent.mkdir(parents=True, exist_ok=True)
    if isinstance(content, bytes):
        (out / name).write_bytes(content)
    else:
        (out / name).write_text(content, encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "report", "out", out=None)
    assert code == 2
    _one_error(err, *words)
    assert not (out / "report.html").exists()


def test_report_on_a_folder_without_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "work" / "empty").mkdir(parents=True)
    code, _, err = _cli(tmp_path, capsys, "report", "empty", out=None)
    assert code == 2
    _one_error(err, "not an output folder of backsim")


def test_sweep_out_that_is_a_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    (tmp_path / "work").mkdir()
    (tmp_path / "work" / "out").write_text("precious", encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "sweep", str(case), "--param", "m=10kg:20kg:2")
    assert code == 2
    _one_error(err, "--out", "is a file")
    assert (tmp_path / "work" / "out").read_text(encoding="utf-8") == "precious"


# -- 8. nonsense physics ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("line", "value", "key"),
    [
        (r"^m = .*$", 'm = "-50 kg"', "parameters.m"),
        (r"^m = .*$", 'm = "0 kg"', "parameters.m"),
        (r"^p_S = .*$", 'p_S = "-200 bar"', "parameters.p_S"),
        (r"^alpha = .*$", "alpha = 1.5", "variants.table1.alpha"),
    ],
)
def test_parameters_outside_their_physical_domain_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], line: str, value: str, key: str
) -> None:
    case = _servo(tmp_path, {line: value})
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 2
    _one_error(err, key, "it must be")
    assert not (tmp_path / "work" / "out").exists()


# -- 9. scale --------------------------------------------------------------------------


def test_a_table_larger_than_memory_is_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from backsim.library import signals

    monkeypatch.setattr(signals, "MAX_TABLE_POINTS", 1000)
    case = _servo(tmp_path, CSV_DUTY_CYCLE)
    rows = "\n".join(f"{i * 1e-3:.6f},0.0" for i in range(5000))
    (case.parent / "x.csv").write_text(f"t,x\n{rows}\n", encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "duty_cycle.x_p.csv", "1,000")


def test_optimize_where_no_design_simulates_exits_1_with_its_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # An overlapped valve (x_o > 0) cannot deliver the cycle from rest: every design of
    # these bounds fails. --help promises exit code 1 with the files written.
    case = _servo(tmp_path)
    code, stdout, err = _cli(
        tmp_path,
        capsys,
        "optimize",
        str(case),
        "--design",
        "x_o=0.005:0.02",
        "--max-evals",
        "3",
        "--starts",
        "1",
        "--workers",
        "1",
        "--no-jit",
    )
    assert code == 1, err
    assert "no design within the bounds simulates" in stdout
    out = tmp_path / "work" / "out"
    optimum = json.loads((out / "optimum.json").read_text(encoding="utf-8"))
    assert optimum["feasible"] is False and optimum["summary"] is None and optimum["error"]
    assert optimum["failed_evaluations"] == optimum["evaluations"] >= 1
    assert (out / "evaluations.csv").is_file()


def test_a_sweep_range_outside_the_domain_is_refused_up_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "sweep", str(case), "--param", "m=-50kg:0kg:3")
    assert code == 2
    _one_error(err, "--param", "every value of the parameter m", "> 0 kg")
    assert not (tmp_path / "work" / "out" / "sweep.parquet").exists()


def test_results_larger_than_memory_are_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib

    grid = importlib.import_module("backsim.simulate.grid")
    monkeypatch.setattr(grid, "available_memory", lambda: 50_000_000)
    # 1.6e5 points x ~90 variables x 32 B: about 0.5 GB against the 50 MB "available".
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "10 us"'})
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 2
    _one_error(err, "the results would take about", "output points", "larger output step")
    assert not (tmp_path / "work" / "out").exists()


# -- found by an independent probe: links, records and devices in shared folders --------


def test_a_lock_file_that_links_outside_is_replaced_not_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    precious = tmp_path / "precious.txt"
    precious.write_text("precious", encoding="utf-8")
    os.symlink(precious, out / ".backsim.lock")
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 0, err
    assert precious.read_text(encoding="utf-8") == "precious"


def test_only_backsims_own_files_are_ever_removed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A crafted record of "the previous run's files", a user's temporary file in a
    # folder of --out, and a link from --out to a folder outside with a .tmp file in it.
    case = _servo(tmp_path)
    out = tmp_path / "work" / "out"
    (out / "mydata").mkdir(parents=True)
    (out / "mydata" / ".draft.tmp").write_text("mine", encoding="utf-8")
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / ".keep.tmp").write_text("mine", encoding="utf-8")
    os.symlink(elsewhere, out / "linked")
    (out / ".backsim-files.json").write_text(
        json.dumps({"files": ["notes.txt", "mydata/.draft.tmp", "../precious", "/etc/hosts"]}),
        encoding="utf-8",
    )
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 0, err
    assert (out / "notes.txt").is_file() and (out / "mydata" / ".draft.tmp").is_file()
    assert (elsewhere / ".keep.tmp").is_file()


def test_an_empty_out_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--out", "", out=None)
    assert code == 2
    assert "--out" in err and "empty folder name" in err
    assert not (tmp_path / "work" / "summary.json").exists()


def test_an_empty_variant_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--variant=", "--no-figures")
    assert code == 2
    _one_error(err, "there is no variant ''")


def _fifo(path: Path) -> Path:
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_a_case_file_that_is_not_a_regular_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    (tmp_path / "work").mkdir()
    path = tmp_path / "work" / "case.toml"
    if kind == "fifo":
        _fifo(path)
    elif kind == "device":
        os.symlink("/dev/zero", path)
    else:
        path.mkdir()
    code, _, err = _cli(tmp_path, capsys, "check", "case.toml", out=None)
    assert code == 2
    _one_error(err, "is not a regular file")


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_a_csv_duty_cycle_that_is_not_a_regular_file_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str
) -> None:
    case = _servo(tmp_path, CSV_DUTY_CYCLE)
    if kind == "fifo":
        _fifo(case.parent / "x.csv")
    else:
        os.symlink("/dev/zero", case.parent / "x.csv")
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "duty_cycle.x_p.csv", "not a regular file")


def test_deeply_nested_toml_is_a_case_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(
        tmp_path, {r"^points = \[\[0\.0, 0\.0\].*$": "points = " + "[" * 5000 + "]" * 5000}
    )
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    assert err.startswith("backsim: error: ") and str(case) in err


@pytest.mark.parametrize(
    ("pattern", "text", "words"),
    [
        (r"^x_o = .*$", 'x_o = "-1 %%"', ("follows a unit directly",)),
        (r"^m = .*$", 'm = "50 kgkg"', ("'kgkg' is not a unit",)),
        (r"^x_o = .*$", 'x_o = "3 dB"', ("logarithmic unit",)),
        (r"order = 5", "order = 10000000", ("order", "<= 20")),
        (r"v_max = \"0.1 m/s\"", 'v_max = "0.1 m/s", points = 1000000000', ("points",)),
    ],
)
def test_values_that_would_be_misread_or_crawl_are_refused(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    pattern: str,
    text: str,
    words: tuple[str, ...],
) -> None:
    case = _servo(tmp_path, {pattern: text})
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, *words)


def test_a_model_file_importing_a_sibling_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': 'name = "Drive"\nfile = "drive.py"'})
    (case.parent / "helper.py").write_text("X = 1\n", encoding="utf-8")
    (case.parent / "drive.py").write_text("import helper\n", encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "model.file", "No module named 'helper'", "loaded on its own")


def test_a_model_file_that_is_a_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    case = _servo(tmp_path, {r'^name = "servo-flat".*$': 'name = "Drive"\nfile = "."'})
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "model.file", "is a folder")


def test_report_where_a_folder_is_in_the_way(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "work" / "out"
    (out / "report.html").mkdir(parents=True)
    (out / "summary.json").write_text(
        json.dumps({"title": "x", "variants": {"a": {"label": "a"}}}), encoding="utf-8"
    )
    code, _, err = _cli(tmp_path, capsys, "report", "out", out=None, writes="out")
    assert code == 2
    _one_error(err, "report.html", "a folder is in the way")


def test_an_exact_table_of_a_million_points_is_refused() -> None:
    import numpy as np

    from backsim.library.signals import MAX_EXACT_POINTS, Table

    t = np.linspace(0.0, 1.0, MAX_EXACT_POINTS + 1)
    with pytest.raises(ValueError, match="restarts the integration"):
        Table(tuple(t), tuple(t), sampled=False)


def test_an_interrupt_after_the_simulations_keeps_every_finished_variant(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from backsim.interrupts import Interrupted
    from backsim.studies.compare import CompareStudy

    def interrupted(*args: object, **kwargs: object) -> list[Path]:
        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(CompareStudy, "write", interrupted)  # Ctrl-C while writing
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "compare", str(case), "--no-figures")
    assert code == 130
    out = tmp_path / "work" / "out"
    assert (out / "table1" / "timeseries.csv").is_file()
    assert (out / "table2" / "timeseries.parquet").is_file()
    assert not (out / "summary.json").exists()
    assert "finished variant(s) table1, table2" in err and "incomplete" in err


# -- found by the second probe ---------------------------------------------------------


def test_a_lock_file_hard_linked_to_a_file_outside_is_not_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "10 ms"'})
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    precious = tmp_path / "precious.txt"
    precious.write_text("precious", encoding="utf-8")
    os.link(precious, out / ".backsim.lock")
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 0, err
    assert precious.read_text(encoding="utf-8") == "precious"


@pytest.mark.parametrize("record", ["[" * 100_000 + "]" * 100_000, "x" * (2 * 1024 * 1024)])
def test_a_damaged_record_of_the_folders_files_is_ignored(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], record: str
) -> None:
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "10 ms"'})
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    (out / ".backsim-files.json").write_text(record, encoding="utf-8")
    code, _, err = _cli(tmp_path, capsys, "run", str(case), "--no-figures")
    assert code == 0, err
    assert (out / "summary.json").is_file()


def test_sweep_parts_linked_outside_are_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "10 ms"'})
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    os.symlink(tmp_path / "elsewhere", out / "sweep.parts")
    code, _, err = _cli(
        tmp_path, capsys, "sweep", str(case), "--param", "m=40kg:60kg:2", "--workers", "1"
    )
    assert code == 2
    _one_error(err, "sweep.parts", "leads outside the folder")
    assert not list((tmp_path / "elsewhere").iterdir())


def test_sweep_restart_discards_another_sweep(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r"^output_step = .*$": 'output_step = "10 ms"'})
    args = ("sweep", str(case), "--workers", "1", "--quiet")
    code, _, err = _cli(tmp_path, capsys, *args, "--param", "m=40kg:60kg:2")
    assert code in (0, 1), err
    code, _, err = _cli(tmp_path, capsys, *args, "--param", "m=40kg:70kg:3")
    assert code == 2 and "--restart" in err
    code, _, err = _cli(tmp_path, capsys, *args, "--param", "m=40kg:70kg:3", "--restart")
    assert code in (0, 1), err
    manifest = json.loads((tmp_path / "work" / "out" / "sweep.json").read_text())
    assert manifest["variants"] == 3


def test_a_dotted_key_of_many_parts_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, {r"^m = .*$": "m." + ".".join(["a"] * 40_000) + " = 1"})
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "dotted key of more than 64 parts")


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (("--starts", "1000000000000"), ("--starts", "from 1 to 10,000")),
        (("--starts", "1000"), ("--starts", "no more starts than --max-evals")),
        (("--max-evals", "0"), ("--max-evals",)),
    ],
)
def test_optimize_search_sizes_are_bounded(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: tuple[str, ...],
    words: tuple[str, ...],
) -> None:
    case = _servo(tmp_path)
    code, _, err = _cli(tmp_path, capsys, "optimize", str(case), "--design", "m=40kg:60kg", *extra)
    assert code == 2
    _one_error(err, *words)


def test_a_csv_with_an_endless_line_is_refused_before_parsing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path, CSV_DUTY_CYCLE)
    with (case.parent / "x.csv").open("wb") as fh:
        fh.write(b"t,x\n0,0\n1,")
        fh.write(b"1" * (3 * 1024 * 1024))
        fh.write(b"\n")
    code, _, err = _cli(tmp_path, capsys, "check", str(case), out=None)
    assert code == 2
    _one_error(err, "duty_cycle.x_p.csv", "longer than 1 MiB")


def test_a_variant_folder_linked_outside_is_refused_before_the_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    case = _servo(tmp_path)
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    (tmp_path / "elsewhere").mkdir()
    os.symlink(tmp_path / "elsewhere", out / "table2")
    (out / ".summary.json.x.tmp").mkdir()  # a folder with a temporary file's name
    code, stdout, err = _cli(tmp_path, capsys, "compare", str(case), "--no-figures")
    assert code == 2
    _one_error(err, "table2", "leads outside the folder")
    assert stdout == "" and not list((tmp_path / "elsewhere").iterdir())
