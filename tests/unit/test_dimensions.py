"""The units check (backsim.compiler.dimensions) on small models with hand-derived
dimensions: the mistakes of issue 12, powers and roots, derivatives, numbers, functions
of a pure number, and the way to switch it off."""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import numpy as np
import pytest

import backsim as bs
from backsim.compiler import (
    BuildError,
    DimensionError,
    UnitDeclarationError,
    check_dimensions,
    compile_model,
    flatten,
)
from backsim.compiler.physical_dimension import Dimension
from backsim.errors import BacksimError
from backsim.library.signals import Constant

Quantities = dict[str, Any]


class Equations(bs.Component):
    """One component with the variables and parameters given (name -> unit) and the
    equations ``equations(q)`` writes with them (``q["time"]`` is time)."""

    def __init__(
        self,
        variables: dict[str, str],
        equations: Callable[[Quantities], list[Any]],
        parameters: dict[str, str] | None = None,
        name: str = "c",
    ):
        super().__init__(name)
        q: Quantities = {"time": bs.time}
        for n, unit in variables.items():
            q[n] = self.variable(n, unit=unit)
        for n, unit in (parameters or {}).items():
            q[n] = self.parameter(n, 2.0, unit=unit)
        self.equations(*equations(q))


def model_of(variables, equations, parameters=None, name="c"):  # type: ignore[no-untyped-def]
    """A system holding the component ``name`` (so that names read ``c.x``)."""
    system = bs.Component("system")
    system.add(Equations(variables, equations, parameters, name))
    return bs.Model(system)


def check(variables, equations, parameters=None, name="c"):  # type: ignore[no-untyped-def]
    """Flatten the component and run the units check on it (None if it passes)."""
    return check_dimensions(flatten(model_of(variables, equations, parameters, name))) and None


def mismatch(variables, equations, parameters=None, name="c") -> str:  # type: ignore[no-untyped-def]
    with pytest.raises(DimensionError) as err:
        check(variables, equations, parameters, name)
    return str(err.value)


# -- dimensions ------------------------------------------------------------------------
def test_dimensions_of_units_by_hand():
    kg, m, s = Dimension.of("kg"), Dimension.of("m"), Dimension.of("s")
    assert Dimension.of("N") == kg * m / s ** Fraction(2)
    assert Dimension.of("N.m") == Dimension.of("J") == Dimension.of("kg.m^2/s^2")
    # Ohm = V/A = W/A^2 = kg*m^2/(s^3*A^2)
    assert str(Dimension.of("Ohm")) == "kg*m^2/(s^3*A^2) (Ohm)"
    assert str(Dimension.of("N")) == "kg*m/s^2 (N)"
    assert str(Dimension.of("N.m")) == "kg*m^2/s^2 (J or N.m)"
    # rad is no dimension: rad/s, 1/s and Hz are one dimension.
    assert Dimension.of("rad/s") == Dimension.of("1/s") == Dimension.of("Hz")
    # k_e [V.s/rad] and k_t [N.m/A] of a motor are one constant in SI units.
    assert Dimension.of("V.s/rad") == Dimension.of("N.m/A")
    # Pa = kg/(m*s^2): its square root has exact half powers.
    assert (Dimension.of("Pa") ** Fraction(1, 2)).si == "kg^(1/2)/(m^(1/2)*s)"
    assert Dimension.of("1") == Dimension.of("%") == Dimension.of("rad") == Dimension()
    assert str(Dimension()) == "1 (no dimension)"


# -- the three mistakes of issue 12 ----------------------------------------------------
SPRING = {"f": "N", "x": "m", "v": "m/s"}


def test_a_spring_force_with_v_for_x_is_rejected_naming_equation_and_dimensions():
    def force(q):  # type: ignore[no-untyped-def]
        return [(q["f"] == q["c"] * q["v"]).named("spring force")]

    text = mismatch(SPRING, force, {"c": "N/m"}, name="spring")
    assert "Units do not match in 1 equation(s)" in text
    assert "[spring: spring force]" in text
    # N/m * m/s = N/s = kg*m/s^3, where the force is kg*m/s^2.
    assert "spring.f is kg*m/s^2 (N), while spring.c*spring.v is N/m * m/s = kg*m/s^3" in text
    assert "declared: spring.c [N/m], spring.f [N], spring.v [m/s]" in text
    assert "check_units=False" in text
    # With x, as meant, it passes.
    assert check(SPRING, lambda q: [q["f"] == q["c"] * q["x"]], {"c": "N/m"}) is None


