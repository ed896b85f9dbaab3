"""Pass 4b: conversion of cancellations (Tan, Nedialkov and Pryce 2017).

Pantelides' algorithm (pass 4) decides by structure: it stops differentiating as soon as
every equation can be matched to a highest derivative. That is right only if the
*system Jacobian* ``J[i, j] = d f_i^(c_i) / d x_j^(d_j)`` (each original equation ``f_i``
at its highest differentiated form ``c_i``, each unknown ``x_j`` at its highest derivative
``d_j``) is non-singular. When the highest-order parts of some equations cancel, as in
``x1' = x2 + u``, ``x2' = -x1 - u``, ``y = x1 + x2`` (``u`` drops out of ``y'``), ``J`` is
singular for every value of the variables although it is structurally regular, and the
index, the relative degrees and the states found are wrong.

This pass checks ``J`` at random points (:mod:`backsim.compiler.sampling`). If it is
singular at all of them, it applies the *linear-combination method*: a vector ``u`` with
``u^T J = 0`` (constant, or solved symbolically) combines the equations of its support
``I``; with ``c = min c_i`` over ``I`` and ``l`` in ``I`` with ``c_l = c``, equation ``f_l``
is replaced by::

    f_l_new = sum_{i in I} u_i * d^(c_i - c)/dt^(c_i - c) f_i        (TNP 2017, sec. 4)

whose highest-order terms cancel; the cancelled derivatives are removed from it (they
have a zero coefficient identically), and Pantelides runs again on the converted system.
Because ``u_l`` is a non-zero constant and the other ``f_i`` hold for all times, the
converted system has the same solutions. The user's equations are not touched: only the
equation list the passes work on.

References: G. Tan, N. S. Nedialkov, J. D. Pryce, "Conversion methods for improving
structural analysis of differential-algebraic equation systems", BIT Numerical
Mathematics 57 (2017) 845-865; J. D. Pryce, "A simple structural analysis method for
DAEs", BIT 41 (2001).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from fractions import Fraction

import casadi as ca
import numpy as np
import scipy.linalg

from backsim.compiler.blt import block_triangular, declared_ranges
from backsim.compiler.errors import StructuralError
from backsim.compiler.intervals import Interval, divisions_safe
from backsim.compiler.ir import EquationInfo, FlatModel, Node, ReducedModel
from backsim.compiler.pantelides import reduce_index
from backsim.compiler.sampling import (
    evaluate,
    node_scale,
    numerical_rank,
    random_points,
    start_point,
)
from backsim.compiler.symbols import SymbolTable

__all__ = ["Cancellation", "SystemJacobian", "system_jacobian", "convert_cancellations"]

#: Default limit on conversions per model (each removes one cancellation).
MAX_CONVERSIONS = 20
#: Points drawn; the first four where the Jacobian is finite are used (a point may
#: leave the domain of a function, e.g. the sqrt of a negative level).
SAMPLES = 12


@dataclass(frozen=True)
class Cancellation:
    """One conversion: which equation was replaced by which combination, and why."""

    replaced: str  # description of the replaced equation
    combination: str  # the new equation, as a combination of the old ones
    cancelled: tuple[str, ...]  # highest derivatives whose coefficients cancel
    #: Parameters (name, value at the build) the cancellation holds for only: a run with
    #: other values needs a new build (checked by the simulator).
    parameters: tuple[tuple[str, float], ...] = ()

    @property
    def message(self) -> str:
        return (
            f"cancellation: {', '.join(self.cancelled)} cancel in {self.combination}; "
            f"the structure alone would have kept [{self.replaced}] and found too few "
            "differentiations. That combination replaces it (same solutions), and the "
            "index and relative degrees are those after the conversion."
        )


@dataclass(frozen=True, eq=False)
class SystemJacobian:
    """``J = d F / d X``: each original equation at its highest differentiated form
    (rows, indices into ``reduced.equations``) by each unknown at its highest derivative
    (columns)."""

    rows: tuple[int, ...]
    columns: tuple[Node, ...]
    matrix: ca.SX
    orders: tuple[int, ...]  # c_i: differentiations of each row's original equation
    #: The original equation of each row (all of them in order, or a diagonal block's).
    originals: tuple[int, ...] = ()

    def block(self, rows: list[int], cols: list[int]) -> SystemJacobian:
        """The diagonal block on ``rows`` x ``cols`` (positions in this matrix)."""
        return SystemJacobian(
            rows=tuple(self.rows[i] for i in rows),
            columns=tuple(self.columns[j] for j in cols),
            matrix=self.matrix[rows, cols],
            orders=tuple(self.orders[i] for i in rows),
            originals=tuple(self.originals[i] for i in rows),
        )


def system_jacobian(reduced: ReducedModel) -> SystemJacobian:
    """The system Jacobian of a reduced model (Pryce 2001, eq. 2.4)."""
    table = SymbolTable(reduced.flat)
    rows = []
    for i in range(len(reduced.differentiations)):
        e = i
        while reduced.derivative_of[e] >= 0:
            e = reduced.derivative_of[e]
        rows.append(e)
    columns = tuple(sorted((v, h) for v, h in reduced.highest.items()))
    residuals = ca.vertcat(*[reduced.equations[e].residual for e in rows])
    x = ca.vertcat(*[table.symbol(n) for n in columns]) if columns else ca.SX(0, 1)
    return SystemJacobian(
        rows=tuple(rows),
        columns=columns,
        matrix=ca.jacobian(residuals, x),
        orders=tuple(reduced.differentiations),
        originals=tuple(range(len(rows))),
    )


def convert_cancellations(
    flat: FlatModel, *, t0: float = 0.0, max_conversions: int = MAX_CONVERSIONS
) -> tuple[ReducedModel, tuple[Cancellation, ...]]:
    """Pantelides, checked numerically, with linear-combination conversions.

    Parameters
    ----------
    flat:
        The structurally checked flat model (pass 3).
    t0:
        Start time (where known signals are evaluated for the sample points).
    max_conversions:
        How many cancellations to remove at most; each conversion lowers the number of
        differentiations the structure asks for, so a regular model needs few.

    Returns
    -------
    The reduced model of the converted system and the conversions applied (empty for a
    model without cancellations: then the result is exactly :func:`reduce_index`'s).

    Raises
    ------
    StructuralError
        The system Jacobian is singular at every sample point and no conversion removes
        it, or ``max_conversions`` were not enough.
    """
    done: list[Cancellation] = []
    while True:
        reduced = reduce_index(flat)
        sj = system_jacobian(reduced)
        if not sj.rows or len(sj.rows) != len(sj.columns):
            return reduced, tuple(done)
        base = start_point(reduced, t0)
        sampled = random_points(reduced, base, n=SAMPLES)
        finite = [
            (m, p)
            for m, p in zip(evaluate(sj.matrix, sampled, "system_jacobian"), sampled)
            if np.all(np.isfinite(m))
        ]
        finite = finite[:4]
        if len(finite) < 2:
            return reduced, tuple(done)  # no finite sample: left to the run-time checks
        values, points = [m for m, _ in finite], [p for _, p in finite]
        scale = node_scale(reduced, sj.columns)
        # det J is the product of the determinants of its BLT diagonal blocks: check each
        # block (small and cheap; TNP's block version converts a singular block).
        singular = None
        for rows, cols in _diagonal_blocks(sj):
            if len(rows) == 1 and any(m[rows[0], cols[0]] != 0.0 for m in values):
                continue  # a scalar block is singular only where its entry is zero
            sub = [m[np.ix_(rows, cols)] for m in values]
            if _rank(sub[0], scale[cols]) == len(rows):
                continue  # regular at one point: not identically singular
            ranks = [_rank(m, scale[cols]) for m in sub]
            usable = [(m, p) for m, p, r in zip(sub, points, ranks) if r is not None]
            if len(usable) >= 2 and not any(r == len(rows) for r in ranks):
                singular = (sj.block(rows, cols), usable)
                break
        if singular is None:
            return reduced, tuple(done)  # regular somewhere (or not measurable)
        sj = singular[0]
        values, points = [m for m, _ in singular[1]], [p for _, p in singular[1]]
        if len(done) >= max_conversions:
            raise StructuralError(
                f"the model still has a cancellation after {len(done)} conversions "
                "(convert_cancellations(max_conversions=...) raises the limit):\n"
                + "\n".join(f"  - {c.message}" for c in done),
                equations=tuple(reduced.equations[e].description for e in sj.rows),
            )
        try:
            flat, conversion = _convert(reduced, sj, values, points)
        except (np.linalg.LinAlgError, RuntimeError, ValueError, IndexError):
            # The symbolic null vector could not be formed: say what was found.
            raise _unconvertible(reduced, sj, list(range(len(sj.rows)))) from None
        done.append(conversion)


def _convert(
    reduced: ReducedModel,
    sj: SystemJacobian,
    values: list[np.ndarray],
    points: list[dict[str, float]],
) -> tuple[FlatModel, Cancellation]:
    flat = reduced.flat
    table = SymbolTable(flat)
    scale = node_scale(reduced, sj.columns)
    u = _constant_null_vector(values, scale)
    if u is None:
        found = _symbolic_null_vector(sj, values, scale, declared_ranges(flat))
        if found is None:
            raise _unconvertible(reduced, sj, list(range(len(sj.rows))), weights=True)
        coefficients, support = found
    else:
        support = [i for i in range(len(sj.rows)) if u[i] != 0.0]
        coefficients = [ca.SX(float(u[i])) for i in support]
    c = min(sj.orders[i] for i in support)
    ties = [i for i in support if sj.orders[i] == c]
    # The replaced equation keeps a constant, non-zero coefficient (equivalence).
    weight = {i: _constant(coefficients[support.index(i)]) for i in ties}
    constant_ties = [i for i in ties if weight[i] != 0.0]
    if not constant_ties:
        raise _unconvertible(reduced, sj, support)
    l_row = max(constant_ties, key=lambda i: abs(weight[i]))

    derived = []
    terms = []
    for i, coef in zip(support, coefficients):
        residual = flat.equations[sj.originals[i]].residual
        for _ in range(sj.orders[i] - c):
            residual = table.time_derivative(residual, flat.time)
        derived.append(coef * residual)
        terms.append(_term(coef, sj.orders[i] - c, flat.equations[sj.originals[i]].description))
    combination = ca.SX(0)
    for part in derived:
        combination = combination + part
    # Remove every node whose coefficient vanishes identically (the cancelled ones).
    cancelled: list[str] = []
    depends: set[tuple[str, float]] = set()
    for node in sorted(table.nodes_in(combination)):
        sym = table.symbol(node)
        grads = evaluate(ca.jacobian(combination, sym), points, "cancelled")
        size = max(
            (
                float(np.max(np.abs(g)))
                for part in derived
                for g in evaluate(ca.jacobian(part, sym), points, "part")
                if np.all(np.isfinite(g))
            ),
            default=0.0,
        )
        if all(np.all(np.isfinite(g)) and np.max(np.abs(g)) <= 1e-10 * size for g in grads):
            grad = ca.jacobian(combination, sym)
            moved = evaluate(grad, _other_parameters(flat, points), "cancelled_elsewhere")
            if not all(np.all(np.abs(g) <= 1e-10 * max(size, 1e-300)) for g in moved):
                # It cancels only for the build's parameter values (k = 1 in x2' = -x1 - k u).
                used = {x.name() for x in ca.symvar(grad)} | {
                    x.name()
                    for i in support
                    for x in ca.symvar(flat.equations[sj.originals[i]].residual)
                }
                depends.update(
                    (pi.name, pi.value)
                    for pi, ps in zip(flat.parameters, flat.parameter_symbols)
                    if ps.name() in used
                )
            combination = ca.substitute(combination, sym, ca.SX(0))
            if node in sj.columns:
                cancelled.append(flat.node_name(node))
    combination = ca.simplify(combination)
    if not cancelled:
        raise _unconvertible(reduced, sj, support)
    l_row = sj.originals[l_row]  # (a position in the block: the original equation)
    old = flat.equations[l_row]
    label = " + ".join(terms)
    new = EquationInfo(combination, label, old.component, l_row, 0)
    equations = list(flat.equations)
    equations[l_row] = new
    converted = replace(flat, symbols=table.frozen(), equations=tuple(equations))
    return converted, Cancellation(old.description, label, tuple(cancelled), tuple(sorted(depends)))


def _other_parameters(flat: FlatModel, points: list[dict[str, float]]) -> list[dict[str, float]]:
    """The sample points with every parameter moved by up to 30 % (and 0.1 absolute)."""
    rng = np.random.default_rng(1988)
    out = []
    for point in points:
        moved = dict(point)
        for ps in flat.parameter_symbols:
            v = point.get(ps.name(), 0.0)
            moved[ps.name()] = v * (1 + 0.3 * rng.uniform(-1, 1)) + 0.1 * rng.uniform(-1, 1)
        out.append(moved)
    return out


def _constant_null_vector(values: list[np.ndarray], scale: np.ndarray) -> np.ndarray | None:
    """A left null vector that is the same at every sample point, or None."""
    vectors = []
    for m in values:
        _, left, _ = numerical_rank(m, scale)
        if left.shape[1] == 0:
            return None
        # A canonical basis vector: pivot on the largest entries of the first point.
        vectors.append(left)
    first = vectors[0]
    k = first.shape[1]
    if any(v.shape[1] != k for v in vectors):
        return None  # the nullity changes between points (switches): not a constant vector
    # Rows on which the null space is independent (column-pivoted QR of its transpose).
    _, _, piv = scipy.linalg.qr(first.T, pivoting=True, mode="economic")
    pivots = sorted(int(i) for i in piv[:k])
    canon = []
    for basis in vectors:
        block = basis[pivots, :]
        if abs(np.linalg.det(block)) < 1e-14:
            return None
        canon.append((basis @ np.linalg.solve(block, np.eye(k)))[:, 0])
    # Compare and threshold each entry by its row's size (an equation multiplied by
    # 1e12 has a null-vector entry 1e-12 times smaller, and it counts as much).
    size = np.max(np.abs(values[0]) * scale, axis=1)
    size[~(size > 0)] = 1.0
    weighted = [v * size for v in canon]
    ref = weighted[0]
    if any(np.max(np.abs(v - ref)) > 1e-7 * np.max(np.abs(ref)) for v in weighted[1:]):
        return None
    out = canon[0] / canon[0][np.argmax(np.abs(ref))]
    out[np.abs(ref) < 1e-9 * np.max(np.abs(ref))] = 0.0
    return np.array([_snap(x) for x in out])


def _snap(x: float) -> float:
    """A coefficient that is a simple fraction to 1e-10 is taken exactly."""
    f = Fraction(x).limit_denominator(1000)
    return float(f) if abs(float(f) - x) <= 1e-10 * abs(x) else x


def _symbolic_null_vector(
    sj: SystemJacobian,
    values: list[np.ndarray],
    scale: np.ndarray,
    ranges: Mapping[str, Interval],
) -> tuple[list[ca.SX], list[int]] | None:
    """``u`` with ``u^T J = 0`` solved symbolically on the support found numerically,
    with ``u_lead = 1``; None if every choice of the lead row gives weights that may
    divide by zero within the declared ranges (the conversion would then hold only
    where they do not)."""
    _, left, _ = numerical_rank(values[0], scale)
    size = np.max(np.abs(values[0]) * scale, axis=1)
    size[~(size > 0)] = 1.0
    w = left[:, 0] * size  # each entry weighted by its row's size
    support = [i for i in range(len(w)) if abs(w[i]) > 1e-9 * np.max(np.abs(w))]
    c = min(sj.orders[i] for i in support)
    leads = sorted((i for i in support if sj.orders[i] == c), key=lambda i: -abs(w[i]))
    for lead in leads:
        rest = [i for i in support if i != lead]
        if not rest:
            return [ca.SX(1.0)], [lead]
        # Columns on which the other rows are independent (column-pivoted QR).
        j_rest = values[0][rest, :] * scale
        _, _, piv = scipy.linalg.qr(j_rest, pivoting=True, mode="economic")
        cols = sorted(int(j) for j in piv[: len(rest)])
        a = sj.matrix[rest, cols]
        b = sj.matrix[lead, cols]
        ur = ca.simplify(ca.solve(a.T, -b.T))
        if all(divisions_safe(ur[k], ranges) for k in range(len(rest))):
            coefficients = [ca.SX(1.0) if i == lead else ur[rest.index(i)] for i in support]
            return coefficients, support
    return None


def _diagonal_blocks(sj: SystemJacobian) -> list[tuple[list[int], list[int]]]:
    """Rows and columns of the diagonal blocks of the system Jacobian's BLT form."""
    sp = sj.matrix.sparsity()
    rows, cols = sp.get_triplet()
    incidence: list[set[int]] = [set() for _ in range(len(sj.rows))]
    for r, c in zip(rows, cols):
        incidence[r].add(c)
    try:
        return block_triangular(incidence, len(sj.columns))
    except ValueError:  # structurally singular: checked as one block
        return [(list(range(len(sj.rows))), list(range(len(sj.columns))))]


def _rank(matrix: np.ndarray, scale: np.ndarray) -> int | None:
    """Numerical rank, or None where the scaled matrix overflows."""
    try:
        return numerical_rank(matrix, scale)[0]
    except (FloatingPointError, np.linalg.LinAlgError):
        return None


def _constant(coef: ca.SX) -> float:
    return float(ca.evalf(coef)) if coef.is_constant() else 0.0


def _term(coef: ca.SX, order: int, description: str) -> str:
    c = str(float(ca.evalf(coef))) if coef.is_constant() else f"({ca.simplify(coef)})"
    c = c[:-2] if c.endswith(".0") else c
    head = "" if c == "1" else ("-" if c == "-1" else f"{c}*")
    der = "" if order == 0 else ("d/dt " if order == 1 else f"d^{order}/dt^{order} ")
    return f"{head}{der}[{description}]"


def _unconvertible(
    reduced: ReducedModel, sj: SystemJacobian, support: list[int], weights: bool = False
) -> StructuralError:
    flat = reduced.flat
    eqs = tuple(reduced.equations[sj.rows[i]].description for i in support)
    return StructuralError(
        "the highest derivatives of these equations are linearly dependent for every value "
        "of the variables (a cancellation), and no linear combination removes it"
        + (
            " with weights that stay finite within the declared min/max of the variables"
            if weights
            else ""
        )
        + ":\n"
        + "\n".join(f"  - {e}" for e in eqs)
        + "\nRewrite one of them without the dependent part (e.g. replace it by a "
        "combination in which the highest derivatives cancel).",
        equations=eqs,
        variables=tuple(flat.node_name(n) for n in sj.columns),
    )
