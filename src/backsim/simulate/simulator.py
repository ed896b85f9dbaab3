"""The simulator: stiff integration of a compiled model, forward or backward alike.

The integration runs in macro steps over the output grid with SUNDIALS (IDAS for a DAE
with tearing variables, CVODES for an ODE), on a normalized time so that one integrator,
built once, serves any interval. It restarts

- at the known discontinuities of the sources (steps, kinks of tables), where the
  segment time ``t_seg`` that selects the source's piece changes, and
- at events: when a switching function of a locked non-smooth function changes sign
  (:mod:`backsim.compiler.discontinuities`), located by bisection to ~1e-9 s, where the
  mode flips.

A run with other parameter values reuses everything: no symbolic work, no compilation.
"""

from __future__ import annotations

import contextlib
import itertools
import tempfile
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from backsim.compiler import Compilation
from backsim.compiler.errors import BuildError
from backsim.simulate.errors import InitializationError, InverseUnstableError, SimulationError
from backsim.simulate.initialize import initial_point
from backsim.simulate.result import Result

__all__ = ["Simulator", "SimulationOptions"]


@dataclass(frozen=True)
class SimulationOptions:
    """Integration settings.

    ``rtol``/``atol``: tolerances (``atol`` applies to states scaled by their nominal
    values); ``output_step`` [s] or ``n_points``: the output grid; ``macro_points``:
    output points per integrator call; ``max_num_steps``: step limit per call;
    ``event_tol`` [s]: how closely events are located.
    """

    t_end: float
    t_start: float = 0.0
    output_step: float | None = None
    n_points: int = 501
    rtol: float = 1e-8
    atol: float = 1e-10
    max_num_steps: int = 5_000
    max_step: float | None = None
    macro_points: int = 25
    #: Largest gap [s] between checks of the switching functions (default: 1/400 of the
    #: interval); output points are always checked.
    event_step: float | None = None
    event_tol: float = 1e-9
    max_events: int = 10_000
    check_stability: bool = True
    #: Stop a run that takes longer than this [s of wall-clock time] (None: no limit).
    max_wall_s: float | None = None
    #: Compile the DAE to machine code with gcc (about a second once; runs ~3x faster).
    jit: bool = False