def test_the_error_is_a_build_error_with_the_equations_and_variables():
    with pytest.raises(DimensionError) as err:
        check(SPRING, lambda q: [(q["f"] == q["c"] * q["v"]).named("eq")], {"c": "N/m"})
    assert isinstance(err.value, BuildError) and isinstance(err.value, BacksimError)
    assert err.value.equations == ("c: eq",)
    assert err.value.variables == ("c.c", "c.f", "c.v")


def test_a_clash_inside_a_sum_names_the_term_at_fault():
    # m*der(v) = F - c*v with c a stiffness [N/m] where a damping [N*s/m] was meant.
    def motion(q):  # type: ignore[no-untyped-def]
        return [q["m"] * bs.der(q["v"]) == q["F"] - q["c"] * q["v"]]

    text = mismatch({"v": "m/s", "F": "N"}, motion, {"m": "kg", "c": "N/m"})
    line = text.splitlines()[2].strip()
    assert line.startswith("in c.F-(c.c*c.v): ")
    assert "c.F is kg*m/s^2 (N), while c.c*c.v is N/m * m/s = kg*m/s^3" in line
    assert check({"v": "m/s", "F": "N"}, motion, {"m": "kg", "c": "N*s/m"}) is None


def test_an_unknown_unit_is_rejected_with_its_name_component_and_what_to_do():
    def ode(q):  # type: ignore[no-untyped-def]
        return [bs.der(q["x"]) == -q["x"] / q["tau"]]

    with pytest.raises(UnitDeclarationError) as err:
        check({"x": "banana"}, ode, {"tau": "s"}, name="spring")
    text = str(err.value)
    assert "variable spring.x of component spring: unit='banana': 'banana' is not a unit" in text
    assert 'unit=""' in text and "check_units=False" in text
    assert err.value.variables == ("spring.x",)
    assert isinstance(err.value, BuildError)


@pytest.mark.parametrize(
    "unit,closest", [("Ohmm", "Ohm"), ("kgm^2", "kg.m^2"), ("Volt", "volt"), ("Nwt", None)]
)
def test_a_misspelled_unit_gets_the_closest_spelling(unit: str, closest: str | None):
    with pytest.raises(UnitDeclarationError) as err:
        check({"x": "m"}, lambda q: [q["x"] == q["p"]], {"p": unit})
    text = str(err.value)
    assert f"parameter c.p of component c: unit={unit!r}" in text
    if closest is None:
        assert "did you mean" not in text
    else:
        assert f"did you mean {closest}" in text.split("\n")[1]  # the closest first


def test_every_unreadable_unit_is_listed_at_once():
    with pytest.raises(UnitDeclarationError) as err:
        check({"x": "banana", "y": "m"}, lambda q: [q["x"] == q["y"] * q["p"]], {"p": "m^^2"})
    assert "declares 2 unit(s)" in str(err.value)
    assert err.value.variables == ("c.x", "c.p")


def test_check_units_false_builds_and_runs_a_legacy_model():
    class Decay(bs.Component):
        def __init__(self):
            super().__init__("decay")
            self.x = self.variable("x", start=1.0, fixed=True, unit="banana")
            tau = self.parameter("tau", 0.5, unit="s")
            self.f = self.variable("f", unit="N")
            self.equations(bs.der(self.x) == -self.x / tau, self.f == self.x * tau)

    model = bs.Model(Decay())
    with pytest.raises(UnitDeclarationError):
        compile_model(model)
    with pytest.raises(UnitDeclarationError):
        bs.build(model, 1.0)
    assert compile_model(model, check_units=False).report()["equations"] == 2
    res = bs.build(model, 1.0, check_units=False, rtol=1e-10, atol=1e-12).run()
    np.testing.assert_allclose(res["x"], np.exp(-res.time / 0.5), rtol=1e-7)


