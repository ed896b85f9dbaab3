"""Pareto fronts: the non-dominated filter against hand-worked examples, the front of a
table, the figure."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from backsim.studies.outputs import json_text
from backsim.studies.pareto import non_dominated, pareto_figure, pareto_front

# Five designs, both objectives minimized (piston area [cm^2], energy in [J]):
#   a (3, 5000)  on the front: smallest area
#   b (4, 4000)  on the front
#   c (5, 4500)  dominated by b (larger area, more energy)
#   d (6, 3500)  on the front
#   e (6, 3600)  dominated by d (same area, more energy)
HAND = np.array([[3, 5000], [4, 4000], [5, 4500], [6, 3500], [6, 3600]], dtype=float)


def test_non_dominated_minimizes_both_by_default() -> None:
    assert non_dominated(HAND).tolist() == [True, True, False, True, False]


def test_maximize_flag_turns_an_objective_around() -> None:
    # Area maximized, energy minimized: d (6, 3500) beats every other design.
    assert non_dominated(HAND, maximize=[True, False]).tolist() == [
        False,
        False,
        False,
        True,
        False,
    ]
    # Both maximized: a has the most energy, d and e the largest area; e beats d.
    assert non_dominated(HAND, maximize=[True, True]).tolist() == [
        True,
        False,
        True,
        False,
        True,
    ]


def test_equal_points_are_both_kept_and_nan_rows_never() -> None:
    p = np.array([[1.0, 2.0], [1.0, 2.0], [0.5, math.nan], [2.0, 3.0]])
    assert non_dominated(p).tolist() == [True, True, False, False]


def test_three_objectives() -> None:
    p = np.array([[1, 1, 1], [0, 2, 2], [1, 1, 2], [2, 0, 5]], dtype=float)
    assert non_dominated(p).tolist() == [True, True, False, True]


def test_shape_errors_are_explained() -> None:
    with pytest.raises(ValueError, match="2-d"):
        non_dominated([1.0, 2.0])
    with pytest.raises(ValueError, match="maximize flags"):
        non_dominated(HAND, maximize=[True])


def test_front_of_a_table_skips_infeasible_rows(tmp_path: Path) -> None:
    table = {
        "A_p": [3e-4, 4e-4, 5e-4, 6e-4, 6e-4, 2e-4],
        "energy_in_J": [5000.0, 4000.0, 4500.0, 3500.0, 3600.0, 1000.0],
        "feasible": [True, True, True, True, True, False],
    }
    front = pareto_front(table, "A_p", "energy_in_J", units={"A_p": "m^2", "energy_in_J": "J"})
    assert front.front == (0, 1, 3)  # the infeasible row 5 would dominate all
    assert front.considered == (0, 1, 2, 3, 4)
    assert front.front_points() == [(3e-4, 5000.0), (4e-4, 4000.0), (6e-4, 3500.0)]
    every = pareto_front(table, "A_p", "energy_in_J", feasible=None)
    assert every.front == (5,)

    data = json.loads(json_text(front.to_dict()))  # as the optimize study writes it
    assert data["x"] == {"name": "A_p", "unit": "m^2", "goal": "minimize"}
    assert [p["row"] for p in data["front"]] == [0, 1, 3]
    assert len(data["points"]) == 5

    fig = pareto_figure(front, x_scale=1e4, x_unit="cm^2", title="hand example")
    fig.savefig(tmp_path / "pareto.png", dpi=60)
    assert (tmp_path / "pareto.png").stat().st_size > 1000


def test_unknown_column_names_the_columns() -> None:
    with pytest.raises(KeyError, match="the columns: A_p, E"):
        pareto_front({"A_p": [1.0], "E": [2.0]}, "A_p", "energy")
