"""Consistent initialization, block by block along the BLT of the initial problem.

Each torn block is solved by a damped Newton method on its tearing variables, starting
from the start values; explicit blocks are evaluated directly. A failing block is
reported with its equations, its unknowns and their last values.
"""

from __future__ import annotations

import itertools

import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.simulate.diagnostics import lost_influence
from backsim.simulate.errors import InitializationError, NotInvertibleError

__all__ = ["initial_point", "consistent_start", "check_invertible"]

#: The mode search at the start tries every setting of up to this many switches.
MAX_EXHAUSTIVE_MODES = 6


def initial_point(
    compiled: CompiledModel,
    params: np.ndarray,
    t0: float,
    xs0: np.ndarray,
    x_start: np.ndarray,
    guess: np.ndarray,
    t_seg: float,
    tol: float = 1e-10,
    max_iter: int = 100,
    blocks: tuple | None = None,
) -> np.ndarray:
    """Values of all nodes at ``t0`` (in ``compiled.init_nodes`` order).

    ``blocks`` defaults to the initialization problem; pass ``compiled.reinit_blocks`` to
    restart consistently after a discontinuity with every state held at ``x_start``.
    """
    # Overflow in a trial step is handled by the line search, not a numpy warning.
    with np.errstate(all="ignore"):
        return _solve_blocks(compiled, params, t0, xs0, x_start, guess, tol, max_iter, blocks)


def _solve_blocks(compiled, params, t0, xs0, x_start, guess, tol, max_iter, blocks):  # type: ignore[no-untyped-def]
    w = np.array(guess, dtype=float)
    p_all = params  # parameters, t_seg and modes
    for block in compiled.init_blocks if blocks is None else blocks:
        if not block.tears:
            _, _, vals = block.function(np.zeros(0), w, p_all, t0, xs0, x_start)
            vals = np.asarray(vals).ravel()
            if not np.all(np.isfinite(vals)):
                bad = [n for n, v in zip(block.names, vals) if not np.isfinite(v)]
                _refuse_if_singular(compiled, w, p_all, t0, xs0)
                raise InitializationError(
                    f"initialization failed at t = {t0:g} s: {', '.join(bad)} cannot be "
                    "computed (division by zero or a function outside its domain) from:\n"
                    + "\n".join(f"  - {d}" for d in block.description),
                    time=t0,
                )
            w[list(block.targets)] = vals
            continue
        idx = list(block.tears)
        z = w[idx].copy()
        scale = np.asarray(block.nominal)
        ok = False
        norm_start: float | None = None  # residual when the Jacobian was first singular
        r = np.asarray(block.function(z, w, p_all, t0, xs0, x_start)[0]).ravel()
        for _ in range(max_iter):
            r, jac, _ = block.function(z, w, p_all, t0, xs0, x_start)
            r = np.asarray(r).ravel()
            jac = np.asarray(jac)
            if not np.all(np.isfinite(r)):
                break
            try:
                step, _, rank, _ = np.linalg.lstsq(jac, -r, rcond=None)
            except np.linalg.LinAlgError:
                break
            if rank < len(z) and norm_start is None:
                norm_start = max(np.linalg.norm(r), 1e-300)
            norm0 = np.linalg.norm(r)
            lam = 1.0
            while lam > 1e-6:
                zn = z + lam * step
                rn = np.asarray(block.function(zn, w, p_all, t0, xs0, x_start)[0]).ravel()
                if np.all(np.isfinite(rn)) and np.linalg.norm(rn) <= (1 - 1e-4 * lam) * norm0:
                    break
                lam *= 0.5
            z = zn
            if np.all(np.abs(lam * step) <= tol * (np.abs(z) + scale)):
                rn = np.asarray(block.function(z, w, p_all, t0, xs0, x_start)[0])
                # A singular block stalls at a least-squares point: converged only if
                # the residual is gone, not merely the step.
                stalled = norm_start is not None and np.linalg.norm(rn) > 1e-8 * norm_start
                if np.all(np.isfinite(rn)) and not stalled:
                    ok = True
                break
        if not ok:
            _refuse_if_singular(compiled, w, p_all, t0, xs0)
            last = _block_values(block, w, z)
            values = ", ".join(f"{n} = {v:.6g}" for n, v in zip(block.names, last))
            raise InitializationError(
                f"initialization failed at t = {t0:g} s in a block of {len(block.names)} "
                f"equations (Newton did not converge; residual {np.linalg.norm(r):.3g}):\n"
                + "\n".join(f"  - {d}" for d in block.description)
                + f"\n  unknowns and last values: {values}\n"
                "  Give better start values for these unknowns, or check the equations.",
                time=t0,
            )
        w[idx] = z
        _, _, vals = block.function(z, w, p_all, t0, xs0, x_start)
        if block.targets:
            w[list(block.targets)] = np.asarray(vals).ravel()
    return w