def test_the_check_runs_in_every_build_before_the_aliases():
    model = model_of(SPRING, lambda q: [q["f"] == q["c"] * q["v"]], {"c": "N/m"})
    with pytest.raises(DimensionError):
        compile_model(model)
    with pytest.raises(DimensionError):
        bs.build(model, 1.0)


# -- powers, roots, derivatives --------------------------------------------------------
def test_square_roots_halve_and_constant_powers_scale_the_dimension():
    area = {"A": "m^2", "y": "m", "V": "m^3", "Q": "m^3/s", "dp": "Pa"}
    assert check(area, lambda q: [q["y"] == bs.sqrt(q["A"])]) is None
    assert check(area, lambda q: [q["V"] == q["y"] ** 3, q["V"] == q["A"] ** 1.5]) is None
    assert check(area, lambda q: [q["y"] == q["V"] ** (1 / 3)]) is None
    # The orifice of paper eq. 2: m^3/(s*Pa^0.5) * Pa^(1/2) = m^3/s, also regularized.
    orifice = [lambda q: q["Q"] == q["cv"] * bs.sqrt(q["dp"]),
               lambda q: q["Q"] == q["cv"] * bs.reg_root(q["dp"], q["dps"])]  # fmt: skip
    for eq in orifice:
        assert check(area, lambda q, eq=eq: [eq(q)], {"cv": "m^3/(s*Pa^0.5)", "dps": "Pa"}) is None
    assert "c.V is m^3, while sqrt(c.A) is m" in mismatch(
        area, lambda q: [q["V"] == bs.sqrt(q["A"])]
    )
    assert "c.V is m^3, while pow(c.y,2.5) is m^(5/2)" in mismatch(
        area, lambda q: [q["V"] == q["y"] ** 2.5]
    )


def test_a_symbolic_exponent_is_no_false_error_but_must_itself_be_a_pure_number():
    assert check({"y": "kg", "x": "m"}, lambda q: [q["y"] == q["x"] ** q["n"]], {"n": "1"}) is None
    text = mismatch({"y": "1", "x": "m"}, lambda q: [q["y"] == 2 ** q["x"]])
    assert "the exponent c.x must have no dimension, but is m" in text


def test_derivatives_have_the_dimension_per_second_to_their_order():
    motion = {"x": "m", "v": "m/s", "a": "m/s^2", "E": "J", "P": "W"}
    assert check(motion, lambda q: [q["a"] == bs.der(q["x"], 2), q["v"] == bs.der(q["x"])]) is None
    assert check(motion, lambda q: [bs.der(q["E"]) == q["P"]]) is None
    text = mismatch(motion, lambda q: [q["v"] == bs.der(q["x"], 2)])
    assert "c.v is m/s, while der(c.x,2) is m/s^2" in text
    # A known signal has the dimension of what it drives: der(x) of a prescribed x is m/s.
    model = model_of(motion, lambda q: [q["a"] == bs.der(q["x"])]).prescribe("c.x", Constant(1.0))
    with pytest.raises(DimensionError, match=r"c\.a is m/s\^2, while der\(c\.x\) is m/s"):
        check_dimensions(flatten(model))


# -- numbers ---------------------------------------------------------------------------
def test_numbers_adopt_any_dimension_in_sums_and_comparisons():
    q3 = {"x": "m", "v": "m/s", "w": "m/s", "F": "N"}
    assert check(q3, lambda q: [q["x"] == 0, q["v"] - 1e-3 == q["w"]]) is None
    assert (
        check(q3, lambda q: [q["F"] == bs.if_else(q["x"] > 0.1, q["k"] * q["x"], 0)], {"k": "N/m"})
        is None
    )
    assert check(q3, lambda q: [q["F"] == bs.max(q["k"] * q["x"], 100.0)], {"k": "N/m"}) is None


