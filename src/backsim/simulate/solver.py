"""The integrator: SUNDIALS IDA (variable-order BDF) with root finding, two ways.

- :class:`NativeIda` (the default when a C compiler is there): a small C driver
  (``native_driver.c``) compiled together with the model's generated C code and linked
  against the SUNDIALS libraries that scikit-SUNDAE ships. Residual, Jacobian and root
  functions are evaluated in C; Python is called once per stretch between restarts.
  The algebraic variables are left out of IDA's error test (``IDASetSuppressAlg``): they
  are solved at every step and re-solved exactly at the output points.
- :class:`PythonIda`: the same integration through scikit-SUNDAE's Python interface
  (callbacks into CasADi through preallocated buffers). No compiler needed; slower, and
  the binding cannot leave the algebraic variables out of the error test, so very tight
  tolerances cost more steps.

Both are re-initialized (``IDAReInit``; no consistent-initialization call: the
simulator gives consistent values) only at the start, at source breakpoints and at
events, and both integrate through a whole list of output times in one
:meth:`Integrator.advance`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from backsim.simulate.errors import SimulationError
from backsim.simulate.functions import FastFunction, ModelFunctions
from backsim.simulate.jit import JitError

__all__ = ["Integrator", "NativeIda", "PythonIda", "Stretch"]

#: Absolute tolerance of the algebraic variables relative to the states (PythonIda).
ALGEBRAIC_ATOL = 1e3
#: IDA's flag for max_num_steps steps taken without reaching the target (IDA_TOO_MUCH_WORK).
TOO_MUCH_WORK = -1


@dataclass(frozen=True)
class Stretch:
    """What one :meth:`Integrator.advance` did.

    ``status``: ``"done"`` (every target reached), ``"switch"`` (a switching function
    crossed zero at ``t``: the last root), ``"more"`` (stopped to hand over the roots
    found so far; call again), ``"steps"`` (``max_num_steps`` steps without reaching
    the next target, at ``t``; the session stays valid: call again to go on from
    there), ``"crawling"`` (roots at every step of one output interval) or
    ``"failed"`` (``message`` says why). ``reached`` holds ``y`` at the
    first targets (one column each); ``roots_t``, ``roots_y`` (columns) and
    ``roots_info`` (rows: +1/-1 for the root functions that rose/fell through zero)
    the roots found on the way, in order; ``t``, ``y``, ``yp``: where it stopped.
    """

    status: str
    reached: np.ndarray
    roots_t: np.ndarray
    roots_y: np.ndarray
    roots_info: np.ndarray
    t: float
    y: np.ndarray
    yp: np.ndarray
    message: str = ""


class Integrator(ABC):
    """IDA on ``F(t, y, y') = 0`` (:class:`~backsim.simulate.functions.ModelFunctions`).

    Parameters
    ----------
    functions:
        The model's residual, Jacobian and root functions.
    rtol, atol:
        Tolerances (``atol`` on the scaled variables).
    max_num_steps:
        Most steps in one call of IDA (towards one target); after that many,
        :meth:`Integrator.advance` hands back with status ``"steps"`` and the caller
        decides whether to go on.
    max_step:
        Largest step [s] (0: none).
    first_step:
        The first step after every (re)start [s]; fixed, so that the steps do not
        depend on the output grid (0: IDA's own guess, from the first output time).
    """

    def __init__(
        self,
        functions: ModelFunctions,
        *,
        rtol: float,
        atol: float,
        max_num_steps: int,
        max_step: float = 0.0,
        first_step: float = 0.0,
    ):
        self.functions = functions
        self.n = functions.nx + functions.nz
        self.n_roots = functions.layout.size
        #: The settings it was built with.
        self.options = {
            "rtol": rtol,
            "atol": atol,
            "max_num_steps": max_num_steps,
            "max_step": max_step,
            "first_step": first_step,
        }

    @abstractmethod
    def set_parameters(self, p: np.ndarray, bounds: np.ndarray) -> None:
        """The parameter vector (parameters, segment time, modes) and limit values."""

    @abstractmethod
    def start(self, t: float, y: np.ndarray, yp: np.ndarray) -> None:
        """(Re)start at ``t`` [s] from consistent ``y``, ``y'`` (a new BDF history)."""

    @abstractmethod
    def advance(self, targets: np.ndarray, t_stop: float, n_modes: int, flood: int) -> Stretch:
        """Integrate through ``targets`` (increasing times [s]) without passing
        ``t_stop``. Stops at a root of one of the first ``n_modes`` root functions (a
        switch), after more than ``flood`` roots within one output interval, after
        ``max_num_steps`` steps towards one target (resumable), or at a failure."""

    @abstractmethod
    def counts(self) -> dict[str, int]:
        """Steps, residual and Jacobian evaluations, test failures since
        :meth:`reset_counts`."""

    @abstractmethod
    def reset_counts(self) -> None:
        """Start counting anew (at the start of a run)."""

    @property
    def work(self) -> int:
        """Residual evaluations so far: a deterministic measure of the work done."""
        return self.counts()["residual_evaluations"]


def _stretch(status, reached, roots, n, n_roots, t, y, yp, message=""):  # type: ignore[no-untyped-def]
    rt = np.array([r[0] for r in roots], dtype=float)
    ry = np.column_stack([r[1] for r in roots]) if roots else np.zeros((n, 0))
    ri = np.array([r[2] for r in roots], dtype=int).reshape(len(roots), n_roots)
    rs = np.column_stack(reached) if reached else np.zeros((n, 0))
    return Stretch(status, rs, rt, ry, ri, float(t), np.array(y), np.array(yp), message)


def _of_t_y_yp(f: FastFunction):  # type: ignore[no-untyped-def]
    """A callback ``(t, y, y', out)`` for scikit-SUNDAE that evaluates ``f``, whose first
    inputs are ``t``, ``y`` and ``y'`` (the others are set by ``set_parameters``)."""
    t_in, y_in, yp_in = f.inputs[:3]
    result = f.outputs[0]

    def callback(t, y, yp, out):  # type: ignore[no-untyped-def]
        t_in[0] = t
        y_in[:] = y
        yp_in[:] = yp
        f.evaluate()
        out[:] = result

    return callback


class PythonIda(Integrator):
    """IDA through scikit-SUNDAE's Python interface (callbacks into CasADi)."""

    def __init__(self, functions: ModelFunctions, **options):  # type: ignore[no-untyped-def]
        super().__init__(functions, **options)
        import sksundae

        nx, nz, n = functions.nx, functions.nz, self.n
        jac = functions.jacobian
        j_t, j_y, j_cj, _ = jac.inputs
        j_out = jac.outputs[0]
        resfn = _of_t_y_yp(functions.residual)

        def jacfn(t, y, yp, rr, cj, out):  # type: ignore[no-untyped-def]
            j_t[0] = t
            j_y[:] = y
            j_cj[0] = cj
            jac.evaluate()
            out[:, :] = j_out.reshape(n, n).T  # CasADi stores column by column

        o = self.options
        kwargs: dict[str, object] = {
            "rtol": o["rtol"],
            # The binding cannot leave the algebraic variables out of the error test
            # (IDASetSuppressAlg): a looser absolute tolerance on them comes close.
            "atol": np.r_[np.full(nx, o["atol"]), np.full(nz, ALGEBRAIC_ATOL * o["atol"])],
            "algebraic_idx": list(range(nx, nx + nz)) or None,
            "max_num_steps": int(o["max_num_steps"]),
            "max_step": float(o["max_step"]),
            "first_step": float(o["first_step"]),
            "calc_initcond": None,
            "jacfn": jacfn,
        }
        self._events = None
        if self.n_roots:
            eventsfn = _of_t_y_yp(functions.roots)
            eventsfn.terminal = [False] * self.n_roots  # type: ignore[attr-defined]
            eventsfn.direction = [0] * self.n_roots  # type: ignore[attr-defined]
            kwargs.update(eventsfn=eventsfn, num_events=self.n_roots)
            self._events = eventsfn
        self._ida = sksundae.ida.IDA(resfn, **kwargs)
        self._done = {"residual_evaluations": 0, "jacobian_evaluations": 0}
        self._now = (0, 0)

    def set_parameters(self, p: np.ndarray, bounds: np.ndarray) -> None:
        f = self.functions
        f.residual.inputs[3][:] = p
        f.jacobian.inputs[3][:] = p
        if self.n_roots:
            f.roots.inputs[3][:] = p
            f.roots.inputs[4][:] = bounds

    def start(self, t: float, y: np.ndarray, yp: np.ndarray) -> None:
        self._done["residual_evaluations"] += self._now[0]
        self._done["jacobian_evaluations"] += self._now[1]
        self._now = (0, 0)
        self._ida.init_step(float(t), np.asarray(y, dtype=float), np.asarray(yp, dtype=float))

    def advance(self, targets: np.ndarray, t_stop: float, n_modes: int, flood: int) -> Stretch:
        reached: list[np.ndarray] = []
        roots: list[tuple[float, np.ndarray, np.ndarray]] = []

        def end(status: str, t: float, y: np.ndarray, yp: np.ndarray, message: str = "") -> Stretch:
            return _stretch(status, reached, roots, self.n, self.n_roots, t, y, yp, message)

        here = 0
        k = 0
        out = None
        while k < len(targets):
            try:
                out = self._ida.step(float(targets[k]), "normal", tstop=float(t_stop))
            except KeyError as err:  # a SUNDIALS flag the binding has no text for
                y = out.y if out is not None else np.zeros(self.n)
                return end("failed", np.nan, y, y, f"IDA returned the error flag {err.args[0]}")
            self._now = (int(out.nfev), int(out.njev))
            if out.status == TOO_MUCH_WORK:  # resumable: the next step goes on from out.t
                return end("steps", out.t, out.y, out.yp)
            if out.status < 0:
                return end("failed", out.t, out.y, out.yp, out.message)
            if out.status == 2:
                info = np.asarray(out.i_events[-1], dtype=int)
                self._forget_events()
                roots.append((float(out.t), out.y.copy(), info))
                here += 1
                if np.any(info[:n_modes] != 0):
                    return end("switch", out.t, out.y, out.yp)
                if here > flood:
                    return end("crawling", out.t, out.y, out.yp)
                continue
            reached.append(out.y.copy())
            k += 1
            here = 0
        y = out.y if out is not None else np.zeros(self.n)
        yp = out.yp if out is not None else np.zeros(self.n)
        t = out.t if out is not None else np.nan
        return end("done", t, y, yp)

    def counts(self) -> dict[str, int]:
        return {
            "residual_evaluations": self._done["residual_evaluations"] + self._now[0],
            "jacobian_evaluations": self._done["jacobian_evaluations"] + self._now[1],
        }

    def reset_counts(self) -> None:
        self._done = {"residual_evaluations": -self._now[0], "jacobian_evaluations": -self._now[1]}

    def _forget_events(self) -> None:
        # sksundae keeps every root found since the start and copies the lists at each
        # call; the run keeps its own record, so they are emptied after each root.
        ev = self._events
        if ev is not None:
            for name in ("_i", "_t", "_y", "_yp"):
                kept = getattr(ev, name, None)
                if isinstance(kept, list):
                    kept.clear()


class NativeIda(Integrator):
    """IDA driven by compiled C code (``native_driver.c``), called through ctypes.

    ``library`` is the compiled model library (:func:`backsim.simulate.native.load`).
    """

    #: Roots handed back per call at most (the driver stops to hand over when full).
    MAX_ROOTS = 512

    def __init__(self, functions: ModelFunctions, library, **options):  # type: ignore[no-untyped-def]
        super().__init__(functions, **options)
        import ctypes

        self._lib = library
        o = self.options
        handle = library.bs_create(
            self.n,
            functions.nx,
            self.n_roots,
            functions.np,
            len(functions.layout.bounds),
            float(o["rtol"]),
            float(o["atol"]),
            int(o["max_num_steps"]),
            float(o["max_step"]),
            float(o["first_step"]),
        )
        if not handle:
            raise JitError("the compiled integrator could not be set up (IDA refused it)")
        self._handle = ctypes.c_void_p(handle)
        n, m = self.n, self.MAX_ROOTS
        self._roots_t = np.zeros(m)
        self._roots_y = np.zeros((m, n))
        self._roots_info = np.zeros((m, max(self.n_roots, 1)), dtype=np.intc)
        self._t_out = np.zeros(1)
        self._y_out = np.zeros(n)
        self._yp_out = np.zeros(n)
        self._counts = np.zeros(5, dtype=np.dtype("l"))  # C long
        self._ints = np.zeros(2, dtype=np.intc)

    def __del__(self):
        lib = getattr(self, "_lib", None)
        if lib is not None and getattr(self, "_handle", None) is not None:
            lib.bs_free(self._handle)
            self._handle = None

    def set_parameters(self, p: np.ndarray, bounds: np.ndarray) -> None:
        p = np.ascontiguousarray(p, dtype=float)
        b = np.ascontiguousarray(bounds, dtype=float)
        if p.size != self.functions.np or b.size != len(self.functions.layout.bounds):
            # (a defect of the simulator, not of the model: the vectors are built for it)
            raise SimulationError(
                f"internal error: the integrator expected {self.functions.np} parameters and "
                f"{len(self.functions.layout.bounds)} limit values, got {p.size} and {b.size}"
            )
        self._lib.bs_set(self._handle, p.ctypes.data, b.ctypes.data)

    def start(self, t: float, y: np.ndarray, yp: np.ndarray) -> None:
        y = np.ascontiguousarray(y, dtype=float)
        yp = np.ascontiguousarray(yp, dtype=float)
        flag = self._lib.bs_start(self._handle, float(t), y.ctypes.data, yp.ctypes.data)
        if flag:
            raise SimulationError(
                f"the integrator could not restart at t = {t:.6g} s (IDAReInit flag {flag})",
                time=float(t),
            )

    def advance(self, targets: np.ndarray, t_stop: float, n_modes: int, flood: int) -> Stretch:
        targets = np.ascontiguousarray(targets, dtype=float)
        Y = np.zeros((len(targets), self.n))
        nreached, nfound = self._ints[:1], self._ints[1:]
        flag = self._lib.bs_advance(
            self._handle,
            len(targets),
            targets.ctypes.data,
            float(t_stop),
            int(n_modes),
            Y.ctypes.data,
            nreached.ctypes.data,
            self.MAX_ROOTS,
            self._roots_t.ctypes.data,
            self._roots_y.ctypes.data,
            self._roots_info.ctypes.data,
            nfound.ctypes.data,
            int(flood),
            self._t_out.ctypes.data,
            self._y_out.ctypes.data,
            self._yp_out.ctypes.data,
        )
        k, r = int(self._ints[0]), int(self._ints[1])
        status = {0: "done", 2: "switch", 3: "more", 4: "crawling", 5: "steps"}.get(flag, "failed")
        message = ""
        if status == "failed":
            message = self._lib.bs_message(self._handle).decode("utf-8", "replace")
            message = message or f"IDA returned the error flag {flag}"
        return Stretch(
            status,
            Y[:k].T.copy(),
            self._roots_t[:r].copy(),
            self._roots_y[:r].T.copy(),
            self._roots_info[:r, : self.n_roots].astype(int),
            float(self._t_out[0]),
            self._y_out.copy(),
            self._yp_out.copy(),
            message,
        )

    def counts(self) -> dict[str, int]:
        self._lib.bs_counts(self._handle, self._counts.ctypes.data)
        c = self._counts
        return {
            "steps": int(c[0]),
            "residual_evaluations": int(c[1]),
            "jacobian_evaluations": int(c[2]),
            "error_test_failures": int(c[3]),
            "convergence_failures": int(c[4]),
        }

    def reset_counts(self) -> None:
        self._lib.bs_reset_counts(self._handle)
