"""Dynamic state selection with two constraints: a double pendulum in Cartesian coordinates.

Truth: the same pendulum in its two angles, integrated by SciPy's DOP853 at 1e-12, with the
equations of motion derived by Lagrange's method (point masses m1, m2 on massless rods
l1, l2; theta from the downward vertical). The runs are short (3 s): the double pendulum
is chaotic, and both solutions separate beyond that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import backsim as bs

G, M1, M2, L1, L2 = 9.81, 1.0, 1.0, 1.0, 1.0
d = bs.der


class DoublePendulum(bs.Component):
    def __init__(self, th1: float, th2: float, w1: float, w2: float) -> None:
        super().__init__("dp")
        x1s, y1s = L1 * math.sin(th1), -L1 * math.cos(th1)
        x2s, y2s = x1s + L2 * math.sin(th2), y1s - L2 * math.cos(th2)
        u1, v1 = L1 * math.cos(th1) * w1, L1 * math.sin(th1) * w1
        u2, v2 = u1 + L2 * math.cos(th2) * w2, v1 + L2 * math.sin(th2) * w2
        x1 = self.variable("x1", start=x1s, fixed=True)
        y1 = self.variable("y1", start=y1s)
        x2 = self.variable("x2", start=x2s, fixed=True)
        y2 = self.variable("y2", start=y2s)
        vx1 = self.variable("vx1", start=u1, fixed=True)
        vy1 = self.variable("vy1", start=v1)
        vx2 = self.variable("vx2", start=u2, fixed=True)
        vy2 = self.variable("vy2", start=v2)
        f1, f2 = self.variable("f1", start=20.0), self.variable("f2", start=10.0)
        self.equations(
            d(x1) == vx1,
            d(y1) == vy1,
            d(x2) == vx2,
            d(y2) == vy2,
            M1 * d(vx1) == -f1 * x1 + f2 * (x2 - x1),
            M1 * d(vy1) == -f1 * y1 + f2 * (y2 - y1) - M1 * G,
            M2 * d(vx2) == -f2 * (x2 - x1),
            M2 * d(vy2) == -f2 * (y2 - y1) - M2 * G,
            x1**2 + y1**2 == L1**2,
            (x2 - x1) ** 2 + (y2 - y1) ** 2 == L2**2,
        )


def _angles(t: float, s: np.ndarray) -> list[float]:
    t1, t2, w1, w2 = s
    c, sn = math.cos(t1 - t2), math.sin(t1 - t2)
    # Lagrange: mass matrix [[(m1+m2) l1^2, m2 l1 l2 c], [m2 l1 l2 c, m2 l2^2]].
    a = np.array([[(M1 + M2) * L1, M2 * L2 * c], [L1 * c, L2]])
    b = np.array(
        [
            -M2 * L2 * w2**2 * sn - (M1 + M2) * G * math.sin(t1),
            L1 * w1**2 * sn - G * math.sin(t2),
        ]
    )
    acc = np.linalg.solve(a, b)
    return [w1, w2, acc[0], acc[1]]


@pytest.mark.parametrize(
    "start",
    [(math.radians(120), math.radians(120), 0.0, 0.0), (0.0, 0.0, 9.0, 9.0)],
    ids=["both links past the horizontal", "first link loops"],
)
def test_double_pendulum_switches_states_and_matches_the_angles(start: tuple) -> None:
    t_end = 3.0
    sim = bs.build(
        bs.Model(DoublePendulum(*start)),
        t_end,
        output_step=1e-2,
        rtol=1e-10,
        atol=1e-12,
        init="start",
    )
    res = sim.run()
    assert res.complete and res.stats["state_switches"]
    ref = solve_ivp(
        _angles, (0, t_end), list(start), t_eval=res.time, rtol=1e-12, atol=1e-12, method="DOP853"
    )
    t1, t2 = ref.y[0], ref.y[1]
    x1, y1 = L1 * np.sin(t1), -L1 * np.cos(t1)
    x2, y2 = x1 + L2 * np.sin(t2), y1 - L2 * np.cos(t2)
    for name, truth in (("x1", x1), ("y1", y1), ("x2", x2), ("y2", y2)):
        assert np.max(np.abs(res[name] - truth)) < 1e-5, name
    assert np.max(np.abs(res["x1"] ** 2 + res["y1"] ** 2 - L1**2)) < 1e-8