def test_numbers_have_no_dimension_as_factors():
    assert (
        check({"F": "N", "x": "m"}, lambda q: [q["F"] == 3 * q["k"] * q["x"]], {"k": "N/m"}) is None
    )
    text = mismatch({"F": "N", "x": "m"}, lambda q: [q["F"] == 2 * q["x"]])
    assert "c.F is kg*m/s^2 (N), while 2.*c.x is m" in text


def test_comparisons_and_extrema_need_one_dimension():
    both = {"x": "m", "F": "N"}
    text = mismatch(
        both, lambda q: [q["F"] == bs.if_else(q["x"] > q["F0"], q["F"], 0)], {"F0": "N"}
    )
    assert "in c.F0<c.x: c.F0 is kg*m/s^2 (N), while c.x is m" in text
    assert "c.F is kg*m/s^2 (N), while c.x is m" in mismatch(
        both, lambda q: [q["F"] == bs.min(q["F"], q["x"])]
    )


# -- functions of a pure number --------------------------------------------------------
def test_functions_of_a_pure_number_refuse_an_argument_with_dimension():
    q3 = {"y": "1", "x": "m", "p": "Pa", "v": "m/s"}
    assert "exp() needs an argument without dimension, but c.x is m" in mismatch(
        q3, lambda q: [q["y"] == bs.exp(q["x"])]
    )
    assert "log() needs an argument without dimension, but c.p is kg/(m*s^2) (Pa)" in mismatch(
        q3, lambda q: [q["y"] == bs.log(q["p"])]
    )
    assert "tanh() needs" in mismatch(q3, lambda q: [q["y"] == bs.tanh(q["v"])])
    text = mismatch(q3, lambda q: [q["y"] == bs.sin(q["w"] * q["time"])], {"w": "1/m"})
    assert "sin() needs an argument without dimension, but c.w*time is 1/m * s = s/m" in text
    assert check(q3, lambda q: [q["y"] == bs.exp(q["x"] / q["x0"])], {"x0": "m"}) is None
    assert check(q3, lambda q: [q["y"] == bs.sin(q["w"] * q["time"])], {"w": "rad/s"}) is None
    # The smooth sign (paper eq. 23): gamma [s/m] * v [m/s] is a pure number.
    assert (
        check(q3, lambda q: [q["y"] == bs.smooth_sign(q["v"], q["gamma"])], {"gamma": "s/m"})
        is None
    )


def test_a_function_result_is_a_pure_number():
    assert "c.x is m, while sin(c.phi) is 1 (no dimension)" in mismatch(
        {"x": "m", "phi": "rad"}, lambda q: [q["x"] == bs.sin(q["phi"])]
    )
    assert (
        check({"x": "m", "phi": "rad"}, lambda q: [q["x"] == q["r"] * bs.sin(q["phi"])], {"r": "m"})
        is None
    )


def test_numeric_coefficients_and_bare_time_may_stand_for_a_pure_number_in_a_function():
    # Paper eq. 21: E' = E_max*(1 - exp(-0.4 - 2e-7*p)), 2e-7 in 1/Pa.
    eq21 = lambda q: [q["E"] == q["E_max"] * (1 - bs.exp(-0.4 - 2e-7 * q["p"]))]  # noqa: E731
    assert check({"E": "Pa", "p": "Pa"}, eq21, {"E_max": "Pa"}) is None
    assert check({"y": "1"}, lambda q: [q["y"] == bs.sin(2 * math.pi * 50 * q["time"])]) is None
    assert check({"y": "1"}, lambda q: [q["y"] == bs.cos(q["time"])]) is None


def test_a_model_without_units_still_builds():
    class Old(bs.Component):
        def __init__(self):
            super().__init__("old")
            self.x = self.variable("x", fixed=True)
            self.y = self.variable("y")
            t = bs.time
            self.equations(bs.der(self.x) == -3 * t - t**2, self.y == bs.sin(t) * self.x + t)

    res = bs.build(bs.Model(Old()), 1.0, rtol=1e-10, atol=1e-12).run()
    t = res.time
    np.testing.assert_allclose(res["x"], -1.5 * t**2 - t**3 / 3, atol=1e-8)
    # Time against a declared unit is seconds.
    assert "c.x is m, while time is s" in mismatch({"x": "m"}, lambda q: [q["x"] == q["time"]])