class Simulator:
    """Runs a compiled model; build it once, run it with many parameter sets."""

    def __init__(self, compilation: Compilation, options: SimulationOptions, build_s: float = 0.0):
        if not options.t_end > options.t_start:
            raise BuildError(f"t_end ({options.t_end}) must be after t_start ({options.t_start})")
        compiled = compilation.compiled
        #: What the compiler passes found (``compilation.report()``: states, loops, ...).
        self.compilation = compilation
        self.compiled = compiled
        self.options = options
        self.info = compilation.info()
        #: Seconds spent compiling the model and preparing the integrators.
        self.build_s = build_s
        t0, t1 = options.t_start, options.t_end
        if options.output_step is not None:
            if options.output_step <= 0:
                raise BuildError(f"output_step must be positive, got {options.output_step}")
            n = round((t1 - t0) / options.output_step)
            grid = t0 + options.output_step * np.arange(n + 1)
            grid = grid[grid <= t1 + 1e-12]
        else:
            grid = np.linspace(t0, t1, options.n_points)
        self.edges = np.array([t0] + [b for b in compiled.breakpoints if t0 < b < t1] + [t1])
        self.time = _merge_close(np.concatenate([grid, self.edges]), self.edges)
        # Switches are checked on a grid at least this fine, also between output points.
        check = options.event_step or (t1 - t0) / 400
        if not compiled.sorted.model.flat.modes:
            check = np.inf  # nothing switches: integrate from output point to output point
        gaps = np.diff(self.time)
        extra = [
            a + (b - a) * np.arange(1, k) / k
            for a, b, k in zip(self.time[:-1], self.time[1:], np.ceil(gaps / check).astype(int))
            if k > 1
        ]
        self.grid = np.unique(np.concatenate([self.time, *extra])) if extra else self.time
        self.is_output = np.isin(self.grid, self.time)

        dae = compiled.dae
        self.has_z = dae["z"].numel() > 0
        tau = ca.SX.sym("tau")
        t_a, h = ca.SX.sym("t_a"), ca.SX.sym("h")
        q = ca.vertcat(dae["p"], t_a, h)
        t_of_tau = t_a + h * tau
        ode = h * ca.substitute(dae["ode"], dae["t"], t_of_tau)
        ndae = {"x": dae["x"], "p": q, "t": tau, "ode": ode}
        if self.has_z:
            ndae.update(z=dae["z"], alg=ca.substitute(dae["alg"], dae["t"], t_of_tau))
        solver = "idas" if self.has_z else "cvodes"
        opts: dict = {
            "abstol": options.atol,
            "reltol": options.rtol,
            "max_num_steps": options.max_num_steps,
            "disable_internal_warnings": True,
        }
        if options.max_step is not None:
            opts["max_step_size"] = options.max_step
        folder = Path(tempfile.gettempdir()) / "backsim-jit"
        if options.jit:
            # Generated sources and libraries go to a temporary folder, not the cwd.
            folder.mkdir(exist_ok=True)
            opts.update(
                jit=True,
                compiler="shell",
                jit_cleanup=True,
                jit_name="backsim_dae",
                jit_options={"flags": ["-O1"], "directory": str(folder), "cleanup": True},
            )
        if solver == "cvodes":
            opts["linear_multistep_method"] = "bdf"
        else:
            opts["suppress_algebraic"] = True
            opts["calc_ic"] = True
        m = max(1, int(options.macro_points))
        self.macro = m
        taus = [(j + 1) / m for j in range(m)]
        # CasADi writes the generated C sources to the working folder: build elsewhere.
        with contextlib.chdir(folder) if options.jit else contextlib.nullcontext():
            self.step_m = ca.integrator("macro", solver, ndae, 0.0, taus, opts)
            self.step_1 = ca.integrator("single", solver, ndae, 0.0, [1.0], opts)
            # For a few microseconds after a hard jump, when the strict corrector cannot start.
            loose = dict(
                opts,
                reltol=max(100 * options.rtol, 1e-6),
                abstol=max(1e3 * options.atol, 1e-7),
                max_num_steps=2000,
            )
            self.step_rescue = ca.integrator("rescue", solver, ndae, 0.0, [1.0], loose)
        self.outputs_m = compiled.outputs.map(m)
        # IDAS interpolates the tearing variables at the output times and leaves them out
        # of its error test: solve them again there, exactly, from the states.
        self.z_exact = None
        if self.has_z:
            residual = ca.Function(
                "loops", [dae["z"], ca.vertcat(dae["t"], dae["x"], dae["p"])], [dae["alg"]]
            )
            newton = ca.rootfinder(
                "loops_at_outputs",
                "newton",
                residual,
                {"abstolStep": 1e-13, "max_iter": 8, "error_on_fail": False},
            )
            self.z_exact = (newton, newton.map(m))
        self.switching_m = compiled.switching.map(m)
        self._aliases = self.info.get("aliases", ())
        # Sources do not depend on parameters: their initial states are computed once.
        flat = compiled.sorted.model.flat
        parts = [np.asarray(k.signal.initial_state(t0), dtype=float) for k in flat.known]
        self.signal_x0 = np.concatenate(parts) if parts else np.zeros(0)

    def _exact_z(
        self, t: np.ndarray, x: np.ndarray, z: np.ndarray, p_all: np.ndarray
    ) -> np.ndarray:
        """Tearing variables (scaled) re-solved at the columns of x (scaled); IDAS's values
        are the first guess and stay where Newton fails."""
        if self.z_exact is None or z.size == 0:
            return z
        single, mapped = self.z_exact
        n, m = len(t), self.macro
        args = np.vstack([t[None, :], x, np.repeat(p_all[:, None], n, axis=1)])
        if n == m:
            out = np.asarray(mapped(z, args))
        else:
            out = np.column_stack(
                [np.asarray(single(z[:, j], args[:, j])).ravel() for j in range(n)]
            )
        ok = np.all(np.isfinite(out), axis=0)
        return np.where(ok[None, :], out, z)

    def _evaluate_outputs(
        self, t: np.ndarray, x: np.ndarray, z: np.ndarray, p_all: np.ndarray
    ) -> np.ndarray:
        """All outputs at the columns of x and z (prebuilt mapped functions only)."""
        n, m = len(t), self.macro
        if n == 1:
            return np.asarray(self.compiled.outputs(t[0], x[:, 0], z[:, 0], p_all))
        chunks = []
        for a in range(0, n, m):
            b = min(a + m, n)
            pad = m - (b - a)
            idx = list(range(a, b)) + [b - 1] * pad
            vals = np.asarray(
                self.outputs_m(t[idx], x[:, idx], z[:, idx], np.repeat(p_all[:, None], m, axis=1))
            )
            chunks.append(vals[:, : b - a])
        return np.concatenate(chunks, axis=1)

    # ---------------------------------------------------------------------------------
    def parameters(self) -> dict[str, float]:
        """Default parameter values by name (SI units)."""
        c = self.compiled
        return dict(zip(c.parameter_names, c.parameter_values.tolist()))

    def run(
        self,
        parameters: Mapping[str, float] | None = None,
        start: Mapping[str, float] | None = None,
    ) -> Result:
        """Simulate with ``parameters`` (name -> SI value) overriding the defaults.

        ``start`` overrides start values of states (fixed ones, or all in 'start' mode).
        Raises :class:`SimulationError` (with ``partial`` results) if the run fails.
        """
        tic = _time.perf_counter()
        c = self.compiled
        p = self._parameter_vector(parameters or {})
        x_start = c.state_start.copy()
        for name, value in (start or {}).items():
            if name not in c.state_names:
                raise KeyError(
                    f"start: {name!r} is not a state; the states are {', '.join(c.state_names)}"
                )
            i = c.state_names.index(name)
            if not c.state_uses_start[i]:
                raise ValueError(
                    f"start: {name} starts at steady state (init='steady'), so a start value "
                    "would be ignored; declare it fixed=True or build with init='start'"
                )
            x_start[i] = float(value)
        run = _Run(self, p)
        try:
            run.initialize(x_start)
            if self.info.get("backward") and self.options.check_stability:
                run.check_zero_dynamics(initial=True)
            run.integrate()
            run.finish()
        except SimulationError as err:
            run.finish()
            err.partial = self._result(run, tic, complete=False, message=str(err))
            raise
        return self._result(run, tic, complete=True, message="")

    # ---------------------------------------------------------------------------------
    def _result(self, run: _Run, tic: float, complete: bool, message: str) -> Result:
        c = self.compiled
        if run.columns:
            data = np.concatenate(run.columns, axis=1)
            tvec = np.concatenate(run.times)
        else:
            data = np.zeros((len(c.output_names), 0))
            tvec = np.zeros(0)
        values = {name: data[i] for i, name in enumerate(c.output_names)}
        for name, target, sign in self._aliases:
            if target in values:
                values.setdefault(name, sign * values[target])
        return Result(
            time=tvec,
            series=values,
            units=self.info.get("units", {}),
            states=c.state_names,
            prescribed=tuple(self.info.get("prescribed", ())),
            parameters=dict(zip(c.parameter_names, run.p.tolist())),
            complete=complete,
            message=message,
            simulate_s=_time.perf_counter() - tic,
            events=tuple(run.events),
            warnings=tuple(run.warnings),
        )

    def _parameter_vector(self, overrides: Mapping[str, float]) -> np.ndarray:
        c = self.compiled
        p = c.parameter_values.copy()
        index = {n: i for i, n in enumerate(c.parameter_names)}
        for name, value in overrides.items():
            if name not in index:
                import difflib

                close = difflib.get_close_matches(name, list(index), n=3)
                raise KeyError(
                    f"unknown parameter {name!r}"
                    + (f"; did you mean {', '.join(close)}?" if close else "")
                )
            try:
                p[index[name]] = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"parameter {name!r}: {value!r} is not a number") from None
        return p


