"""Test configuration (hypothesis profiles, the interpreted model functions) and the
helpers several tests share (paths, the command line in-process, a pendulum model,
the output-step check).

CI runs a fixed-seed, bounded profile; set BACKSIM_HYPOTHESIS=long for a longer search:
``BACKSIM_HYPOTHESIS=long pytest tests/unit/test_properties.py``.
"""

from __future__ import annotations

import os
import tempfile

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=8,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "long", max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("BACKSIM_HYPOTHESIS", "ci"))

# The suite runs the interpreted model functions unless a test asks for compiled code
# (jit=True): otherwise every small test model would be compiled by gcc once. Compiled
# libraries go to a cache folder of this session, not the user's cache.
os.environ.setdefault("BACKSIM_JIT", "0")
os.environ.setdefault("BACKSIM_CACHE_DIR", tempfile.mkdtemp(prefix="backsim-test-cache-"))

# -- shared helpers (imported by the tests as ``from conftest import ...``) -------------

import contextlib  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import backsim as bs  # noqa: E402

#: The repository, its examples and docs, and the canonical servo case.
ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DOCS = ROOT / "docs"
SERVO_CASE = EXAMPLES / "servo_hydraulic" / "case.toml"


def invoke(*argv: str) -> tuple[int, str, str]:
    """``backsim argv...`` in this process: (exit code, stdout, stderr)."""
    from backsim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


class CartesianPendulum(bs.Component):
    """The index-3 pendulum in Cartesian coordinates (length L, gravity g, mass m):
    x and vx fixed at the start (angle ``theta0`` [rad] from the downward vertical,
    angular velocity ``omega0`` [rad/s]); y and vy follow (y's start picks the branch)."""

    def __init__(
        self,
        theta0: float = math.radians(40),
        omega0: float = 0.0,
        name: str = "pendulum",
        y_select: str = "default",
        *,
        L: float = 1.0,
        g: float = 9.81,
        m: float = 1.0,
    ):
        super().__init__(name)
        x0, y0 = L * math.sin(theta0), -L * math.cos(theta0)
        vx0, vy0 = L * math.cos(theta0) * omega0, L * math.sin(theta0) * omega0
        self.x = self.variable("x", start=x0, fixed=True, unit="m")
        self.y = self.variable("y", start=y0, unit="m", state_select=y_select)
        self.vx = self.variable("vx", start=vx0, fixed=True, unit="m/s")
        self.vy = self.variable("vy", start=vy0, unit="m/s")
        self.lam = self.variable("lam", start=10.0, unit="N/m")
        length = self.parameter("L", L, unit="m")
        gravity = self.parameter("g", g, unit="m/s^2")
        mass = self.parameter("m", m, unit="kg")
        d = bs.der
        self.equations(
            d(self.x) == self.vx,
            d(self.y) == self.vy,
            mass * d(self.vx) == -self.lam * self.x,
            mass * d(self.vy) == -self.lam * self.y - mass * gravity,
            (self.x**2 + self.y**2 == length**2).named("length constraint"),
        )


def assert_output_step_does_not_matter(
    fine: bs.Result,
    coarse: bs.Result,
    names: tuple[str, ...],
    t_end: float,
    tol: float,
    *,
    relative: bool = False,
) -> None:
    """``fine`` and ``coarse`` (the same run at two output steps) agree to ``tol`` at 21
    times both grids hold (``relative``: to ``tol`` times each variable's largest
    magnitude)."""
    assert coarse.complete, coarse.message
    shared = np.linspace(0.0, t_end, 21)
    i = [int(np.argmin(np.abs(fine.time - t))) for t in shared]
    j = [int(np.argmin(np.abs(coarse.time - t))) for t in shared]
    assert np.max(np.abs(fine.time[i] - shared)) < 1e-12
    assert np.max(np.abs(coarse.time[j] - shared)) < 1e-12
    for name in names:
        err = np.max(np.abs(fine[name][i] - coarse[name][j]))
        scale = float(np.max(np.abs(fine[name]))) if relative else 1.0
        assert err < tol * scale, f"{name}: fine vs coarse {err:.3g}"
