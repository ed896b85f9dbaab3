"""Closed-loop forward runs (``backsim.studies.track``) against hand-derived closed loops.

The plant is an integrator, ``y' = b u`` (``b`` in m/s per unit command), with the energy
``E' = c u^2``. The duty cycle prescribes ``y``: at rest, a ramp of slope ``v`` from
``t1`` to ``t2``, then held. The backward run computes ``u = r'/b``; every closed loop
below has a closed form:

- P control ``u = k (r - y)``: ``e = y - r`` obeys ``e' = -v - b k e`` on the ramp, so
  ``e = -(v/(b k)) (1 - exp(-b k (t - t1)))``, then decays as ``exp(-b k (t - t2))``;
- with the exact feedforward ``u_ff = v/b``: ``e = 0``, and ``E`` that of the backward
  run, ``c (v/b)^2 (t2 - t1)``;
- a plant with ``b' = (1 + d) b`` and the same feedforward: ``e' = d v - b' k e``;
- the command limited to ``u_max < v/b``: unsaturated until ``k |e| = u_max`` at
  ``tau = -ln(1 - b u_max/v)/(b k)``, then ``|e|`` grows at ``v - b u_max`` to the end
  of the ramp and falls at ``b u_max`` after it, until ``k |e| = u_max`` again;
- a first-order filter ``T`` on the measurement: on a long ramp ``e -> -(v/(b k) - v T)``;
- a design: pole placement at ``-lambda`` gives ``K = lambda/b``; LQR with a weight
  error ``e_w`` and the actuator's half range ``u_r`` gives ``K = u_r/e_w``
  (the scalar Riccati equation with ``A = 0``).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from backsim.studies.case import CaseError, load_case
from backsim.studies.track import TrackOutcome, saturated_time, track

B, C, V = 0.5, 2.0, 0.3  # m/s per unit command, W per unit command squared, m/s
T1, T2, T_END = 0.2, 1.2, 2.0  # s

PLANT = '''
import backsim as bs
from backsim.model.variables import POSITIVE


class Integrator(bs.Component):
    """y' = b*u, E' = c*u^2."""

    def __init__(self):
        super().__init__("plant")
        b = self.parameter("b", 0.5, unit="m/s", description="rate", domain=POSITIVE)
        c = self.parameter("c", 2.0, unit="W", description="power per unit command squared")
        self.u = self.input("u", unit="1")
        self.y = self.variable("y", unit="m", fixed=True)
        self.E = self.variable("E", unit="J", fixed=True)
        self.equations(bs.der(self.y) == b * self.u, bs.der(self.E) == c * self.u**2)
'''


def write_case(folder: Path, control: str) -> Path:
    """The integrator's case with the ``[control]`` table ``control`` (TOML)."""
    (folder / "plant.py").write_text(PLANT)
    path = folder / "case.toml"
    path.write_text(
        textwrap.dedent(
            f"""
            [model]
            file = "plant.py"
            name = "Integrator"
            free = ["u"]

            [parameters]
            b = "{B} m/s"
            c = "{C} W"

            [duty_cycle.y]
            points = [[0, 0], [{T1}, 0], [{T2}, {V * (T2 - T1)}], [{T_END}, {V * (T2 - T1)}]]

            [phases]
            ramp = {{ start = 0, end = {T2} }}
            hold = {{ start = {T2}, end = {T_END} }}

            [report]
            energy_in = "E"

            [simulation]
            t_end = {T_END}
            output_step = "1 ms"
            rtol = 1e-10
            atol = 1e-10
            init = "start"
            """
        )
        + textwrap.dedent(control)
    )
    return path


def run(tmp_path: Path, control: str, **kw: object) -> TrackOutcome:
    return track(load_case(write_case(tmp_path, control)), jit=False, **kw)  # type: ignore[arg-type]


def p_error(t: np.ndarray, k: float, b: float = B) -> np.ndarray:
    """``y - r`` of P control ``k`` on the ramp and after it (module docstring)."""
    a = b * k
    e2 = -(V / a) * (1.0 - math.exp(-a * (T2 - T1)))
    on_ramp = -(V / a) * (1.0 - np.exp(-a * np.clip(t - T1, 0.0, None)))
    return np.where(t <= T2, on_ramp, e2 * np.exp(-a * (t - T2)))


def error(outcome: TrackOutcome, name: str = "closed_loop") -> tuple[np.ndarray, np.ndarray]:
    res = outcome.loop(name).run.result
    return res.time, res["y"] - res[outcome.signals[name].setpoint]


