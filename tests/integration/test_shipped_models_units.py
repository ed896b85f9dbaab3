"""Every shipped model passes the units check, and a unit such as Ohm goes the whole way
from a model's declaration through a run to conversion, limits, tables and plots.

Shipped: each Component class of a module of ``backsim.library`` that can be built from
generic arguments (new modules are picked up by themselves), the models a case file may
name (``backsim.studies.case.registry.MODELS``), the Component classes of the Python
files under ``examples/`` and of the code blocks of ``docs/``, and the example cases.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import pkgutil
import re
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import backsim as bs
import backsim.library
from backsim.compiler import DimensionError, check_dimensions, flatten
from backsim.library.signals import Constant
from backsim.model.component import Component
from backsim.studies.case import load_case
from backsim.studies.case.registry import MODELS, describe_model
from backsim.studies.outputs import result_frame
from backsim.units import convert, parse_unit
from conftest import DOCS, EXAMPLES


def check_units(component: Component) -> None:
    """Flatten ``component`` as a model of its own and run the units check."""
    check_dimensions(flatten(bs.Model(component)))


def classes_of(module: ModuleType) -> list[type[Component]]:
    """The Component classes that ``module`` defines (not those it imports)."""
    return [
        c
        for c in vars(module).values()
        if isinstance(c, type) and issubclass(c, Component) and c.__module__ == module.__name__
    ]


def generic_argument(p: inspect.Parameter) -> object:
    """A value for a required constructor argument: a name, a signal, a list of
    coefficients, or 0.5 (inside every domain of the library: > 0, (0, 1], (-1, 1))."""
    annotation = str(p.annotation)
    if p.name == "name":
        return "c"
    if "Signal" in annotation:
        return Constant(1.0)
    if annotation == "str":
        return ""
    if "list" in annotation or "Sequence" in annotation:
        return [1.0, 1.0]
    return 0.5


def instance(cls: type[Component]) -> Component:
    """``cls`` built from generic arguments; skips the test where it cannot be."""
    args, kwargs = [], {}
    for p in inspect.signature(cls).parameters.values():
        if p.default is not inspect.Parameter.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        if p.kind is p.KEYWORD_ONLY:
            kwargs[p.name] = generic_argument(p)
        else:
            args.append(generic_argument(p))
    try:
        return cls(*args, **kwargs)
    except Exception as err:  # a constructor that needs a real object (a result, a part)
        pytest.skip(f"{cls.__name__} cannot be built stand-alone from generic arguments: {err}")


def library_classes() -> Iterator[type[Component]]:
    for info in pkgutil.iter_modules(backsim.library.__path__):
        yield from classes_of(importlib.import_module(f"backsim.library.{info.name}"))


@pytest.mark.parametrize(
    "cls", list(library_classes()), ids=lambda c: f"{c.__module__.rsplit('.', 1)[-1]}.{c.__name__}"
)
def test_every_library_component_passes_the_units_check(cls: type[Component]) -> None:
    check_units(instance(cls))


def test_the_library_holds_the_domains_of_issue_12() -> None:
    modules = {c.__module__.rsplit(".", 1)[-1] for c in library_classes()}
    assert {"electrical", "rotational", "converters", "mechanics", "hydraulics"} <= modules


@pytest.mark.parametrize("name", sorted(MODELS))
def test_every_registered_model_passes_the_units_check(name: str) -> None:
    check_units(describe_model(name).factory())


def example_modules() -> Iterator[ModuleType]:
    for path in sorted(EXAMPLES.rglob("*.py")):
        spec = importlib.util.spec_from_file_location(f"example_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module


def _is_model(node: ast.ClassDef) -> bool:
    """Whether a class of a docs block derives from a Component (by its bases' names)."""
    return any(ast.unparse(base).endswith("Component") for base in node.bases)


def _is_constant(node: ast.stmt) -> bool:
    """A top-level assignment of numbers or names (``m, d = 2.0, 4.0``): no call."""
    return isinstance(node, ast.Assign) and not any(isinstance(n, ast.Call) for n in ast.walk(node))


#: A docs block that catches a BacksimError shows a mistake: its model must be refused.
_SHOWS_MISTAKE = re.compile(r"except (bs\.)?BacksimError")


def doc_modules() -> Iterator[ModuleType]:
    """The imports, constants and Component classes of each Python block of the docs
    that defines one, as a module (the rest of a block runs studies: not needed here)."""
    for page in sorted(DOCS.glob("*.md")):
        for k, block in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), re.S)):
            tree = ast.parse(block)
            if not any(isinstance(n, ast.ClassDef) and _is_model(n) for n in tree.body):
                continue
            kept = [
                n
                for n in tree.body
                if isinstance(n, (ast.Import, ast.ImportFrom))
                or _is_constant(n)
                or (isinstance(n, ast.ClassDef) and _is_model(n))
            ]
            module = ModuleType(f"doc_{page.stem}_{k}")
            module.shows_mistake = bool(_SHOWS_MISTAKE.search(block))  # type: ignore[attr-defined]
            source = "import backsim as bs\n" + ast.unparse(ast.Module(kept, type_ignores=[]))
            exec(compile(source, f"{page.name} block {k}", "exec"), module.__dict__)
            yield module


