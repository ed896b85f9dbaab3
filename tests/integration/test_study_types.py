"""The study-type contract (backsim.studies.study) and its documented example.

The example of docs/study-types.md is executed as written. On a mass ``m`` on a viscous
damper ``d``, moved from rest to rest, the energy drawn equals the energy dissipated,
``d * integral(v^2 dt)``, independent of the mass: the relative sensitivities are
``S_d = 1`` and ``S_m = 0`` exactly (a linear function's central difference is exact).
"""

from __future__ import annotations

import json
import re
import stat
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from backsim.studies.case import CaseError, load_case
from backsim.studies.study import StudyType, register, registered, study_type
from conftest import ROOT

DOC = ROOT / "docs" / "study-types.md"

MODEL = '''
import backsim as bs
from backsim import der


class DampedMass(bs.Component):
    """A mass on a viscous damper, pushed by a force F: m v' = F - d v."""

    def __init__(self, name: str = "cart"):
        super().__init__(name, "damped mass")
        m = self.parameter("m", 10.0, unit="kg", domain=bs.POSITIVE)
        d = self.parameter("d", 50.0, unit="N*s/m", domain=bs.NON_NEGATIVE)
        F = self.input("F", unit="N")
        x = self.variable("x", start=0.0, unit="m")
        v = self.variable("v", start=0.0, unit="m/s")
        E_in = self.variable("E_in", start=0.0, fixed=True, unit="J")
        self.equations(der(x) == v, m * der(v) == F - d * v, der(E_in) == F * v)
'''

CASE = """
title = "Damped mass"
[model]
name = "DampedMass"
file = "cart.py"
free = ["F"]
[parameters]
m = "10 kg"
d = "50 N*s/m"
[duty_cycle.x]
points = [[0.0, 0.0], [0.1, 0.0], [1.1, 1.0], [2.0, 1.0]]
unit = "m"
filter = { kind = "CriticalDamping", order = 3, f_cut = "10 Hz", normalized = true }
[report]
energy_in = "E_in"
[simulation]
t_end = "2 s"
output_step = "0.5 s"
rtol = 1e-10
atol = 1e-10
[study.sensitivity]
parameters = PARAMETERS
"""


def _example_code() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    return blocks[0]


@pytest.fixture(scope="module")
def example() -> Iterator[ModuleType]:
    # A module of its own, as a user's file would be (dataclasses look it up).
    module = ModuleType("study_type_example")
    sys.modules[module.__name__] = module
    try:
        exec(compile(_example_code(), str(DOC), "exec", dont_inherit=True), module.__dict__)
        yield module
    finally:
        del sys.modules[module.__name__]


def _case(folder: Path, parameters: str = '["m", "d"]') -> Any:
    (folder / "cart.py").write_text(MODEL, encoding="utf-8")
    path = folder / "case.toml"
    path.write_text(CASE.replace("PARAMETERS", parameters), encoding="utf-8")
    return load_case(path)


def test_the_example_is_short_and_registers_itself(example: ModuleType) -> None:
    assert len(_example_code().splitlines()) <= 55
    assert "sensitivity" in registered()
    assert isinstance(study_type("sensitivity"), example.Sensitivity)


def test_the_example_gives_the_closed_form_sensitivities(
    example: ModuleType, tmp_path: Path
) -> None:
    # Coarse output step (0.5 s) and rtol 1e-10: the energy is the model's own integral.
    outcome, written = example.Sensitivity().run(_case(tmp_path), tmp_path / "out")
    assert outcome["d"] == pytest.approx(1.0, abs=1e-6)
    assert outcome["m"] == pytest.approx(0.0, abs=1e-6)
    marker = tmp_path / "out" / "sensitivity.json"
    assert written == [marker]
    assert json.loads(marker.read_text())["sensitivity"] == pytest.approx(outcome)
    assert stat.S_IMODE(marker.stat().st_mode) & 0o044  # the user's umask, not 0600


def test_an_override_replaces_the_table_entry(example: ModuleType, tmp_path: Path) -> None:
    study = example.Sensitivity()
    case = _case(tmp_path)
    settings = study.read_settings(case, case.studies["sensitivity"], {"step": 0.05})
    assert settings.step == 0.05
    assert settings.parameters == ("m", "d")


def test_a_wrong_table_names_the_key(example: ModuleType, tmp_path: Path) -> None:
    case = _case(tmp_path, '["m", "mass"]')
    with pytest.raises(CaseError, match=r"study\.sensitivity\.parameters.*'mass'"):
        example.Sensitivity().read_settings(case, case.studies["sensitivity"], {})
    assert not (tmp_path / "out").exists()


def test_an_unknown_study_type_lists_the_known_ones() -> None:
    with pytest.raises(CaseError, match=r"study\.nonesuch.*one of"):
        study_type("nonesuch")


def test_another_class_under_a_taken_name_is_refused() -> None:
    class First(StudyType[None, None]):
        name = "contract-test"
        marker = "x.json"

        def read_settings(self, case: Any, table: Any, overrides: Any) -> None:
            return None

        def compute(self, case: Any, settings: Any, folder: Any, *, progress: Any) -> None:
            return None

        def write(self, outcome: Any, folder: Any, *, figures: bool) -> list[Path]:
            return []

    class Second(First):
        pass

    register(First())
    register(First())  # the same class again: replaces (a notebook cell run twice)
    with pytest.raises(ValueError, match="registered already"):
        register(Second())


def test_backsims_own_study_types_are_found_by_name() -> None:
    from backsim.studies.compare import CompareStudy
    from backsim.studies.optimize import OptimizeStudy
    from backsim.studies.sweep import SweepStudy

    assert registered()[:3] == ("compare", "sweep", "optimize")
    for name, cls in (
        ("compare", CompareStudy),
        ("sweep", SweepStudy),
        ("optimize", OptimizeStudy),
    ):
        assert isinstance(study_type(name), cls)
        assert study_type(name).name == name