def _refuse_if_singular(
    compiled: CompiledModel, w: np.ndarray, p_all: np.ndarray, t0: float, xs0: np.ndarray
) -> None:
    """A failed block at a point where no inverse exists: say that, not the block.

    (With switches, a failed block may only mean a wrong setting: the mode search of
    :func:`consistent_start` goes on, and the start is checked once it succeeds.)
    """
    if compiled.sorted.model.flat.modes:
        return
    text = lost_influence(compiled, w, p_all, t0, xs0)
    if text:
        raise NotInvertibleError(f"{_subject(compiled)} cannot start: {text}", time=t0)


def _subject(compiled: CompiledModel) -> str:
    """ "the inverse" for a backward model (some freed input), else "the model"."""
    flat = compiled.sorted.model.flat
    known = flat.known_index
    freed = any(v.causality == "input" and i not in known for i, v in enumerate(flat.variables))
    return "the inverse" if freed else "the model"


def check_invertible(
    compiled: CompiledModel, w: np.ndarray, p_all: np.ndarray, t0: float, xs0: np.ndarray
) -> None:
    """Refuse a consistent start at which the system Jacobian is singular.

    Not where it is singular only because a switch is off (a valve in its dead band at
    rest needs no flow): the run starts, and stops with a message if the switch stays
    off when the motion needs it.
    """
    text = lost_influence(compiled, w, p_all, t0, xs0)
    if text:
        on = np.array(p_all, dtype=float)
        on[compiled.n_parameters + 1 :] = 1.0
        if len(on) > compiled.n_parameters + 1 and not lost_influence(compiled, w, on, t0, xs0):
            return
        raise NotInvertibleError(f"{_subject(compiled)} cannot start: {text}", time=t0)


def consistent_start(
    compiled: CompiledModel,
    parameters: np.ndarray,
    t0: float,
    t_seg: float,
    xs0: np.ndarray,
    x_start: np.ndarray,
    blocks: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Initial point and modes that agree (an event iteration at the start).

    Returns ``(w, modes)``: the values of all nodes (``compiled.init_nodes`` order) and
    the mode values. The modes follow the switching functions of the last solution; if
    that cycles or a setting has no solution, the other settings are tried, nearest
    first (all of them for up to :data:`MAX_EXHAUSTIVE_MODES` switches). ``blocks``:
    the initial problem's blocks (default ``compiled.init_blocks``; compiled copies).
    """
    flat = compiled.sorted.model.flat
    guess = compiled.init_guess.copy()

    def p_all(modes: tuple[float, ...]) -> np.ndarray:
        return np.concatenate([parameters, [t_seg], modes])

    def modes_at(w: np.ndarray, modes: tuple[float, ...]) -> tuple[float, ...]:
        g = np.asarray(compiled.init_switching(w, p_all(modes), t0, xs0)).ravel()
        return tuple((g >= 0).astype(float))

    n = len(flat.modes)
    current = modes_at(guess, (0.0,) * n)
    tried: set[tuple[float, ...]] = set()
    failure: Exception | None = None
    exhaustive = n <= MAX_EXHAUSTIVE_MODES
    for _ in range(20 + (2**n if exhaustive else 0)):
        tried.add(current)
        try:
            w = initial_point(
                compiled, p_all(current), t0, xs0, x_start, guess, t_seg, blocks=blocks
            )
        except InitializationError as err:
            failure, nxt = err, None
        else:
            nxt = modes_at(w, current)
            if nxt == current:
                return w, np.array(current)
        if nxt is not None and nxt not in tried:
            current = nxt
            continue
        others = [m for m in itertools.product((0.0, 1.0), repeat=n) if m not in tried]
        if not exhaustive or not others:
            break
        current = min(others, key=lambda m: sum(a != b for a, b in zip(m, current)))
    if n == 0 and failure is not None:
        raise failure
    raise InitializationError(
        "no consistent initial point: for every setting of the switches "
        f"({', '.join(m.text for m in flat.modes)}) either the initial problem has no "
        "solution or its solution contradicts the setting. Give start values on the "
        "intended side of each switch." + (f" Last failure: {failure}" if failure else ""),
        time=t0,
    )


def _block_values(block, w, z):  # type: ignore[no-untyped-def]
    out = w.copy()
    out[list(block.tears)] = z
    return [out[i] for i in list(block.tears) + list(block.targets)]