class _Run:
    """The state of one simulation run (a working object, not part of the API)."""

    def __init__(self, sim: Simulator, p: np.ndarray):
        self.sim = sim
        self.c = sim.compiled
        self.p = p
        self.modes = np.zeros(len(self.c.sorted.model.flat.modes))
        self.columns: list[np.ndarray] = []
        self.times: list[np.ndarray] = []
        self.events: list[tuple[float, str]] = []
        self.warnings: list[str] = []
        self.rescues = 0
        self.macro_steps = 0
        self.rescue_window: list = []  # [start, end, diagnosis] of loose-tolerance steps

    # parameters of the normalized-time integrator ---------------------------------
    def t_seg(self, t: float) -> float:
        edges = self.sim.edges
        k = int(np.searchsorted(edges, t, side="right")) - 1
        k = min(max(k, 0), len(edges) - 2)
        return 0.5 * (edges[k] + edges[k + 1])

    def p_all(self, t_seg: float) -> np.ndarray:
        return np.concatenate([self.p, [t_seg], self.modes])

    # initialization ------------------------------------------------------------------
    def initialize(self, x_start: np.ndarray) -> None:
        c, sim = self.c, self.sim
        t0 = sim.options.t_start
        self.xs0 = sim.signal_x0
        ts = self.t_seg(t0)
        w = self._consistent_start(x_start, t0, ts)
        x = np.concatenate([w[list(c.init_state_pos)], self.xs0])
        if x.size == 0:
            x = np.zeros(1)
        self.x = x / c.x_scale
        self.z = w[list(c.init_tear_pos)] / c.z_scale if c.z_scale.size else np.zeros(0)
        self.t = t0
        self._record(np.array([t0]), self.x[:, None], self.z[:, None])
        self.health0 = self._health()

    def _consistent_start(self, x_start: np.ndarray, t0: float, ts: float) -> np.ndarray:
        """Initial point and modes that agree (event iteration at the start).

        The modes follow the switching functions of the last solution; if that cycles or
        a mode set has no solution, the other mode sets are tried, nearest first.
        """
        c = self.c
        guess = c.init_guess.copy()

        def modes_at(w: np.ndarray) -> tuple[float, ...]:
            g = np.asarray(c.init_switching(w, self.p_all(ts), t0, self.xs0)).ravel()
            return tuple((g >= 0).astype(float))

        current = modes_at(guess)
        tried: set[tuple[float, ...]] = set()
        failure: Exception | None = None
        n = len(current)
        for _ in range(20 + (2**n if n <= 6 else 0)):
            tried.add(current)
            self.modes = np.array(current)
            try:
                w = initial_point(c, self.p_all(ts), t0, self.xs0, x_start, guess, ts)
            except InitializationError as err:
                failure, nxt = err, None
            else:
                nxt = modes_at(w)
                if nxt == current:
                    return w
            if nxt is not None and nxt not in tried:
                current = nxt
                continue
            others = [m for m in itertools.product((0.0, 1.0), repeat=n) if m not in tried]
            if n > 6 or not others:
                break
            current = min(others, key=lambda m: sum(a != b for a, b in zip(m, current)))
        flat = c.sorted.model.flat
        raise InitializationError(
            "no consistent initial point: for every setting of the switches "
            f"({', '.join(m.text for m in flat.modes)}) either the initial problem has no "
            "solution or its solution contradicts the setting. Give start values on the "
            "intended side of each switch (for an overlapped valve: an opening outside its "
            "dead band)." + (f" Last failure: {failure}" if failure else ""),
            time=t0,
        )

    # diagnostics ---------------------------------------------------------------------
    def _health(self) -> dict[str, float]:
        """Size of every coefficient or loop Jacobian that could vanish, at the present point."""
        c = self.c
        pa = self.p_all(self.t_seg(self.t))
        out: dict[str, float] = {}
        if c.health_labels:
            vals = np.asarray(c.health(self.t, self.x * c.x_scale, self.z * c.z_scale, pa)).ravel()
            out.update(zip(c.health_labels, np.abs(vals)))
        if c.torn_blocks:
            gz = np.asarray(c.linearization(self.t, self.x, self.z, pa)[3])
            for label, rows, cols in c.torn_blocks:
                sub = gz[np.ix_(rows, cols)]
                sv = np.linalg.svd(sub, compute_uv=False) if np.all(np.isfinite(sub)) else [0.0]
                out[label] = float(np.min(sv))
        return out

    def diagnosis(self, threshold: float = 1e-3) -> str:
        """The part of the model closest to singular at the present point, in words.

        Reported if its size has fallen below ``threshold`` times its size at the start.
        """
        try:
            now = self._health()
        except Exception:  # diagnosis must never hide the original error
            return ""
        worst, ratio = None, np.inf
        for label, value in now.items():
            ref = self.health0.get(label, 0.0)
            r = value / ref if ref > 0 else (0.0 if value == 0 else np.inf)
            if not np.isfinite(value):
                r = 0.0
            if r < ratio:
                worst, ratio = label, r
        if worst is None or ratio > threshold:
            return ""
        flat = self.c.sorted.model.flat
        off = [m.text for m, on in zip(flat.modes, self.modes) if not on]
        size = f"size {now[worst]:.3g}, {self.health0.get(worst, float('nan')):.3g} at the start"
        if ratio <= 1e-3:
            text = f" The inverse ceases to exist there: {worst} has become singular ({size})."
        else:
            text = f" Closest to singular there: {worst} ({size})."
        if off:
            text += f" Switched off at that time: {', '.join(off)}."
        return text

    def check_zero_dynamics(self, initial: bool) -> None:
        """Eigenvalues of the linearized internal dynamics; unstable ones make it diverge."""
        c = self.c
        n = c.n_model_states
        if n == 0:
            return
        pa = self.p_all(self.t_seg(self.t))
        fx, fz, gx, gz = (np.asarray(a) for a in c.linearization(self.t, self.x, self.z, pa))
        a = fx - fz @ np.linalg.solve(gz, gx) if gz.size else fx
        a = a[:n, :n]
        if not np.all(np.isfinite(a)):
            return
        eig, vec = np.linalg.eig(a)
        bad = [k for k, lam in enumerate(eig) if lam.real > 1e-6 * max(1.0, abs(lam))]
        if not bad:
            return
        k = max(bad, key=lambda j: eig[j].real)
        weights = np.abs(vec[:, k])
        involved = [c.state_names[j] for j in np.argsort(-weights)[:3] if weights[j] > 1e-3]
        lams = ", ".join(f"{eig[j].real:+.4g}{eig[j].imag:+.4g}j" for j in bad)
        prescribed = ", ".join(self.sim.info.get("prescribed_outputs", ())) or "the outputs"
        freed = ", ".join(self.sim.info.get("freed_inputs", ())) or "the freed inputs"
        msg = (
            f"the inverse model is unstable at t = {self.t:g} s: its internal (zero) "
            f"dynamics have the eigenvalue(s) {lams} 1/s, mainly in {', '.join(involved)}. "
            f"The system is non-minimum phase from {freed} to {prescribed}, so the backward "
            "result would diverge. Prescribe another output, add the missing dynamics, or "
            "run with check_stability=False to see the divergence."
        )
        if initial:
            raise InverseUnstableError(msg, time=self.t)
        if not self.warnings:
            self.warnings.append(msg)

    # integration ---------------------------------------------------------------------
    def integrate(self) -> None:
        sim = self.sim
        grid, m = sim.grid, sim.macro
        t_end = sim.options.t_end
        inner_edges = set(sim.edges[1:-1].tolist())
        limit = sim.options.max_wall_s
        deadline = None if limit is None else _time.perf_counter() + limit
        while self.t < t_end - 1e-14 * max(1.0, abs(t_end)):
            if deadline is not None and _time.perf_counter() > deadline:
                raise SimulationError(
                    f"the run took longer than max_wall_s = {limit:g} s and was stopped at "
                    f"t = {self.t:.6g} s: the solver is crawling.{self.diagnosis(threshold=1.0)}"
                    f" Results up to t = {self.t:.6g} s are kept.",
                    time=self.t,
                )
            if self.t in inner_edges:
                self.reinitialize(self.t_seg(self.t + 1e-12))
                self._record_right_limit()
            seg_end = sim.edges[np.searchsorted(sim.edges, self.t, side="right")]
            ahead = grid[(grid > self.t + 1e-13) & (grid <= seg_end + 1e-13)]
            targets = ahead[:m]
            uniform = (
                len(targets) == m
                and abs(targets[0] - self.t - (targets[-1] - self.t) / m) < 1e-12
                and np.allclose(
                    np.diff(np.concatenate([[self.t], targets])),
                    (targets[-1] - self.t) / m,
                    rtol=1e-9,
                    atol=1e-13,
                )
            )
            if uniform:
                ok = self._advance(targets, macro=True)
                if ok:
                    continue
            self._advance(targets[:1], macro=False)

    def _call(self, integ, t_a: float, h: float, x: np.ndarray, z: np.ndarray, ts: float):  # type: ignore[no-untyped-def]
        q = np.concatenate([self.p_all(ts), [t_a, h]])
        args = {"x0": x, "p": q}
        if self.sim.has_z:
            args["z0"] = z
        sol = integ(**args)
        xf = np.asarray(sol["xf"])
        zf = np.asarray(sol["zf"]) if self.sim.has_z else np.zeros((0, xf.shape[1]))
        return xf, zf

    def finish(self) -> None:
        """Close the bookkeeping of a run (pending warnings)."""
        if self.rescue_window:
            self._note_rescue()

    def _switching(self, t: np.ndarray, xf: np.ndarray, zf: np.ndarray, ts: float) -> np.ndarray:
        """Switching functions (modes x columns) at the output columns of a call."""
        c, n, m = self.c, len(t), self.sim.macro
        pa = self.p_all(ts)
        x = xf * c.x_scale[:, None]
        z = zf * c.z_scale[:, None] if zf.size else np.zeros((0, n))
        if n == m:
            return np.asarray(self.sim.switching_m(t, x, z, np.repeat(pa[:, None], m, axis=1)))
        return np.column_stack(
            [np.asarray(c.switching(t[j], x[:, j], z[:, j], pa)).ravel() for j in range(n)]
        )

    def _inconsistent(self, t: np.ndarray, xf: np.ndarray, zf: np.ndarray, ts: float) -> np.ndarray:
        """Boolean per output column: some switching function left its mode."""
        if self.modes.size == 0:
            return np.zeros(len(t), dtype=bool)
        g = self._switching(t, xf, zf, ts)
        return np.any((g >= 0).astype(float) != self.modes[:, None], axis=0)

    def _advance(self, targets: np.ndarray, macro: bool) -> bool:
        """Integrate to ``targets``; handle an event inside. False: retry with single steps."""
        ts = self.t_seg(self.t + 0.5 * (targets[-1] - self.t))
        h = targets[-1] - self.t
        integ = self.sim.step_m if macro else self.sim.step_1
        try:
            xf, zf = self._call(integ, self.t, h, self.x, self.z, ts)
        except RuntimeError as err:
            if macro:
                return False
            if self._rescue(min(h, 1e-5), ts):
                return True  # moved on a little; the next call continues on the grid
            self._fail(targets[-1], err)
        if not (np.all(np.isfinite(xf)) and np.all(np.isfinite(zf))):
            if macro:
                return False
            self._fail(targets[-1], None)
        bad = self._inconsistent(targets, xf, zf, ts)
        if not np.any(bad):
            self._record_outputs(targets, xf, zf)
            self.t, self.x, self.z = float(targets[-1]), xf[:, -1], zf[:, -1] if zf.size else self.z
            self.macro_steps += 1
            watch = self.sim.info.get("backward") and self.sim.options.check_stability
            if watch and self.macro_steps % 10 == 0:
                self.check_zero_dynamics(initial=False)
            return True
        j = int(np.argmax(bad))
        if j > 0:
            self._record_outputs(targets[:j], xf[:, :j], zf[:, :j])
            self.t, self.x = float(targets[j - 1]), xf[:, j - 1]
            self.z = zf[:, j - 1] if zf.size else self.z
        self._locate_event(float(targets[j]), ts)
        return True

    def _rescue(self, h: float, ts: float) -> bool:
        """Cross a short stretch after a hard jump with looser tolerances."""
        try:
            xf, zf = self._call(self.sim.step_rescue, self.t, h, self.x, self.z, ts)
        except RuntimeError:
            return False
        if not (np.all(np.isfinite(xf)) and np.all(np.isfinite(zf))):
            return False
        if self._inconsistent(np.array([self.t + h]), xf, zf, ts)[0]:
            return False
        if self.rescue_window and abs(self.rescue_window[1] - self.t) < 1e-12:
            self.rescue_window[1] = self.t + h  # the same stretch goes on
            self.rescue_window[3] += 1
            if self.rescue_window[3] > 50:  # crawling: give up rather than run forever
                return False
        else:
            if self.rescue_window:
                self._note_rescue()
            self.rescue_window = [self.t, self.t + h, self.diagnosis(threshold=1.0), 1]
        self.t, self.x = self.t + h, xf[:, -1]
        self.z = zf[:, -1] if zf.size else self.z
        self.rescues += 1
        return True

    def _note_rescue(self) -> None:
        a, b, where, _ = self.rescue_window
        self.warnings.append(
            f"from t = {a:.6g} s to {b:.6g} s the integrator needed looser tolerances to "
            f"get past a hard point.{where} Results there are less accurate than asked."
        )
        self.rescue_window = []

    def _locate_event(self, t_right: float, ts: float) -> None:
        """Find the first mode change in (self.t, t_right]; flip the modes there.

        Illinois (regula falsi) on the switching functions that changed sign, re-integrating
        from the left end for every trial; bracketing is kept, so it cannot jump an event.
        """
        opts = self.sim.options
        lo, hi = 0.0, t_right - self.t
        x_lo, z_lo = self.x, self.z
        t0 = self.t
        sign = 2 * self.modes - 1  # +1 where g must stay >= 0

        def trial(tau: float) -> tuple[float, bool, np.ndarray, np.ndarray]:
            try:
                xf, zf = self._call(self.sim.step_1, t0, tau, self.x, self.z, ts)
            except RuntimeError as err:
                self._fail(t0 + tau, err)
            g = self._switching(np.array([t0 + tau]), xf, zf, ts)[:, 0]
            return float(np.min(sign * g)), bool(np.any((g >= 0) != (self.modes > 0))), xf, zf

        g_lo = float(
            np.min(
                sign
                * self._switching(
                    np.array([t0]),
                    self.x[:, None],
                    self.z[:, None] if self.z.size else np.zeros((0, 1)),
                    ts,
                )[:, 0]
            )
        )
        g_hi, _, _, _ = trial(hi)
        side = 0
        for _ in range(60):
            if hi - lo <= opts.event_tol:
                break
            tau = (g_lo * hi - g_hi * lo) / (g_lo - g_hi) if g_lo != g_hi else 0.5 * (lo + hi)
            if not lo < tau < hi:
                tau = 0.5 * (lo + hi)
            g_mid, bad, xf, zf = trial(tau)
            if bad:
                hi, g_hi = tau, g_mid
                if side == -1:
                    g_lo *= 0.5  # Illinois: the end that stays is pulled in
                side = -1
            else:
                lo, g_lo = tau, g_mid
                x_lo, z_lo = xf[:, -1], zf[:, -1] if zf.size else self.z
                if side == 1:
                    g_hi *= 0.5
                side = 1
        if lo > 0:
            self._record(
                np.array([t0 + lo]), x_lo[:, None], z_lo[:, None] if z_lo.size else np.zeros((0, 1))
            )
        # Flip the modes whose switching functions changed sign by t0 + hi.
        try:
            xf, zf = self._call(self.sim.step_1, t0, hi, self.x, self.z, ts)
        except RuntimeError as err:
            self._fail(t0 + hi, err)
        c = self.c
        g = np.asarray(
            c.switching(
                t0 + hi,
                xf[:, -1] * c.x_scale,
                (zf[:, -1] if zf.size else zf.ravel()) * c.z_scale,
                self.p_all(ts),
            )
        ).ravel()
        new = (g >= 0).astype(float)
        flat = c.sorted.model.flat
        for k in np.flatnonzero(new != self.modes):
            self.events.append((t0 + lo, flat.modes[k].text))
        if len(self.events) > opts.max_events:
            raise SimulationError(
                f"more than {opts.max_events} events by t = {t0 + lo:.6g} s: the switches "
                f"chatter ({self.events[-1][1]}); smooth the function or check the model",
                time=t0 + lo,
            )
        self.modes = new
        # Restart just after the crossing, where the new modes already hold: restarting
        # before it would let the old sign flip the mode straight back.
        self.t, self.x = t0 + hi, xf[:, -1]
        self.z = zf[:, -1] if zf.size else self.z
        self.reinitialize(ts)

    def _record_outputs(self, t: np.ndarray, xf: np.ndarray, zf: np.ndarray) -> None:
        """Record the columns that are output points (the others only serve the checks)."""
        keep = self.sim.is_output[np.searchsorted(self.sim.grid, t)]
        if np.all(keep):
            self._record(t, xf, zf)
        elif np.any(keep):
            self._record(t[keep], xf[:, keep], zf[:, keep])

    def _record_right_limit(self) -> None:
        """At a source discontinuity, also record the values just after it (same time)."""
        ts = self.t_seg(self.t + 1e-12)
        self._record(np.array([self.t]), self.x[:, None], self.z[:, None], ts)

    def _record(
        self, t: np.ndarray, xf: np.ndarray, zf: np.ndarray, ts: float | None = None
    ) -> None:
        c = self.c
        n = len(t)
        if ts is None:  # the segment of the recorded interval (left limit at its end)
            ts = self.t_seg(float(t[0]) - 1e-12 if n == 1 else float(t[n // 2]))
        pa = self.p_all(ts)
        zf = self.sim._exact_z(t, xf, zf, pa)
        zz = zf * c.z_scale[:, None] if zf.size else np.zeros((0, n))
        vals = self.sim._evaluate_outputs(t, xf * c.x_scale[:, None], zz, pa)
        bad = ~np.all(np.isfinite(vals), axis=0)
        if np.any(bad):
            k = int(np.argmax(bad))
            self.columns.append(vals[:, :k])
            self.times.append(t[:k])
            names = [nm for nm, ok in zip(c.output_names, np.isfinite(vals[:, k])) if not ok]
            raise SimulationError(
                f"non-finite values at t = {t[k]:.6g} s in {', '.join(names[:6])}: the "
                "inverse model ceased to exist there (a division by zero or a singular "
                "solve); see which of these variables a component computes",
                time=float(t[k]),
            )
        self.columns.append(vals)
        self.times.append(t)
        self.last_values = vals[:, -1]

    def reinitialize(self, ts: float) -> None:
        """Consistent algebraic values after a jump (source discontinuity or event).

        The states hold; every other node is solved block by block from the values just
        before the jump. SUNDIALS' own consistent-initialization Newton is then only a
        check, and it cannot lose its way on a large jump.
        """
        c = self.c
        if not self.sim.has_z:
            return
        n = c.n_model_states
        x_unscaled = self.x * c.x_scale
        guess = self.last_values[c.init_from_outputs]
        try:
            w = initial_point(
                c,
                self.p_all(ts),
                self.t,
                x_unscaled[n:],
                x_unscaled[:n],
                guess,
                ts,
                blocks=c.reinit_blocks,
            )
        except SimulationError:
            return  # keep the old values: IDAS tries its own Newton from them
        self.z = w[list(c.init_tear_pos)] / c.z_scale

    def _fail(self, t_target: float, err: Exception | None) -> None:
        reason = _first_line(err).rstrip(". ") if err is not None else "non-finite states"
        raise SimulationError(
            f"the integrator failed between t = {self.t:.6g} s and {t_target:.6g} s: "
            f"{reason}.{self.diagnosis()}{self._limits_at_failure()} "
            f"Results up to t = {self.t:.6g} s are kept.",
            time=self.t,
        )

    def _limits_at_failure(self) -> str:
        """Declared limits broken at the last recorded point: often why the inverse failed
        (a drive that cannot deliver: pressures at supply, opening growing without bound)."""
        c = self.c
        flat = c.sorted.model.flat
        params = dict(zip(c.parameter_names, self.p.tolist()))
        index = {n: i for i, n in enumerate(c.output_names)}
        broken = []
        for info in (*flat.variables, *(a.info for a in flat.aliases)):
            i = index.get(info.name)
            if i is None or not hasattr(self, "last_values"):
                continue
            value = float(self.last_values[i])
            for bound, side in ((info.min, "below its minimum"), (info.max, "above its maximum")):
                limit = params.get(bound, None) if isinstance(bound, str) else bound
                if limit is None:
                    continue
                if (value < limit) if side.startswith("below") else (value > limit):
                    broken.append(f"{info.name} = {value:.4g} {info.unit} is {side} {limit:.4g}")
        if not broken:
            return ""
        return (
            " At that time the model is beyond its declared limits: "
            + "; ".join(broken[:6])
            + ". The drive probably cannot deliver the duty cycle there."
        )


def _merge_close(times: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Sorted unique times, dropping grid points within 1e-9 s of a segment edge."""
    times = np.unique(times)
    out: list[float] = []
    for t in times:
        near_edge = np.min(np.abs(keep - t)) < 1e-9
        if near_edge and not np.any(np.abs(keep - t) == 0):
            continue
        if out and abs(t - out[-1]) < 1e-12:
            continue
        out.append(t)
    return np.array(out)


def _first_line(err: Exception) -> str:
    """The last meaningful line of a CasADi error, without the C++ source location."""
    import re

    text = [line for line in str(err).strip().splitlines() if line.strip()]
    line = text[-1] if text else type(err).__name__
    line = re.sub(r"^\S*\.(cpp|hpp):\d+:\s*", "", line)
    return line.replace(" Consult IDAS documentation.", "").replace(
        " Consult CVODES documentation.", ""
    )
