"""The numerical functions a run evaluates, built once per simulator.

The compiled model is the semi-explicit index-1 DAE (scaled states ``x``, scaled tearing
variables ``z``, see :mod:`backsim.compiler.codegen`)::

    x' = f(t, x, z, p),    0 = g(t, x, z, p)

The integrator (IDA) sees it in implicit form with ``y = (x, z)``::

    F(t, y, y') = (x' - f, g) = 0,    dF/dy + cj dF/dy' = [[cj I - f_x, -f_z], [g_x, g_z]]

The *root functions* are watched by the integrator between its steps, in this order:
the switching functions of the locked modes, the margins of the watched variables to
their limits (``value - limit`` for a lower, ``limit - value`` for an upper limit:
negative beyond it), and the time derivatives of the watched variables (their zeros are
the extremes). A watched variable is ``sign * output[index]``. Every root function is
offset by :data:`TINY` so that a function that is exactly zero over a stretch (a piston
resting on its end stop, a valve in its dead band) is not a root: SUNDIALS refuses roots
that stay at zero, and a switch at ``g == 0`` belongs to the ``g >= 0`` side anyway.

:class:`FastFunction` evaluates a CasADi function through preallocated buffers: a call
from the integrator costs a few microseconds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.compiler.errors import BuildError
from backsim.simulate.jit import JitError

__all__ = ["FastFunction", "ModelFunctions", "RootLayout"]

#: Points per call of the mapped output functions (padded at the end of a segment).
CHUNK = 128
#: Offset of every root function (far below any physical value).
TINY = 1e-300


class FastFunction:
    """A CasADi function evaluated through numpy buffers.

    Write the inputs into ``self.inputs[i]`` (flat arrays, column-major for matrices),
    call :meth:`evaluate`, read ``self.outputs[j]``.
    """

    def __init__(self, f: ca.Function):
        self.function = f
        self.inputs = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buffer, self.evaluate = f.buffer()
        # (CasADi's stubs ask for a size the wrapper takes from the buffer itself.)
        for i, a in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        for i, a in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        self._shapes = [f.size_out(i) for i in range(f.n_out())]
        # Sparse outputs (a Jacobian with structural zeros) are scattered into dense ones.
        self._scatter: list[tuple[np.ndarray, np.ndarray] | None] = []
        for i in range(f.n_out()):
            sp = f.sparsity_out(i)
            if sp.nnz() == sp.numel():
                self._scatter.append(None)
            else:
                rows, cols = sp.get_triplet()
                self._scatter.append((np.array(rows, dtype=int), np.array(cols, dtype=int)))

    def __call__(self, *args: object) -> list[np.ndarray]:
        """Evaluate like the CasADi function (dense numpy outputs)."""
        for buffer, value in zip(self.inputs, args):
            buffer[:] = np.ravel(np.asarray(value, dtype=float), order="F")
        self.evaluate()
        result = []
        for out, shape, scatter in zip(self.outputs, self._shapes, self._scatter):
            if scatter is None:
                result.append(out.reshape(shape, order="F").copy())
            else:
                dense = np.zeros(shape)
                dense[scatter] = out
                result.append(dense)
        return result


@dataclass(frozen=True)
class RootLayout:
    """Which variables the root functions watch.

    ``modes``: number of switching functions; ``bounds``: ``(output index, sign, side)``
    per limit margin, side +1 for a lower and -1 for an upper limit (the limit values
    come at run time); ``extremes``: ``(output index, sign)`` per watched variable whose
    time derivative is watched.
    """

    modes: int
    bounds: tuple[tuple[int, float, float], ...]
    extremes: tuple[tuple[int, float], ...]
    #: Determinants of small torn loops (after the switching functions): where one
    #: changes sign the loop is singular, and the run stops there to find out why.
    singular: int = 0
    #: State-selection watches (after those): where one turns negative, an alternative
    #: set of dummy derivatives has become much better conditioned.
    selection: int = 0

    @property
    def stops(self) -> int:
        """Roots that stop the integration: switching functions, singular loops, state
        selection."""
        return self.modes + self.singular + self.selection

    @property
    def size(self) -> int:
        return self.stops + len(self.bounds) + len(self.extremes)


class ModelFunctions:
    """Residual, Jacobian, root and output functions of a compiled model (CasADi,
    interpreted; :mod:`backsim.simulate.native` compiles the integrated ones)."""

    def __init__(self, compiled: CompiledModel, layout: RootLayout):
        dae = compiled.dae
        t, xt, zt, p = dae["t"], dae["x"], dae["z"], dae["p"]
        self.nx, self.nz = xt.numel(), zt.numel()
        self.np = p.numel()
        n = self.nx + self.nz
        self.layout = layout
        y = ca.vertcat(xt, zt)
        yp = ca.SX.sym("yp", n)
        cj = ca.SX.sym("cj")
        bounds = ca.SX.sym("bounds", len(layout.bounds))
        ode, alg = dae["ode"], dae["alg"]
        residual = ca.vertcat(yp[: self.nx] - ode, alg)
        jac = ca.jacobian(residual, y) + cj * ca.jacobian(residual, yp)
        x_s, z_s = ca.DM(compiled.x_scale), ca.DM(compiled.z_scale)
        outputs = compiled.outputs(t, xt * x_s, zt * z_s, p)
        switching = compiled.switching(t, xt * x_s, zt * z_s, p)
        roots = [switching]
        if layout.singular:
            roots.append(compiled.singular_watch(t, xt, zt, p))
        if layout.selection:
            roots.append(compiled.state_watch(t, xt, zt, p))
        if layout.bounds:
            values = ca.vertcat(*[s * outputs[i] for i, s, _ in layout.bounds])
            side = ca.DM([d for _, _, d in layout.bounds])
            roots.append(side * (values - bounds))
        if layout.extremes:
            values = ca.vertcat(*[s * outputs[i] for i, s in layout.extremes])
            # d/dt along the solution: IDA's y' is the derivative of its interpolant,
            # so the zeros are the extremes of the computed solution itself.
            roots.append(ca.jtimes(values, ca.vertcat(t, y), ca.vertcat(1.0, yp)))
        f_res = ca.Function("backsim_residual", [t, y, yp, p], [residual])
        f_jac = ca.Function("backsim_jacobian", [t, y, cj, p], [ca.densify(jac)])
        f_roots = ca.Function(
            "backsim_roots", [t, y, yp, p, bounds], [ca.densify(ca.vertcat(*roots)) + TINY]
        )
        #: The three functions the integrator evaluates, for code generation.
        self.integrated = [f_res, f_jac, f_roots]
        self.residual = FastFunction(f_res)
        self.jacobian = FastFunction(f_jac)
        self.roots = FastFunction(f_roots)
        #: Blocks of the initial problem and of a restart (states held); their
        #: functions are replaced by compiled ones with :meth:`use_library`.
        self.init_blocks = compiled.init_blocks
        self.reinit_blocks = compiled.reinit_blocks
        # At a restart: x' = f, and z' from 0 = g_z z' + g_x x' + g_t.
        g_t = ca.jacobian(alg, t) if self.nz else ca.SX(0, 1)
        self.rates = ca.Function(
            "backsim_rates",
            [t, y, p],
            [ode, ca.densify(ca.jacobian(alg, zt)), ca.densify(ca.jacobian(alg, xt) @ ode + g_t)],
        )
        # Outputs at many points: tearing variables re-solved exactly from the states
        # (IDA interpolates them and leaves them out of its error test), then every
        # output, CHUNK points per call.
        f_out = ca.Function("backsim_outputs", [t, xt, zt, p], [outputs])
        self._fast: dict[str, FastFunction] = {}
        self.outputs_one = f_out
        self.outputs_map = f_out.map(CHUNK)
        self.resolve_one = None
        self.resolve_map = None
        if self.nz:
            loop = ca.Function("backsim_loops", [zt, ca.vertcat(t, xt, p)], [alg])
            try:
                newton = ca.rootfinder(
                    "backsim_loops_at_outputs",
                    "fast_newton",
                    loop,
                    {"abstol": 1e-14, "abstolStep": 1e-13, "max_iter": 4, "error_on_fail": False},
                )
            except RuntimeError:
                loops = "\n".join(f"  - {label}" for label, _, _ in compiled.torn_blocks)
                raise BuildError(
                    "an algebraic loop cannot determine its unknowns for any value: its "
                    "Jacobian is structurally zero once the known signals are put in "
                    "(e.g. a coefficient that is a prescribed constant 0). The loops:\n"
                    f"{loops}\nCheck the equations of these loops and the values of the "
                    "signals that drive them.",
                    equations=tuple(label for label, _, _ in compiled.torn_blocks),
                ) from None
            self.resolve_one = newton
            self.resolve_map = newton.map(CHUNK)

    @property
    def evaluated(self) -> list[ca.Function]:
        """The output and (re)initialization functions, for code generation
        (:meth:`use_library`)."""
        out = [self.outputs_one, self.outputs_map]
        if self.resolve_one is not None and self.resolve_map is not None:
            out += [self.resolve_one, self.resolve_map]
        out += [b.function for b in (*self.init_blocks, *self.reinit_blocks)]
        return out

    def use_library(self, path: str) -> None:
        """Evaluate the output and initialization functions by their compiled code in
        the library ``path``; raises :class:`JitError` if it cannot be loaded."""
        try:
            self._load(path)
        except RuntimeError as err:  # CasADi cannot load a function from the library
            raise JitError(f"the compiled model {path} cannot be loaded: {err}") from None

    def _load(self, path: str) -> None:
        self._fast.clear()
        self.outputs_one = ca.external(self.outputs_one.name(), path)
        self.outputs_map = ca.external(self.outputs_map.name(), path)
        if self.resolve_one is not None and self.resolve_map is not None:
            self.resolve_one = ca.external(self.resolve_one.name(), path)
            self.resolve_map = ca.external(self.resolve_map.name(), path)

        def compiled(blocks):  # type: ignore[no-untyped-def]
            return tuple(
                replace(b, function=FastFunction(ca.external(b.function.name(), path)))
                for b in blocks
            )

        self.init_blocks = compiled(self.init_blocks)
        self.reinit_blocks = compiled(self.reinit_blocks)

    def outputs_at_point(self, t: float, x: np.ndarray, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """All outputs at one point (scaled ``x``, ``z``), tearing variables re-solved."""
        if self.resolve_one is not None:
            solved = self._call("resolve_one", z, np.concatenate([[t], x, p]))[0].ravel()
            if np.all(np.isfinite(solved)):
                z = solved
        return self._call("outputs_one", t, x, z, p)[0].ravel()

    def _call(self, name: str, *args: object) -> list[np.ndarray]:
        """Evaluate the function held in attribute ``name`` through numpy buffers."""
        fast = self._fast.get(name)
        if fast is None:
            fast = self._fast[name] = FastFunction(getattr(self, name))
        return fast(*args)

    def outputs_at(self, t: np.ndarray, x: np.ndarray, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        """All outputs (rows) at the columns of scaled ``x`` and ``z`` at times ``t``;
        tearing variables are re-solved first (IDA's values are the first guess and
        stay where Newton fails)."""
        n = len(t)
        rows = []
        for a in range(0, n, CHUNK):
            b = min(a + CHUNK, n)
            idx = np.r_[a:b, np.full(CHUNK - (b - a), b - 1)]
            tt, xx, zz = t[idx], x[:, idx], z[:, idx]
            pp = np.repeat(p[:, None], CHUNK, axis=1)
            if self.resolve_map is not None:
                args = np.vstack([tt[None, :], xx, pp])
                solved = self._call("resolve_map", zz, args)[0]
                ok = np.all(np.isfinite(solved), axis=0)
                zz = np.where(ok[None, :], solved, zz)
            vals = self._call("outputs_map", tt, xx, zz, pp)[0]
            rows.append(vals[:, : b - a])
        return np.concatenate(rows, axis=1) if rows else np.zeros((0, 0))

    def restart_derivative(self, t: float, y: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``y'`` consistent with ``y`` (``x' = f``; ``z'`` from the differentiated loops;
        zeros where the loop Jacobian is singular: IDA then corrects them)."""
        ode, gz, rhs = (np.asarray(v, dtype=float) for v in self.rates(t, y, p))
        yp = np.zeros(self.nx + self.nz)
        yp[: self.nx] = ode.ravel()
        if self.nz:
            try:
                zp = np.linalg.solve(gz.reshape(self.nz, self.nz), -rhs.ravel())
            except np.linalg.LinAlgError:
                zp = np.zeros(self.nz)
            yp[self.nx :] = np.where(np.isfinite(zp), zp, 0.0)
        return np.where(np.isfinite(yp), yp, 0.0)
