"""Linearization of a built model, forward or backward: A, B, C, D as a state-space model.

:func:`linearize` takes a model (or its simulator), the inputs and outputs by name and
an operating point: a time of a result (along the trajectory) or constant input values
(the steady state, :mod:`.operating_point`). It returns a :class:`Linearization`: the
matrices as numpy arrays with the names and units of the states, inputs and outputs,
and the python-control ``StateSpace`` (:attr:`Linearization.system`).

The matrices are exact: CasADi's derivatives of the compiler's own expressions, no
finite differences. The code generator (:mod:`backsim.compiler.codegen`) leaves the
index-1 DAE open in the known signals (:mod:`.open_model`)::

    x' = f(t, x, z, p, k),    0 = g(t, x, z, p, k),    w = h(t, x, z, p, k)

with ``x`` the model's states, ``z`` the tearing variables (the algebraic unknowns it
did not solve explicitly; all others are already eliminated, substituted in), ``k`` the
known signals' values and ``w`` every other variable. An input is the *reference* ``r``
of a known signal (:mod:`.reference`): its value for a signal without states, the
signal a filter smooths for a filter, whose states ``xs`` then are states too::

    xs' = a(t, xs, r),    k = d(t, xs, r)

With ``X = (x, xs)`` and ``u = r`` the system is ``F(X', X, z, u) = 0``, ``F = (X' -
phi(X, z, u), gamma(X, z, u))``, ``phi = (f, a)``, ``gamma = g``. Its linearization
``F_X' dX' + F_X dX + F_z dz + F_u du = 0`` has ``F_X' = [I; 0]``; the algebraic part
is solvable, ``gamma_z`` regular (index 1), so ``dz = -gamma_z^-1 (gamma_X dX +
gamma_u du)``, and the Schur complement of ``gamma_z`` gives the linearization of a
semi-explicit index-1 DAE (e.g. Kunkel and Mehrmann, Differential-Algebraic Equations,
2006; Brenan, Campbell and Petzold, Numerical Solution of Initial-Value Problems in
Differential-Algebraic Equations, 1996)::

    A = phi_X - phi_z gamma_z^-1 gamma_X        B = phi_u - phi_z gamma_z^-1 gamma_u
    C = h_X - h_z gamma_z^-1 gamma_X            D = h_u - h_z gamma_z^-1 gamma_u

where each derivative through ``k`` is taken by the chain rule: ``phi_X = (f_x, f_k d_xs;
0, a_xs)``, ``phi_u = (f_k d_r; a_r)``, and so on. The states of the other known
signals are left out: they do not depend on the model or the inputs (they are not
controllable from ``u``), so the input-output behaviour is the same without them.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from backsim.compiler import Compilation, compile_model
from backsim.compiler.errors import internal_error_text, raised_outside
from backsim.model.model import Model
from backsim.simulate.errors import LinearizationError
from backsim.simulate.inputs import Amount, in_unit, seconds
from backsim.simulate.open_model import OpenModel, OpenSignal
from backsim.simulate.operating_point import (
    SINGULAR,
    OperatingPoint,
    on_result,
    row_sizes,
    steady_state,
)
from backsim.simulate.parameters import parameter_vector
from backsim.simulate.result import Result
from backsim.simulate.simulator import Simulator

__all__ = ["Linearization", "LinearizationError", "linearize"]


@dataclass(frozen=True, eq=False)
class Linearization:
    """A linear model ``dx/dt = A dx + B du``, ``dy = C dx + D du`` of deviations from
    an operating point, in the model's units (SI).

    ``states``, ``inputs``, ``outputs``: the names (the model's states as the results
    name them, ``der(x)`` for a velocity kept as a state; an input filter's states as
    ``NAME.signal[i]``), with their units in ``state_units``, ``input_units`` and
    ``output_units`` ("" where none is declared; an input filter's states have none).
    ``x0``, ``u0``, ``y0``: the operating point; ``time`` [s] and ``where``: where it is.
    :attr:`system` is the python-control ``StateSpace`` with these names.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    state_units: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    time: float
    where: str

    @functools.cached_property
    def system(self) -> Any:
        """The ``control.StateSpace`` of ``(A, B, C, D)`` with the state, input and output
        names (python-control, imported on first use)."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )

    def unit(self, name: str) -> str:
        """The unit of a state, input or output by its name."""
        for names, units in (
            (self.states, self.state_units),
            (self.inputs, self.input_units),
            (self.outputs, self.output_units),
        ):
            if name in names:
                return units[names.index(name)]
        raise LinearizationError(
            f"{name!r} is no state, input or output of this linearization (states: "
            f"{', '.join(self.states) or 'none'}; inputs: {', '.join(self.inputs) or 'none'}; "
            f"outputs: {', '.join(self.outputs) or 'none'})"
        )

    def __repr__(self) -> str:
        return (
            f"Linearization({len(self.states)} states, inputs {', '.join(self.inputs) or 'none'}"
            f", outputs {', '.join(self.outputs) or 'none'}; {self.where})"
        )


def linearize(
    model: Model | Simulator,
    *,
    inputs: str | Sequence[str],
    outputs: str | Sequence[str],
    at: Result | Mapping[str, Amount],
    time: Amount | None = None,
    parameters: Mapping[str, Amount] | None = None,
    guess: Mapping[str, Amount] | None = None,
) -> Linearization:
    """Linearize ``model`` (a :class:`~backsim.model.Model`, compiled here, or the
    :class:`Simulator` built from it) from ``inputs`` to ``outputs`` at ``at``.

    Parameters
    ----------
    inputs:
        Variables driven by known signals (prescribed ones, or an alias of one): each
        input is the signal's reference, its value or, through a filter, what the
        filter smooths (:mod:`backsim.simulate.reference`).
    outputs:
        Any variable or derivative the model computes (``"p_A"``, ``"der(x_p)"``), its
        known signals, and aliases of these.
    at:
        A :class:`Result` of the model: linearize along it at ``time`` [s or a quantity],
        an output time of the result, with its parameters. Or ``{input: value}``: the
        steady state for these constant references (numbers in the variable's unit, or
        quantities), every input given; the other known signals as at ``time``
        (default: the start time of the build), ``parameters`` overriding the defaults,
        ``guess`` the start of the Newton iteration by state or tearing variable.

    Returns
    -------
    Linearization
        ``A``, ``B``, ``C``, ``D`` (numpy), the names and units, the operating point and
        ``.system``, the ``control.StateSpace``.

    Raises
    ------
    UnknownNameError
        An input or output the model does not have (with the closest names).
    LinearizationError
        An input that no known signal drives; a response that is not proper (the
        model needs an input's derivatives); a time that is not one of the result; no
        steady state, or one that is not unique; a singular algebraic loop there.
    """
    try:
        return _linearize(model, inputs, outputs, at, time, parameters, guess)
    except Exception as err:
        if raised_outside(err):  # never a raw numpy/CasADi traceback
            raise LinearizationError(internal_error_text(err, "the linearization")) from None
        raise


def _linearize(
    model: Model | Simulator,
    inputs: str | Sequence[str],
    outputs: str | Sequence[str],
    at: Result | Mapping[str, Amount],
    time: Amount | None,
    parameters: Mapping[str, Amount] | None,
    guess: Mapping[str, Amount] | None,
) -> Linearization:
    om = OpenModel(_compilation(model))
    in_names, out_names = _names(inputs, "inputs"), _names(outputs, "outputs")
    ins = [om.input(name) for name in in_names]
    outs = [om.value(name) for name in out_names]
    blocks = [b for b, _, _ in ins]
    if len(set(blocks)) < len(blocks):
        raise LinearizationError(
            f"inputs {', '.join(in_names)}: an input is named twice (or by two of its names)"
        )
    if isinstance(at, Result):
        if time is None:
            raise LinearizationError("linearize at=result: say at which time, time=... (s)")
        if parameters is not None or guess is not None:
            raise LinearizationError(
                "linearize at=result takes the result's parameters and values; parameters= "
                "and guess= are for a steady state (at={input: value})"
            )
        opened = {b: om.open(b) for b in blocks}
        point = on_result(om, at, seconds(time, "time"), opened)
    elif isinstance(at, Mapping):
        references: dict[int, float] = {}
        for name, value in at.items():
            block, sign, unit = om.input(str(name))
            references[block] = sign * in_unit(value, unit, f"at: {name}")
        missing = [n for n, b in zip(in_names, blocks, strict=True) if b not in references]
        if missing:
            raise LinearizationError(
                f"a steady state needs the value of every input: at={{...}} gives none for "
                f"{', '.join(missing)}"
            )
        opened = {b: om.open(b) for b in references}
        t = om.compiled.sorted.t0 if time is None else seconds(time, "time")
        p = parameter_vector(om.compiled, parameters or {})
        point = steady_state(om, opened, references, t, p, guess or {})
    else:
        raise LinearizationError(
            f"at must be a Result (with time=...) or a mapping {{input: value}} for a "
            f"steady state; got {type(at).__name__}"
        )
    return _at_point(om, point, opened, in_names, ins, out_names, outs)


def _compilation(model: object) -> Compilation:
    if isinstance(model, Simulator):
        return model.compilation
    if isinstance(model, Model):
        # The DAE does not depend on how a run would start: "start" poses an initial
        # problem for any model (a free integrator has no steady state to start from).
        return compile_model(model, init="start")
    raise LinearizationError(
        f"linearize takes a Model or the Simulator built from it (bs.build); got "
        f"{type(model).__name__}"
    )


def _names(given: str | Sequence[str], what: str) -> list[str]:
    """One name or several, as a list of strings."""
    names = [given] if isinstance(given, str) else list(given)
    if not all(isinstance(n, str) for n in names):
        raise LinearizationError(f"{what} must be names (strings); got {given!r}")
    return names


@dataclass(frozen=True, eq=False)
class _InputSignals:
    """The input signals linearized, as columns of ``X = (x, xs)`` and ``u``: the known
    values ``dk = k_x dX + k_u du`` and the filter states ``dxs' = a_x dX + a_u du``;
    the filter states' names and values, and the references' values."""

    k_x: np.ndarray
    k_u: np.ndarray
    a_x: np.ndarray
    a_u: np.ndarray
    states: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray


def _input_signals(
    om: OpenModel,
    point: OperatingPoint,
    opened: Mapping[int, OpenSignal],
    in_names: list[str],
    ins: list[tuple[int, float, str]],
) -> _InputSignals:
    """The derivatives of each input's open signal at ``point`` (``sign``: that of the
    alias the input is named by)."""
    n = om.n_states
    sizes = [opened[b].states.numel() for b, _, _ in ins]
    n_x = n + sum(sizes)
    k_x, k_u = np.zeros((om.n_known, n_x)), np.zeros((om.n_known, len(ins)))
    a_x, a_u = np.zeros((n_x - n, n_x)), np.zeros((n_x - n, len(ins)))
    states: list[str] = []
    x0, u0 = [np.zeros(0)], []
    col = n
    for j, ((b, sign, _), size) in enumerate(zip(ins, sizes, strict=True)):
        s = opened[b]
        derivatives = ca.Function(
            "signal",
            [om.t, om.p, s.states, s.reference],
            [
                ca.jacobian(s.values, s.states),
                ca.jacobian(s.values, s.reference),
                ca.jacobian(s.rhs, s.states),
                ca.jacobian(s.rhs, s.reference),
            ],
        )
        xs0, r0 = point.signals[b]
        d_x, d_r, da_x, da_r = (
            np.asarray(v, dtype=float) for v in derivatives(point.time, point.p, xs0, r0)
        )
        rows, cols = om.blocks[b].positions, slice(col, col + size)
        k_x[rows, cols] = d_x
        k_u[rows, j] = sign * d_r.ravel()
        a_x[col - n : col - n + size, cols] = da_x
        a_u[col - n : col - n + size, j] = sign * da_r.ravel()
        states += [f"{in_names[j]}.signal[{i}]" for i in range(size)]
        x0.append(xs0)
        u0.append(sign * r0)
        col += size
    return _InputSignals(
        k_x, k_u, a_x, a_u, tuple(states), np.concatenate(x0), np.array(u0, dtype=float)
    )


def _at_point(
    om: OpenModel,
    point: OperatingPoint,
    opened: Mapping[int, OpenSignal],
    in_names: list[str],
    ins: list[tuple[int, float, str]],
    out_names: list[str],
    outs: list[tuple[int, float, str]],
) -> Linearization:
    """The matrices at ``point`` (the formulas of the module docstring)."""
    f, g, w, _ = om.equations()
    values = ca.vertcat(w, om.k)  # in the order of om.value_names
    h = ca.vertcat(*[sign * values[i] for i, sign, _ in outs]) if outs else ca.SX(0, 1)
    e = ca.vertcat(f, g, h)  # rows: f (n), g (nz), h (ny)
    model_derivatives = ca.Function(
        "linearization",
        [om.t, om.x, om.z, om.p, om.k],
        [e, ca.jacobian(e, om.x), ca.jacobian(e, om.z), ca.jacobian(e, om.k)],
    )
    args = (point.time, point.x, point.z, point.p, point.known)
    e0, e_x, e_z, e_k = (np.asarray(v, dtype=float) for v in model_derivatives(*args))
    signals = _input_signals(om, point, opened, in_names, ins)
    n, nz, ny = om.n_states, len(om.tear_names), len(outs)
    n_x, n_u = signals.k_x.shape[1], len(ins)
    # The chain rule through the known values k.
    j_x = np.hstack([e_x, np.zeros((len(e0), n_x - n))]) + e_k @ signals.k_x
    j_u = e_k @ signals.k_u
    if not all(np.all(np.isfinite(m)) for m in (j_x, j_u, e_z)):
        raise LinearizationError(
            f"the model's derivatives are not finite {point.where} (a division by zero or "
            "a root of zero in its equations there); linearize at another point"
        )
    phi_x, phi_u = np.vstack([j_x[:n], signals.a_x]), np.vstack([j_u[:n], signals.a_u])
    phi_z = np.vstack([e_z[:n], np.zeros((n_x - n, nz))])
    h_x, h_u, h_z = j_x[n + nz :], j_u[n + nz :], e_z[n + nz :]
    if nz:  # the Schur complement of g_z
        solved = _solve_loops(
            om, point, e_z[n : n + nz], np.hstack([j_x[n : n + nz], j_u[n : n + nz]])
        )
        m_x, m_u = solved[:, :n_x], solved[:, n_x:]
        phi_x, phi_u = phi_x - phi_z @ m_x, phi_u - phi_z @ m_u
        h_x, h_u = h_x - h_z @ m_x, h_u - h_z @ m_u
    return Linearization(
        A=phi_x,
        B=phi_u,
        C=h_x.reshape(ny, n_x),
        D=h_u.reshape(ny, n_u),
        states=om.state_names + signals.states,
        inputs=tuple(in_names),
        outputs=tuple(out_names),
        state_units=om.state_units + ("",) * (n_x - n),
        input_units=tuple(unit for _, _, unit in ins),
        output_units=tuple(unit for _, _, unit in outs),
        x0=np.concatenate([point.x, signals.x0]),
        u0=signals.u0,
        y0=e0[n + nz :].ravel(),
        time=point.time,
        where=point.where,
    )


def _solve_loops(
    om: OpenModel, point: OperatingPoint, g_z: np.ndarray, rhs: np.ndarray
) -> np.ndarray:
    """``g_z^-1 rhs``; raises :class:`LinearizationError` naming the torn loops where
    ``g_z`` is singular (the tearing variables are not determined at the point)."""
    if np.linalg.cond(g_z / row_sizes(g_z)[:, None]) < 1 / SINGULAR:
        return np.linalg.solve(g_z, rhs)
    loops = "; ".join(label for label, _, _ in om.compiled.torn_blocks)
    raise LinearizationError(
        f"the algebraic loops of the model are singular {point.where}: {loops} do not "
        f"determine {', '.join(om.tear_names)} there, so the model has no linearization at "
        "this point (index 1 is lost); linearize at another point"
    )