def test_p_control_follows_the_hand_derived_error(tmp_path: Path) -> None:
    k = 4.0
    outcome = run(
        tmp_path, f'[control]\nfeedforward = false\ncontroller = {{ kind = "pid", k_p = {k} }}\n'
    )
    t, e = error(outcome)
    assert np.max(np.abs(e - p_error(t, k))) < 1e-7
    ramp = outcome.loop("closed_loop").tracking["ramp"]
    assert ramp.max_error == pytest.approx(abs(p_error(np.array([T2]), k)[0]), rel=1e-6)
    assert ramp.t_max == pytest.approx(T2)
    # RMS over the ramp phase [0, t2]: the closed form integrated numerically, finely.
    s = np.linspace(0.0, T2, 200_001)
    rms = math.sqrt(np.trapezoid(p_error(s, k) ** 2, s) / T2)
    assert ramp.rms_error == pytest.approx(rms, rel=1e-5)
    assert [r.name for r in outcome.runs] == ["backward", "closed_loop"]  # no feedforward


def test_exact_feedforward_tracks_exactly_with_the_backward_energy(tmp_path: Path) -> None:
    outcome = run(
        tmp_path, '[control]\nfeedforward = true\ncontroller = { kind = "pid", k_p = 4 }\n'
    )
    t, e = error(outcome)
    assert np.max(np.abs(e)) < 1e-8
    energy = C * (V / B) ** 2 * (T2 - T1)
    closed = outcome.loop("closed_loop")
    assert closed.run.total.energy_in == pytest.approx(energy, rel=1e-6)
    assert outcome.runs[0].total.energy_in == pytest.approx(energy, rel=1e-6)
    assert abs(closed.against.added_pct) < 1e-4
    # Feedback only, beside it: the P loop's own error.
    t, e = error(outcome, "feedback_only")
    assert np.max(np.abs(e - p_error(t, 4.0))) < 1e-7
    assert outcome.loop("feedback_only").stability.verdict == "stable"


def test_robustness_runs_the_same_controller_on_a_changed_plant(tmp_path: Path) -> None:
    k, d = 4.0, 0.2
    outcome = run(
        tmp_path,
        f"""
        [control]
        controller = {{ kind = "pid", k_p = {k} }}
        [control.robustness]
        b = ["+20 %", "-50 %"]
        """,
    )
    plus, minus = outcome.robustness
    assert plus.value == pytest.approx(B * (1 + d)) and minus.value == pytest.approx(B / 2)
    for row, change in ((plus, d), (minus, -0.5)):
        a = B * (1 + change) * k
        worst = abs(change) * V / a * (1.0 - math.exp(-a * (T2 - T1)))
        assert row.run is not None
        assert row.run.tracking["total"].max_error == pytest.approx(worst, rel=1e-5)
    # The energy c*integral(u^2) of the changed plant, u = v/b - k e on the ramp and
    # u = -k e after it, with the hand-derived e (integrated finely).
    a = B * (1 + d) * k
    s = np.linspace(0.0, T2 - T1, 400_001)
    e = d * V / a * (1.0 - np.exp(-a * s))
    after = (k * e[-1]) ** 2 * (1.0 - math.exp(-2 * a * (T_END - T2))) / (2 * a)
    energy = C * (np.trapezoid((V / B - k * e) ** 2, s) + after)
    assert plus.run is not None
    assert plus.run.run.total.energy_in == pytest.approx(energy, rel=1e-6)
    nominal = C * (V / B) ** 2 * (T2 - T1)  # the nominal loop tracks exactly
    assert plus.energy_change_pct == pytest.approx(100 * (energy - nominal) / nominal, rel=1e-5)
    assert outcome.summary()["tracking"]["robustness"][0]["change"] == "b +20 %"  # type: ignore[index]


def test_saturation_time_of_a_p_loop_at_its_limit(tmp_path: Path) -> None:
    k, u_max = 20.0, 0.5
    outcome = run(
        tmp_path,
        f"""
        [control]
        feedforward = false
        controller = {{ kind = "pid", k_p = {k} }}
        saturation = {{ lower = {-u_max}, upper = {u_max} }}
        """,
    )
    a = B * k
    tau = -math.log(1.0 - B * u_max / V) / a
    e2 = u_max / k + (V - B * u_max) * (T2 - T1 - tau)
    expected = (T2 - T1 - tau) + (e2 - u_max / k) / (B * u_max)
    total = outcome.loop("closed_loop").tracking["total"]
    # The limit is an event: each saturated window starts and ends at an output point.
    assert total.saturated_s == pytest.approx(expected, abs=1e-6)
    assert total.max_error == pytest.approx(e2, rel=1e-4)
    res = outcome.loop("closed_loop").run.result
    assert np.max(res["u"]) == pytest.approx(u_max)


def test_saturated_time_counts_the_intervals_at_a_limit() -> None:
    t = np.array([0.0, 1.0, 2.0, 2.0, 3.0, 4.0])
    demand = np.array([0.0, 1.0, 2.0, 2.0, 1.0, -3.0])
    assert saturated_time(t, demand, -1.0, 1.0) == pytest.approx(2.0)  # [1, 2] and [2, 3]
    assert saturated_time(t, demand, None, None) == 0.0


