"""Check after index reduction: non-smooth functions on the differentiation path.

Index reduction differentiates equations; a function that is not differentiable where it
switches then breaks the inverse there. A *jump* (``sign``, Coulomb friction) would need
an impulse of the freed input: the build fails and names the smooth replacement. A *kink*
(``max``, ``min``, ``abs``) makes a derivative jump, so the computed input jumps at the
switch; events handle it, and the build warns. A relation inside ``if_else`` may be either;
it is reported as a warning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import casadi as ca

from backsim.compiler.errors import BuildError
from backsim.compiler.ir import ReducedModel
from backsim.errors import BacksimWarning

__all__ = ["NonSmoothWarning", "NonSmoothError", "check_smoothness", "Finding"]

_REPLACEMENT = {
    "sign": "backsim.smooth_sign(v, gamma) = (2/pi)*atan(gamma*v) (paper eq. 23), or the "
    "library's StribeckFriction for friction",
    "abs": "x*smooth_sign(x, gamma) (paper eq. 24) or sqrt(x**2 + eps**2)",
    "max": "a smooth maximum such as 0.5*(a + b + sqrt((a - b)**2 + eps**2)), or keep it: "
    "events restart the integration at the switch",
    "min": "a smooth minimum such as 0.5*(a + b - sqrt((a - b)**2 + eps**2)), or keep it: "
    "events restart the integration at the switch",
    "relation": "make both branches of if_else equal at the switch, or smooth the switch "
    "(for an orifice use backsim.reg_root)",
}


class NonSmoothWarning(BacksimWarning):
    """A kink on the differentiation path: the freed input jumps at the switch."""


class NonSmoothError(BuildError):
    """A jump on the differentiation path: the inverse would need an impulse."""


@dataclass(frozen=True)
class Finding:
    kind: str
    expression: str
    equation: str
    order: int
    message: str


def check_smoothness(reduced: ReducedModel, *, stacklevel: int = 2) -> tuple[Finding, ...]:
    """Warn about kinks and fail on jumps that index reduction differentiates.

    Returns the kinks found (each also warned of as a :class:`NonSmoothWarning`).
    ``stacklevel``: the frame the warnings point at, counted as in
    :func:`warnings.warn` from the caller of this function (1: the caller; 2, the
    default: its caller). Raises :class:`NonSmoothError` for a jump.
    """
    flat = reduced.flat
    if not flat.modes:
        return ()
    findings: list[Finding] = []
    for mode in flat.modes:
        order = 0
        where = ""
        for i, eq in enumerate(flat.equations):
            if ca.depends_on(eq.residual, mode.symbol) and reduced.differentiations[i] > order:
                order = reduced.differentiations[i]
                where = eq.description
        if order == 0:
            continue
        fix = _REPLACEMENT[mode.kind]
        if mode.kind == "sign":
            msg = (
                f"{mode.text} in [{where}] jumps where its argument is 0, but index reduction "
                f"differentiates this equation {order} time(s): the inverse would need an "
                f"impulse there (Coulomb friction is not invertible, paper 3.3). Use {fix}."
            )
        else:
            msg = (
                f"{mode.text} in [{where}] is not differentiable where it switches, and index "
                f"reduction differentiates this equation {order} time(s): the computed input "
                f"jumps at the switch. If that is not intended, use {fix}."
            )
        findings.append(Finding(mode.kind, mode.text, where, order, msg))
    errors = [f for f in findings if f.kind == "sign"]
    if errors:
        raise NonSmoothError(
            "\n".join(f.message for f in errors), equations=tuple(f.equation for f in errors)
        )
    for f in findings:
        warnings.warn(f.message, NonSmoothWarning, stacklevel=stacklevel + 1)
    return tuple(findings)
