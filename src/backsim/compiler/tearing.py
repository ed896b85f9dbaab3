"""Tearing of algebraic loops (in the spirit of Carpanzano 2000).

Inside a block, equations that are linear in exactly one remaining unknown are solved
for it symbolically. The coefficient of the unknown is the divisor, and it is classified
by solvability, as the better Modelica tools do:

- a constant, or an expression of parameters only: safe (a parameter-dependent one is
  checked with the values of each run, see :mod:`backsim.compiler.codegen`);
- an expression of variables that cannot vanish when every variable lies in its declared
  ``min``/``max`` range (and every unknown solved before in its computed range): proven
  by interval arithmetic (:mod:`backsim.compiler.intervals`), safe as well;
- anything else (``sin(phi2)``, a velocity, a switch mode): *not used as a divisor*; the
  unknown is left to Newton's method instead, whose Jacobian may well stay regular where
  the coefficient vanishes.

When no equation can be solved, one unknown is torn: it becomes an iteration variable of
Newton's method. The tear is the candidate after which the most equations become
solvable (a one-step lookahead). The equations left over are the residuals, as many as
tears.
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca

from backsim.compiler.intervals import Interval, excludes_zero
from backsim.compiler.matching import maximum_matching

__all__ = ["tear", "solve_linear", "linear_coefficient"]

# Coefficient quality: constants and parameters cannot vanish during a run; variables
# rarely do; derivatives vanish at every steady state and modes in every dead band.
_SAFE, _VARIABLE, _RISKY = 3, 2, 1


def linear_coefficient(residual: ca.SX, unknown: ca.SX) -> ca.SX | None:
    """The coefficient of ``unknown`` in ``residual`` if it appears linearly, else None."""
    if not ca.depends_on(residual, unknown):
        return None
    coef = ca.jacobian(residual, unknown)
    if ca.depends_on(coef, unknown) or coef.is_zero():
        return None
    return coef


def solve_linear(
    residual: ca.SX,
    unknown: ca.SX,
    parameters: frozenset[str] = frozenset(),
    risky: frozenset[str] = frozenset(),
    coefficient: ca.SX | None = None,
) -> tuple[ca.SX, int] | None:
    """Solve ``residual == 0`` for ``unknown`` if it appears linearly.

    Returns ``(solution, quality)``: quality 3 for a coefficient made of constants and the
    symbols named in ``parameters``, 1 if it uses a symbol named in ``risky``
    (derivatives, modes), 2 otherwise; None if the unknown does not appear linearly.
    ``coefficient``: the divisor, if :func:`linear_coefficient` gave it already.
    """
    coef = linear_coefficient(residual, unknown) if coefficient is None else coefficient
    if coef is None:
        return None
    rest = ca.substitute(residual, unknown, ca.SX(0))
    names = [sym.name() for sym in ca.symvar(coef)]
    if all(n in parameters for n in names):
        quality = _SAFE
    elif any(n in risky for n in names):
        quality = _RISKY
    else:
        quality = _VARIABLE
    return ca.simplify(-rest / coef), quality


def tear(
    residuals: list[ca.SX],
    unknowns: list[ca.SX],
    parameters: frozenset[str] = frozenset(),
    risky: frozenset[str] = frozenset(),
    ranges: Mapping[str, Interval] | None = None,
) -> tuple[list[tuple[int, int, ca.SX]], list[int], list[int]]:
    """Tear one block.

    ``ranges``: intervals of the symbols (declared limits, parameter values); a
    coefficient that is not made of constants and parameters is used as a divisor only if
    these prove it non-zero. ``None`` trusts every non-zero coefficient (the old rule).

    Returns ``(solved, tears, residual_eqs)``: ``solved`` lists ``(equation, unknown,
    expression)`` in evaluation order, where the expression may use tears, earlier solved
    unknowns and anything outside the block; ``tears`` and ``residual_eqs`` index the
    unknowns and equations left for Newton.
    """
    n = len(unknowns)
    unknown_names = {s.name(): j for j, s in enumerate(unknowns)}
    inc = [
        {unknown_names[s.name()] for s in ca.symvar(r) if s.name() in unknown_names}
        for r in residuals
    ]
    # Solvability of each (equation, unknown) pair, computed once.
    sol: dict[tuple[int, int], tuple[ca.SX, int]] = {}
    for i, r in enumerate(residuals):
        for j in inc[i]:
            coef = linear_coefficient(r, unknowns[j])
            if coef is None:
                continue
            safe = all(s.name() in parameters for s in ca.symvar(coef))
            if ranges is not None and not safe and not excludes_zero(coef, ranges):
                continue  # the divisor could vanish on the run: Newton instead
            got = solve_linear(r, unknowns[j], parameters, risky, coef)
            if got is None:
                continue
            if ranges is not None and got[1] != _SAFE:
                got = (got[0], _VARIABLE)
            sol[(i, j)] = got

    def propagate(open_eqs: set[int], open_vars: set[int]) -> list[tuple[int, int]]:
        order = []
        progress = True
        while progress and open_vars:
            progress = False
            for quality in (_SAFE, _VARIABLE, _RISKY):
                for i in sorted(open_eqs):
                    left = inc[i] & open_vars
                    if len(left) == 1:
                        (j,) = left
                        if (i, j) in sol and sol[(i, j)][1] >= quality:
                            order.append((i, j))
                            open_eqs.discard(i)
                            open_vars.discard(j)
                            progress = True
                            break
                if progress:
                    break
        return order

    open_eqs, open_vars = set(range(n)), set(range(n))
    order: list[tuple[int, int]] = []
    tears: list[int] = []
    order += propagate(open_eqs, open_vars)
    while open_vars:
        best, best_score = None, (-1, -1)
        for j in sorted(open_vars):
            trial_e, trial_v = set(open_eqs), set(open_vars) - {j}
            steps = propagate(trial_e, trial_v)
            quality = sum(sol[(i, jj)][1] for i, jj in steps)
            score = (len(steps), quality)
            if score > best_score:
                best, best_score = j, score
        assert best is not None
        tears.append(best)
        open_vars.discard(best)
        order += propagate(open_eqs, open_vars)
    residual_eqs = sorted(open_eqs)

    if tears and not _regular(residual_eqs, tears, order, inc):
        return [], list(range(n)), list(range(n))
    return [(i, j, sol[(i, j)][0]) for i, j in order], tears, residual_eqs


def _regular(
    residual_eqs: list[int],
    tears: list[int],
    order: list[tuple[int, int]],
    inc: list[set[int]],
) -> bool:
    """Structural check that the residuals determine the tears (through the chain)."""
    depends: dict[int, set[int]] = {j: {j} for j in tears}
    for i, j in order:
        depends[j] = set().union(*(depends.get(u, set()) for u in inc[i] if u != j))
    col = {t: c for c, t in enumerate(tears)}
    incidence = [{col[t] for u in inc[i] for t in depends.get(u, set())} for i in residual_eqs]
    e2v, _ = maximum_matching(incidence, len(tears))
    return len(e2v) == len(tears)