def test_measurement_filter_adds_its_lag_to_the_ramp_error(tmp_path: Path) -> None:
    k, T = 20.0, 0.01
    outcome = run(
        tmp_path,
        f"""
        [control]
        feedforward = false
        controller = {{ kind = "pid", k_p = {k} }}
        measurement_filter = "{T * 1e3} ms"
        """,
    )
    t, e = error(outcome)
    late = np.argmin(np.abs(t - (T2 - 0.01)))
    assert e[late] == pytest.approx(-(V / (B * k) - V * T), abs=1e-6)


def test_pole_placement_and_lqr_gains_by_hand(tmp_path: Path) -> None:
    lam = 2.0
    placed = run(
        tmp_path,
        f"""
        [control]
        feedforward = false
        controller = {{ kind = "design", method = "pole placement", time = 0.5, poles = [{-lam}] }}
        """,
    )
    law = placed.law
    assert law.states == ("y",)  # type: ignore[union-attr]  # E feeds nothing: left out
    assert law.K[0, 0] == pytest.approx(lam / B)  # type: ignore[union-attr]
    t, e = error(placed)
    assert np.max(np.abs(e - p_error(t, lam / B))) < 1e-7
    u_r, e_w = 0.8, 0.1
    lqr = run(
        tmp_path,
        f"""
        [control]
        controller = {{ kind = "design", method = "lqr", time = 0.5, error = "{e_w * 100} cm" }}
        saturation = {{ lower = {-u_r}, upper = {u_r} }}
        """,
    )
    assert lqr.law.K[0, 0] == pytest.approx(u_r / e_w)  # type: ignore[union-attr]
    t, e = error(lqr)
    assert np.max(np.abs(e)) < 1e-8  # with feedforward: exact


def test_the_loop_starts_on_the_backward_run(tmp_path: Path) -> None:
    outcome = run(tmp_path, '[control]\ncontroller = { kind = "pid", k_p = 4 }\n')
    backward = outcome.runs[0].result
    for loop in outcome.loops:
        assert loop.run.result["y"][0] == backward["y"][0]
        assert loop.run.result["E"][0] == 0.0


PID = 'controller = { kind = "pid", k_p = 1 }'
PLACE = 'controller = { kind = "design", method = "pole placement", time = 0.5, poles = '
MISTAKES = [
    (f"controler = 1\n{PID}", "control.controler", "did you mean"),
    ("feedforward = true", "control.controller", "missing"),
    ('controller = { kind = "pi", k_p = 1 }', "control.controller.kind", "pid"),
    ('controller = { kind = "pid", k_p = "3 s" }', "control.controller.k_p", "1/m"),
    ('controller = { kind = "pid", k_p = 1, T_t = "1 ms" }', "control.controller.T_t", "k_i"),
    (
        'controller = { kind = "design", method = "lqr", time = 0.5 }',
        "control.controller.error",
        "missing",
    ),
    (
        'controller = { kind = "design", method = "lq", time = 0.5 }',
        "control.controller.method",
        "lqr",
    ),
    (PLACE + "[1] }", "control.controller.poles[0]", "left half"),
    (PLACE + '["-1+2j"] }', "control.controller.poles[0]", "conjugate"),
    (f"{PID}\nsaturation = {{ lower = 1, upper = -1 }}", "control.saturation.upper", "lower <"),
    (f"{PID}\nmeasurement_filter = 0", "control.measurement_filter", "positive"),
    (f'input = "y"\n{PID}', "control.input", "not freed"),
    (f'output = "E"\n{PID}', "control.output", "prescribes"),
    (f'{PID}\n[control.robustness]\nbb = "+20 %"', "control.robustness.bb", "did you mean b"),
    (f'{PID}\n[control.robustness]\nb = "-100 %"', "control.robustness.b", "variant"),
    (f'{PID}\n[control.robustness]\nb = "2 m"', "control.robustness.b", "relative change"),
]


@pytest.mark.parametrize(("control", "key", "words"), MISTAKES)
def test_control_table_mistakes_name_the_key(
    tmp_path: Path, control: str, key: str, words: str
) -> None:
    with pytest.raises(CaseError) as info:
        load_case(write_case(tmp_path, f"[control]\n{control}\n"))
    assert info.value.key == key
    assert words in str(info.value)


def test_pole_count_and_missing_table_are_refused(tmp_path: Path) -> None:
    with pytest.raises(CaseError, match=r"2 pole\(s\) for the 1 state\(s\) .* \(y \[m\]\)") as info:
        run(
            tmp_path,
            '[control]\nfeedforward = false\ncontroller = { kind = "design", method = '
            '"pole placement", time = 0.5, poles = [-1, -2] }\n',
        )
    assert info.value.key == "control.controller.poles"
    with pytest.raises(CaseError, match=r"no \[control\] table") as info:
        run(tmp_path, "")
    assert info.value.key == "control"
