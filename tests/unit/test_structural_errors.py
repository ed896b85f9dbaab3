"""Structurally singular and over-determined models fail with names and a fix."""

from __future__ import annotations

import pytest

import backsim as bs
from backsim.compiler.errors import StructuralError
from backsim.library.signals import Constant, Filter, Step


class Under(bs.Component):
    """x appears in two equations, y and z in one: y and z are under-determined."""

    def __init__(self):
        super().__init__("sys")
        x, y, z = self.variable("x"), self.variable("y"), self.variable("z")
        self.equations(
            (bs.der(x) == -x).named("decay"),
            (x == 2 * x + 1).named("pin x"),
            (y + z == x).named("split"),
        )


def test_structurally_singular_model_names_both_parts():
    with pytest.raises(StructuralError) as err:
        bs.build(bs.Model(Under()), 1.0)
    text = str(err.value)
    assert "structurally singular" in text
    assert "Over-determined" in text and "decay" in text and "pin x" in text
    assert "Under-determined" in text and "y" in err.value.variables
    assert "z" in err.value.variables


class Plant(bs.Component):
    def __init__(self):
        super().__init__("plant")
        self.u = self.input("u")
        self.y = self.output("y")
        self.equations(bs.der(self.y) == -self.y + self.u)


def test_over_determined_prescription_without_freed_input():
    model = (
        bs.Model(Plant())
        .prescribe("u", Constant(1.0))
        .prescribe("y", Filter(Step(1.0, start_time=0.1), order=2, f_cut=1))
    )
    with pytest.raises(StructuralError) as err:
        bs.build(model, 1.0)
    text = str(err.value)
    assert "1 equations for 0 unknowns" in text or "more equations than unknowns" in text
    assert "free" in text  # says what to do


def test_under_determined_unconnected_input():
    with pytest.raises(StructuralError) as err:
        bs.build(bs.Model(Plant()), 1.0)
    assert "u" in err.value.variables
    assert "source" in str(err.value) or "prescribe" in str(err.value)


def test_free_of_a_variable_that_is_not_prescribed():
    with pytest.raises(bs.ModelError, match="not prescribed"):
        bs.Model(Plant()).free("u")


def test_unknown_variable_name_suggests_the_closest():
    with pytest.raises(bs.ModelError, match=r"did you mean u\?"):
        bs.Model(Plant()).prescribe("uu", Constant(1.0))


def test_index_reduction_stops_when_an_expression_explodes() -> None:
    """A structurally singular equation whose derivatives double in size each time must
    end in a StructuralError within seconds, not exhaust memory."""
    import backsim as bs
    from backsim.compiler.errors import StructuralError

    class Growing(bs.Component):
        def __init__(self) -> None:
            super().__init__("g")
            x0 = self.variable("x0", start=1e6, fixed=True)
            self.equations(
                bs.log(bs.time - bs.der(x0, 2)) ** 2 == bs.log(bs.time - bs.der(x0, 2)) ** 2
            )

    with pytest.raises(StructuralError, match="expression grew beyond"):
        bs.build(bs.Model(Growing()), 1.0, init="start")


def test_connecting_flanges_of_two_domains_names_the_domains():
    from backsim.library import mechanics, rotational

    system = bs.Component("sys")
    shaft = system.add(rotational.Inertia("shaft", 1.0))
    slide = system.add(mechanics.Mass("slide", 1.0))
    with pytest.raises(bs.ModelError) as err:
        system.connect(shaft.flange_b, slide.flange_a)
    text = str(err.value)
    assert "rotational Flange 'shaft.flange_b'" in text
    assert "mechanics Flange 'slide.flange_a'" in text
    assert "connector types differ" in text


def test_building_a_component_instead_of_a_model_says_what_to_wrap():
    from backsim.compiler.errors import BuildError
    from backsim.library.mechanics import Mass

    with pytest.raises(
        BuildError, match=r"a Component, not a Model: .*backsim\.Model\(component\)"
    ):
        bs.build(Mass("m"), 1.0)
