"""What a run can say about the model at a point: near-singular solves, unstable zero
dynamics, declared limits broken. Used in failure messages and warnings."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.compiler.sampling import numerical_rank
from backsim.formatting import with_unit
from backsim.simulate.errors import InverseUnstableError

__all__ = [
    "Point",
    "health",
    "diagnosis",
    "zero_dynamics",
    "limits_broken",
    "lost_influence",
    "row_sizes",
    "switched_off",
    "START_RANK_TOL",
    "RUN_RANK_TOL",
]

#: The system Jacobian counts as singular at the start below this relative singular
#: value (rows and columns scaled), and at a failure of the run below the second (the
#: integrator gives up before the matrix is exactly singular).
START_RANK_TOL = 1e-10
RUN_RANK_TOL = 1e-6


@dataclass(frozen=True)
class Point:
    """A point of a run: time [s], scaled states and tearing variables, the parameter
    vector (parameters, segment time, modes) and the mode values."""

    t: float
    x: np.ndarray
    z: np.ndarray
    p_all: np.ndarray
    modes: np.ndarray


def health(compiled: CompiledModel, point: Point) -> dict[str, float]:
    """Size of every coefficient or loop Jacobian that could vanish, at ``point``."""
    c = compiled
    out: dict[str, float] = {}
    with np.errstate(all="ignore"):
        if c.health_labels:
            vals = np.asarray(
                c.health(point.t, point.x * c.x_scale, point.z * c.z_scale, point.p_all)
            ).ravel()
            out.update(zip(c.health_labels, np.abs(vals)))
        if c.torn_blocks:
            gz = np.asarray(c.linearization(point.t, point.x, point.z, point.p_all)[3])
            for label, rows, cols in c.torn_blocks:
                sub = gz[np.ix_(rows, cols)]
                ok = np.all(np.isfinite(sub))
                out[label] = float(np.min(np.linalg.svd(sub, compute_uv=False))) if ok else 0.0
    return out


def diagnosis(
    compiled: CompiledModel,
    point: Point,
    reference: Mapping[str, float],
    threshold: float = 1e-3,
) -> str:
    """The part of the model closest to singular at ``point``, in words ("" if nothing
    has fallen below ``threshold`` times its size in ``reference``, the start)."""
    try:
        now = health(compiled, point)
    except (RuntimeError, ValueError, np.linalg.LinAlgError):
        return ""  # a diagnosis must never hide the original error
    worst, ratio = None, np.inf
    for label, value in now.items():
        ref = reference.get(label, 0.0)
        # A coefficient that was zero at the start already did not *become* singular.
        r = value / ref if ref > 0 else np.inf
        if not np.isfinite(value):
            r = 0.0
        if r < ratio:
            worst, ratio = label, r
    if worst is None or ratio > threshold:
        return ""
    flat = compiled.sorted.model.flat
    off = [m.text for m, on in zip(flat.modes, point.modes) if not on]
    size = f"size {now[worst]:.3g}, {reference.get(worst, float('nan')):.3g} at the start"
    if ratio <= 1e-3:
        flat = compiled.sorted.model.flat
        known = flat.known_index
        backward = any(
            v.causality == "input" and i not in known for i, v in enumerate(flat.variables)
        )
        subject = "The inverse ceases to exist there" if backward else "The model is singular there"
        text = f" {subject}: {worst} has become singular ({size})."
    else:
        text = f" Closest to singular there: {worst} ({size})."
    if off:
        text += f" Switched off at that time: {', '.join(off)}."
    return text


def zero_dynamics(
    compiled: CompiledModel, point: Point, info: Mapping[str, object], initial: bool
) -> str:
    """Check the eigenvalues of the linearized internal dynamics at ``point``.

    Returns "" if they are stable, else the warning text; at the start (``initial``)
    an unstable inverse raises :class:`InverseUnstableError` instead.
    """
    c = compiled
    n = c.n_model_states
    if n == 0:
        return ""
    with np.errstate(all="ignore"):
        fx, fz, gx, gz = (
            np.asarray(a) for a in c.linearization(point.t, point.x, point.z, point.p_all)
        )
        if gz.size:
            try:
                a = fx - fz @ np.linalg.solve(gz, gx)
            except np.linalg.LinAlgError:
                return ""  # a singular loop is reported where it fails, not here
        else:
            a = fx
        a = a[:n, :n]
        if not np.all(np.isfinite(a)):
            return ""
        eig, vec = np.linalg.eig(a)
    bad = [k for k, lam in enumerate(eig) if lam.real > 1e-6 * max(1.0, abs(lam))]
    if not bad:
        return ""
    k = max(bad, key=lambda j: eig[j].real)
    weights = np.abs(vec[:, k])
    involved = [c.state_names[j] for j in np.argsort(-weights)[:3] if weights[j] > 1e-3]
    lams = ", ".join(f"{eig[j].real:+.4g}{eig[j].imag:+.4g}j" for j in bad)
    prescribed = ", ".join(info.get("prescribed_outputs", ())) or "the outputs"  # type: ignore[arg-type]
    freed = ", ".join(info.get("freed_inputs", ())) or "the freed inputs"  # type: ignore[arg-type]
    msg = (
        f"the inverse model is unstable at t = {point.t:g} s: its internal (zero) "
        f"dynamics have the eigenvalue(s) {lams} 1/s, mainly in {', '.join(involved)}. "
        f"The system is non-minimum phase from {freed} to {prescribed}, so the backward "
        "result would diverge. Prescribe another output, add the missing dynamics, or "
        "run with check_stability=False to see the divergence."
    )
    if initial:
        raise InverseUnstableError(msg, time=point.t)
    return msg


def limits_broken(
    compiled: CompiledModel, values: np.ndarray, parameters: Mapping[str, float]
) -> str:
    """Declared limits broken by ``values`` (all outputs at one point), in words: often
    why an inverse failed (a drive that cannot deliver the duty cycle)."""
    flat = compiled.sorted.model.flat
    index = {n: i for i, n in enumerate(compiled.output_names)}
    broken = []
    for info in (*flat.variables, *(a.info for a in flat.aliases)):
        i = index.get(info.name)
        if i is None:
            continue
        value = float(values[i])
        for bound, side in ((info.min, "below its minimum"), (info.max, "above its maximum")):
            limit = parameters.get(bound) if isinstance(bound, str) else bound
            if limit is None:
                continue
            if (value < limit) if side.startswith("below") else (value > limit):
                broken.append(
                    f"{info.name} = {with_unit(f'{value:.4g}', info.unit)} is {side} {limit:.4g}"
                )
    if not broken:
        return ""
    return (
        " At that time the model is beyond its declared limits: "
        + "; ".join(broken[:6])
        + ". The drive probably cannot deliver the duty cycle there."
    )


def row_sizes(
    compiled: CompiledModel, w: np.ndarray, p_all: np.ndarray, t: float, xs: np.ndarray
) -> np.ndarray | None:
    """Largest scaled entry of each row of the system Jacobian at a point (the start)."""
    c = compiled
    if not c.invertibility_columns:
        return None
    with np.errstate(all="ignore"):
        jac = np.asarray(c.invertibility(np.nan_to_num(w), p_all, t, xs)[0], dtype=float)
    if not np.all(np.isfinite(jac)) or jac.shape[0] != jac.shape[1]:
        return None
    return np.max(np.abs(jac * c.invertibility_scale), axis=1)


def switched_off(compiled: CompiledModel, modes: np.ndarray) -> str:
    """ " Switched off at that time: ..." for the switches that are off ("" if none)."""
    flat = compiled.sorted.model.flat
    off = [m.text for m, on in zip(flat.modes, modes) if not on]
    return f" Switched off at that time: {', '.join(off)}." if off else ""


def lost_influence(
    compiled: CompiledModel,
    w: np.ndarray,
    p_all: np.ndarray,
    t: float,
    xs: np.ndarray,
    tol: float = START_RANK_TOL,
    reference: np.ndarray | None = None,
) -> str:
    """Say which input loses its influence on which output where the system Jacobian of
    the highest derivatives (Pryce 2001) is singular at the point ``w`` (all nodes in
    ``compiled.init_nodes`` order); "" where it is regular.

    E.g. "u has no effect on der(y) at t = 0 s, where y = 0: the inverse does not exist
    there". ``reference``: the row sizes at the start (:func:`row_sizes`), so that a row
    that shrinks along the run counts; by default each row is scaled by its own largest
    entry. The columns of the right null vector are the highest derivatives (or freed
    inputs) left undetermined, the rows of the left null vector the equations (and the
    prescribed output derivatives in them) that lose them.
    """
    c = compiled
    if not c.invertibility_columns:
        return ""
    with np.errstate(all="ignore"):
        jac, used = c.invertibility(np.nan_to_num(w), p_all, t, xs)
        jac, used = np.asarray(jac, dtype=float), np.asarray(used, dtype=float).ravel()
    if not np.all(np.isfinite(jac)) or jac.shape[0] != jac.shape[1]:
        return ""
    try:
        rank, left, right = numerical_rank(jac, c.invertibility_scale, tol, reference)
    except (FloatingPointError, np.linalg.LinAlgError, ValueError):
        return ""
    if rank == jac.shape[0]:
        return ""
    v = np.abs(right[:, 0] / c.invertibility_scale)
    row_size = np.max(np.abs(jac * c.invertibility_scale), axis=1)
    if reference is not None:
        row_size = np.array(reference, dtype=float)
    row_size[~(row_size > 0)] = 1.0
    u = np.abs(left[:, 0] * row_size)
    cols = [j for j in np.argsort(-v) if v[j] > 1e-6 * np.max(v)]
    rows = [i for i in np.argsort(-u) if u[i] > 1e-6 * np.max(u)]
    lost = [c.invertibility_columns[j] for j in cols]
    outputs = sorted({o for i in rows for o in c.invertibility_outputs[i]})
    depends = sorted({k for i in rows for k in c.invertibility_uses[i]})
    where = ", ".join(f"{c.invertibility_used[k]} = {used[k]:.6g}" for k in depends[:6])
    where = f", where {where}" if where else ""
    if outputs:
        return (
            f"{' and '.join(lost)} {'has' if len(lost) == 1 else 'have'} no effect on "
            f"{', '.join(outputs)} at t = {t:.6g} s{where}: the inverse "
            f"{'does not exist' if reference is None else 'ceases to exist'} "
            "there (the system for the highest derivatives is singular). Prescribe a "
            "motion that avoids this point (e.g. another start value or a later start of "
            "the motion) or another output."
        )
    eqs = "\n".join(f"  - {c.invertibility_rows[i]}" for i in rows[:6])
    return (
        f"{', '.join(lost)} cannot be determined at t = {t:.6g} s{where}: the system for "
        "the highest derivatives is singular there (a singular point of the model), in "
        f"these equations:\n{eqs}"
    )