def test_rotation_rad_is_no_dimension():
    rot = {"tau": "N.m", "i": "A", "phi": "rad", "w": "rad/s", "f": "Hz", "E": "J"}
    assert check(rot, lambda q: [q["tau"] == q["k"] * q["i"]], {"k": "N.m/A"}) is None
    assert (
        check(rot, lambda q: [q["w"] == bs.der(q["phi"]), q["f"] == q["w"] / (2 * math.pi)]) is None
    )
    # A torque times an angle is an energy.
    assert check(rot, lambda q: [bs.der(q["E"]) == q["tau"] * q["w"]]) is None


# -- several equations, big expressions ------------------------------------------------
def test_every_mismatched_equation_is_listed():
    def two(q):  # type: ignore[no-untyped-def]
        return [q["f"] == q["c"] * q["v"], q["x"] == q["v"], q["f"] == q["c"] * q["x"]]

    with pytest.raises(DimensionError) as err:
        check(SPRING, two, {"c": "N/m"})
    assert str(err.value).startswith("Units do not match in 2 equation(s):")
    assert len(err.value.equations) == 2


def test_a_deep_and_shared_expression_is_walked_once_per_node():
    # e_k+1 = e_k*r + e_k doubles the paths to x at each step: 2^200 without memo.
    def doubling(q):  # type: ignore[no-untyped-def]
        e = q["x"]
        for _ in range(200):
            e = e * q["r"] + e
        return [q["y"] == e]

    def long_sum(q):  # type: ignore[no-untyped-def]
        e = q["x"]
        for k in range(5000):
            e = e + (k + 1) * q["x"]
        return [q["y"] == e]

    assert check({"x": "m", "y": "m"}, doubling, {"r": "1"}) is None
    assert "c.y is s" in mismatch({"x": "m", "y": "s"}, doubling, {"r": "1"})
    assert check({"x": "m", "y": "m"}, long_sum) is None
    assert "c.y is s" in mismatch({"x": "m", "y": "s"}, long_sum)


@pytest.mark.parametrize(
    "unit,factor", [("mm", "0.001"), ("bar", "100000"), ("%", "0.01"), ("rpm", "0.10472")]
)
def test_a_unit_that_is_not_coherent_si_is_refused(unit: str, factor: str) -> None:
    """A model's values are SI: "mm" would label 0.01 m as "0.01 mm"."""

    def ode(q):  # type: ignore[no-untyped-def]
        return [bs.der(q["x"]) == 0.0]

    with pytest.raises(UnitDeclarationError) as err:
        check({"x": unit}, ode)
    text = str(err.value)
    assert f"unit={unit!r}" in text and "not a coherent SI unit" in text
    assert f"the factor {factor} from SI" in text and "did you mean" not in text
    with pytest.raises(UnitDeclarationError, match="an offset from SI"):
        check({"x": "degC"}, ode)
    for coherent in ("m", "Hz", "rad/s", "N.m", "Wb", "kg.m^2", "Ohm", "1"):
        assert check({"x": coherent}, ode) is None


def test_an_angle_unit_where_none_is_meant_is_refused() -> None:
    """pint takes 1 turn for 2*pi: "10 mm/rev" for a screw's lead in m (per revolution)
    would be 1.59 mm. rpm and deg convert to rad/s and rad, as they should."""
    from backsim.units import AngleUnitError, to_unit

    for text in ("10 mm/rev", "10 mm/turn", "10 mm/rad"):
        with pytest.raises(AngleUnitError, match="is written '10 mm'"):
            to_unit(text, "m")
    assert to_unit("10 mm", "m") == pytest.approx(0.01)
    assert to_unit("3000 rpm", "rad/s") == pytest.approx(3000 * 2 * math.pi / 60)
    assert to_unit("3000 rev/min", "rad/s") == pytest.approx(3000 * 2 * math.pi / 60)
    assert to_unit("90 deg", "rad") == pytest.approx(math.pi / 2)
    assert to_unit("20 degC", "K") == pytest.approx(293.15)