def shipped_classes() -> list[tuple[type[Component], bool]]:
    """Each Component class of the examples and docs, and whether it shows a mistake."""
    modules = (*example_modules(), *doc_modules())
    return [(c, getattr(m, "shows_mistake", False)) for m in modules for c in classes_of(m)]


@pytest.mark.parametrize(
    "cls,mistake",
    shipped_classes(),
    ids=lambda v: (
        f"{v.__module__}.{v.__name__}" if isinstance(v, type) else ("refused" if v else "passes")
    ),
)
def test_every_model_of_the_examples_and_docs_passes_the_units_check(
    cls: type[Component], mistake: bool
) -> None:
    if not mistake:
        check_units(instance(cls))
        return
    with pytest.raises(DimensionError):  # the docs' example of a units mistake
        check_units(instance(cls))


def test_the_examples_and_docs_define_models() -> None:
    names = {c.__name__: mistake for c, mistake in shipped_classes()}
    # docs/modeling.md (the worked example and the units mistake), docs/python-api.md
    assert names["Valve"] is False and names["Converter"] is False and names["Spring"] is True


@pytest.mark.parametrize(
    "case", sorted(EXAMPLES.glob("*/*.toml")), ids=lambda p: f"{p.parent.name}/{p.name}"
)
def test_every_example_case_passes_the_units_check(case: Path) -> None:
    check_dimensions(flatten(load_case(case).build_model()))


# -- a unit from the declaration to the plot -------------------------------------------
U, L, R0 = 12.0, 0.05, 2.0


class VariableResistance(bs.Component):
    """An RL circuit whose resistance r [Ohm] is a variable: L i' + r i = u."""

    def __init__(self) -> None:
        super().__init__("rl")
        inductance = self.parameter("L", L, unit="H")
        resistance = self.parameter("R0", R0, unit="Ohm")
        self.r = self.variable("r", unit="Ohm", nominal=2.0)
        self.u = self.input("u", unit="V")
        self.i = self.variable("i", unit="A", fixed=True)
        self.equations(
            inductance * bs.der(self.i) + self.r * self.i == self.u, self.r == resistance
        )


def test_a_unit_in_ohm_goes_from_the_model_through_a_run_to_tables_and_plots() -> None:
    model = bs.Model(VariableResistance()).prescribe("u", Constant(U))
    sim = bs.build(model, 0.1, limits={"r": (None, "2 Ohm")}, rtol=1e-10, atol=1e-12)
    res = sim.run({"R0": "2500 mOhm"})
    r = 2.5  # Ohm
    np.testing.assert_allclose(res["r"], r)
    np.testing.assert_allclose(res["i"], U / r * (1 - np.exp(-r * res.time / L)), atol=1e-8)
    assert res.unit("r") == "Ohm" and res.unit("der(i)") == "A/s"
    assert convert(res["r"][-1], res.unit("r"), "mOhm") == pytest.approx(2500.0)
    assert convert(1.0, res.unit("der(i)"), "mA/ms") == pytest.approx(1.0)
    for name in res:
        parse_unit(res.unit(name))
    # r = 2.5 Ohm lies above the 2 Ohm limit over the whole run.
    (violation,) = res.violations()
    assert violation.variable == "r"
    assert res.plot("r").axes[0].get_ylabel() == "r [Ohm]"
    assert "r [Ohm]" in result_frame(res).columns
    # A pint quantity of another registry is read too.
    import pint

    other = pint.UnitRegistry()
    np.testing.assert_allclose(sim.run({"R0": other.Quantity(3.0, "ohm")})["r"], 3.0)
