"""The figures of a case chosen from its model: a case of a DC-motor drive without a
``[figures]`` table shows its freed input, its limited variable with its bounds and its
energy meters (the data and labels of the matplotlib axes, not pixels); the servo case,
which names a valve and pressures, keeps its valve figure."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.axes import Axes

from backsim.studies import figures as fg
from backsim.studies.case import Case, load_case
from backsim.studies.evaluate import CompareOutcome, evaluate
from conftest import SERVO_CASE
from spindle_case import CURRENT_LIMIT, write_spindle_case


@pytest.fixture(scope="module")
def spindle(tmp_path_factory: pytest.TempPathFactory) -> CompareOutcome:
    case = load_case(write_spindle_case(tmp_path_factory.mktemp("spindle")))
    return evaluate(case, ["r050"], jit=False)


def curves(ax: Axes) -> dict[str, np.ndarray]:
    """The labelled curves of ``ax``: label -> y data."""
    return {
        str(line.get_label()): np.asarray(line.get_ydata(), dtype=float)
        for line in ax.get_lines()
        if not str(line.get_label()).startswith("_")
    }


def dashed_levels(ax: Axes) -> list[float]:
    """The levels of the horizontal dashed lines of ``ax`` (the bounds drawn)."""
    return sorted(
        float(line.get_ydata()[0]) for line in ax.get_lines() if line.get_linestyle() == "--"
    )


def test_a_motor_drive_without_figures_shows_input_limits_and_energies(
    spindle: CompareOutcome,
) -> None:
    case, run = spindle.case, spindle.runs[0]
    figures = dict(fg.variant_figures(run, case))
    assert set(figures) == {"duty_cycle.png", "drive.png"}  # no valve for a motor
    drive = figures["drive.png"]
    title = drive.get_suptitle()
    assert "valve" not in title.lower() and "pressure" not in title.lower()
    axes = drive.axes
    assert len(axes) == 3  # the freed input, the limited current, the energies
    # The freed input: the voltage the inverse model computes.
    assert axes[0].get_ylabel() == "u [V]" and "freed input: u" in axes[0].get_title(loc="left")
    np.testing.assert_array_equal(curves(axes[0])["u"], run.result["u"])
    # The limited variable with the case's bounds, +-60 A.
    assert axes[1].get_ylabel() == "i [A]" and "current limit" in axes[1].get_title(loc="left")
    np.testing.assert_array_equal(curves(axes[1])["i"], run.result["i"])
    assert dashed_levels(axes[1]) == [-CURRENT_LIMIT, CURRENT_LIMIT]
    # The energy meters of the report: drawn, delivered, each loss, sent back.
    energies = curves(axes[2])
    assert list(energies) == ["E_drawn", "E_mech", "E_copper", "E_friction", "E_regen"]
    for name, y in energies.items():
        np.testing.assert_array_equal(y, run.result[name])
    assert axes[2].get_ylabel() == "cumulated energy [J]"
    # The duty cycle: the prescribed position and load.
    assert [ax.get_ylabel() for ax in figures["duty_cycle.png"].axes] == ["x [m]", "F [N]"]


def test_the_comparison_figure_books_the_energy_sent_back(spindle: CompareOutcome) -> None:
    fig = fg.comparison_figure(spindle)
    where = fig.axes[2]
    labels = [c.get_label() for c in where.containers]
    assert labels == ["mechanical", "copper", "friction", "regenerated"]
    back = where.containers[-1][0].get_height()
    assert back == pytest.approx(spindle.runs[0].total.regenerated)


def test_the_servo_keeps_its_valve_figure() -> None:
    """The servo case names a valve and pressures: the same panels and file as before."""
    case: Case = load_case(SERVO_CASE)
    spec = case.figures
    assert spec.hydraulic and spec.inputs == () and spec.limited == ()
    run = evaluate(case, ["table2"], jit=False).runs[0]
    figures = dict(fg.variant_figures(run, case))
    assert set(figures) == {"duty_cycle.png", "valve.png"}
    valve = figures["valve.png"]
    assert valve.get_suptitle() == "Valve, pressures, energies (Table 2 (improved))"
    ylabels = [ax.get_ylabel() for ax in valve.axes]
    assert ylabels == ["x_V [%]", "p_A, p_B [bar]", "cumulated energy [J]"]
    # The valve opening in %, within its +-100 % bounds.
    np.testing.assert_allclose(curves(valve.axes[0])["x_V"], 100 * run.result["x_V"])
    assert dashed_levels(valve.axes[0]) == [-100.0, 100.0]
