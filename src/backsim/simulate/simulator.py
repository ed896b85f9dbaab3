"""The simulator: a compiled model, its integrator and its watched variables, built once
and run with many parameter sets, forward or backward alike.

Building prepares everything a run needs and no run repeats it: the output grid and
the segments between source breakpoints (:mod:`backsim.simulate.grid`), the residual,
Jacobian and root functions, compiled to machine code when a C compiler is there
(:mod:`backsim.simulate.functions`, :mod:`backsim.simulate.jit`), and the IDA
integrator (:mod:`backsim.simulate.solver`). :meth:`Simulator.run` then integrates
(:mod:`backsim.simulate.run`) and returns a :class:`~backsim.simulate.result.Result`.
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Mapping

import numpy as np

from backsim.compiler import Compilation, reselect_states
from backsim.compiler.blt import PivotProofs, failed_proofs, pivot_proofs
from backsim.compiler.codegen import CompiledModel
from backsim.compiler.errors import BuildError, internal_error_text, raised_outside
from backsim.errors import BacksimWarning
from backsim.interrupts import Interrupted
from backsim.library.energy import EnergyFlows
from backsim.resources import available_memory, format_bytes
from backsim.simulate import native
from backsim.simulate.errors import ParameterDomainError, SimulationError
from backsim.simulate.functions import ModelFunctions, RootLayout
from backsim.simulate.grid import OutputGrid, output_grid
from backsim.simulate.inputs import Amount, UnknownNameError, in_unit, unknown_name
from backsim.simulate.jit import JitError, jit_default
from backsim.simulate.limits import Aliases, Bound, DeclaredLimit, resolve_limits
from backsim.simulate.options import MIN_STEPS, Limit, SimulationOptions
from backsim.simulate.result import Result
from backsim.simulate.run import Run
from backsim.simulate.solver import Integrator, NativeIda, PythonIda

__all__ = ["Simulator", "SimulationOptions", "JitNote"]


class _Machine:
    """One state set's compiled model, model functions and integrators."""

    def __init__(self, compiled: CompiledModel, functions: ModelFunctions, library) -> None:  # type: ignore[no-untyped-def]
        self.compiled = compiled
        self.functions = functions
        self.library = library
        self.solver: Integrator
        self.loose: Integrator | None = None


class JitNote(BacksimWarning):
    """Compiled code was asked for but is not used (no compiler, or it failed)."""


class Simulator:
    """Runs a compiled model; build it once, run it with many parameter sets.

    Parameters
    ----------
    compilation:
        The compiled model (:func:`backsim.compiler.compile_model`).
    options:
        Interval, grid, tolerances, limits (:class:`SimulationOptions`).
    build_s:
        Seconds already spent compiling (added to :attr:`build_s`).
    """

    def __init__(self, compilation: Compilation, options: SimulationOptions, build_s: float = 0.0):
        tic = _time.perf_counter()
        compiled = compilation.compiled
        #: What the compiler passes found (``compilation.report()``: states, loops, ...).
        self.compilation = compilation
        self.compiled = compiled
        self.options = options
        self.info = compilation.info()
        for name, value in (("rtol", options.rtol), ("atol", options.atol)):
            if not (np.isfinite(value) and 0 < value < 1):
                raise BuildError(f"{name} must be a number between 0 and 1, got {value}")
        self.grid = output_grid(
            options.t_start,
            options.t_end,
            compiled.breakpoints,
            options.output_step,
            options.n_points,
        )
        self._names = self._name_index()
        _check_result_memory(self.grid, len(self._names))
        watched = self._watched_names()
        self.watched = tuple(watched)
        self.watched_index = np.array([self._names[n][0] for n in watched], dtype=int)
        self.watched_sign = np.array([self._names[n][1] for n in watched], dtype=float)
        self.bounds = self._bounds()
        #: Names that stand for the same quantity (limits are reported on the preferred).
        self.aliases = Aliases.of_flat(compiled.sorted.model.flat)
        #: The name of the model's system component, for results (set by ``build``).
        self.model_name = ""
        #: The energies the model declares as drawn, delivered and lost (set by ``build``).
        self.energy_flows: EnergyFlows | None = None
        #: Why compiled code is not used, if it was asked for ("" otherwise).
        self.jit_note = ""
        self._jit = jit_default() if options.jit is None else bool(options.jit)
        self._proofs: dict[int, PivotProofs] = {}
        self._library = None
        self.functions: ModelFunctions
        self.solver: Integrator
        self._variants: dict[frozenset, _Machine] = {}
        self._default = self._machine(compiled, warn=True)
        self._use(self._default)
        flat = compiled.sorted.model.flat
        t0 = options.t_start
        parts = [np.asarray(k.signal.initial_state(t0), dtype=float) for k in flat.known]
        #: Initial states of the sources (filters); they do not depend on parameters.
        self.signal_x0 = np.concatenate(parts) if parts else np.zeros(0)
        #: Seconds spent compiling the model and preparing the integrator.
        self.build_s = build_s + (_time.perf_counter() - tic)

    # -- machines: a compiled model with its functions and integrators ----------------
    def _layout(self, compiled: CompiledModel) -> RootLayout:
        return RootLayout(
            modes=len(compiled.sorted.model.flat.modes),
            bounds=tuple(
                (*self._names[v], 1.0 if side == "lower" else -1.0) for v, side, _ in self.bounds
            ),
            extremes=tuple(zip(self.watched_index.tolist(), self.watched_sign.tolist())),
            singular=len(compiled.singular_watch_labels),
            selection=len(compiled.state_watch_labels),
        )

    def _machine(self, compiled: CompiledModel, warn: bool = False) -> _Machine:
        """Functions and integrator of ``compiled`` (compiled to C if asked and possible),
        cached by its dummy derivatives (one per state set used)."""
        key = frozenset(compiled.sorted.model.dummies)
        if key in self._variants:
            return self._variants[key]
        layout = self._layout(compiled)
        functions = ModelFunctions(compiled, layout)
        library = None
        if self._jit:
            try:
                library, path = native.load(functions.integrated + functions.evaluated)
                functions.use_library(str(path))
            except JitError as err:
                library = None
                functions = ModelFunctions(compiled, layout)
                self.jit_note = f"compiled code not used ({err}); the model is interpreted"
                if warn and self.options.jit:
                    warnings.warn(self.jit_note, JitNote, stacklevel=3)
        o = self.options
        self._proofs[id(compiled)] = pivot_proofs(compiled.sorted)  # no symbolic work per run
        machine = _Machine(compiled, functions, library)
        machine.solver = self._integrator(machine, o.rtol, o.atol, o.max_num_steps)
        self._variants[key] = machine
        return machine

    def _use(self, machine: _Machine) -> None:
        self.compiled = machine.compiled
        self.functions = machine.functions
        self._library = machine.library
        self.solver = machine.solver
        self._machine_now = machine

    def switch_states(
        self, point: Mapping[str, float], preferences: bool = True
    ) -> CompiledModel | None:
        """Choose the dummy derivatives again at ``point`` (symbol name -> value) and use
        that state set from now on; None if the choice does not change (dynamic state
        selection, :func:`backsim.compiler.reselect_states`)."""
        known = {key: m.compiled for key, m in self._variants.items()}
        compiled = reselect_states(self.compiled, point, known, preferences)
        if compiled is None:
            return None
        key = frozenset(compiled.sorted.model.dummies)
        self._use(self._variants.get(key) or self._machine(compiled))
        return self.compiled

    # -- names ----------------------------------------------------------------------
    def _name_index(self) -> dict[str, tuple[int, float]]:
        """Every result name -> (output index, sign): outputs and eliminated aliases."""
        names = {n: (i, 1.0) for i, n in enumerate(self.compiled.output_names)}
        for alias, target, sign in self.info.get("aliases", ()):
            if target in names and alias not in names:
                i, s = names[target]
                names[alias] = (i, s * sign)
        return names

    def _watched_names(self) -> list[str]:
        """States, freed inputs, variables with limits and ``options.watch``, once each
        (the first name of each output)."""
        c = self.compiled
        flat = c.sorted.model.flat
        wanted = list(c.state_names) + list(self.info.get("freed_inputs", ()))
        for info in (*flat.variables, *(a.info for a in flat.aliases)):
            if info.min is not None or info.max is not None:
                wanted.append(info.name)
        wanted += [v for v, _, _ in self.options.limits]
        for name in self.options.watch:
            if name not in self._names:
                raise BuildError(self._unknown(name, "watch"))
            wanted.append(name)
        seen: set[int] = set()
        out = []
        for name in wanted:
            if name not in self._names:
                continue
            i = self._names[name][0]
            if i not in seen:
                seen.add(i)
                out.append(name)
        return out

    def _bounds(self) -> tuple[tuple[str, str, Limit], ...]:
        """Every watched limit as (variable, side, number or parameter name)."""
        flat = self.compiled.sorted.model.flat
        found: list[tuple[str, str, Limit]] = []
        for info in (*flat.variables, *(a.info for a in flat.aliases)):
            if info.name in self._names:
                found += [(info.name, "lower", info.min), (info.name, "upper", info.max)]
        params = set(self.compiled.parameter_names)
        for name, lower, upper in self.options.limits:
            if name not in self._names:
                raise BuildError(self._unknown(name, "limits"))
            for side, raw in (("lower", lower), ("upper", upper)):
                if isinstance(raw, str) and raw not in params:
                    raise BuildError(
                        f"limits: the {side} limit of {name} names {raw!r}, which is not a "
                        f"parameter; the parameters are {', '.join(sorted(params))}"
                    )
                found.append((name, side, raw))
        out: dict[tuple[int, float, str, object], tuple[str, str, Limit]] = {}
        for name, side, raw in found:
            if raw is None:
                continue
            i, sign = self._names[name]
            out.setdefault((i, sign, side, raw), (name, side, raw))
        return tuple(out.values())

    def _unknown(self, name: str, key: str) -> str:
        import difflib

        close = difflib.get_close_matches(name, list(self._names), n=3)
        return f"{key}: no variable {name!r} in the model" + (
            f"; did you mean {', '.join(close)}?" if close else ""
        )

    @property
    def compiled_code(self) -> bool:
        """Whether the integration runs in compiled C code."""
        return self._library is not None

    def _integrator(
        self, machine: _Machine, rtol: float, atol: float, max_num_steps: int
    ) -> Integrator:
        o = self.options
        max_step = o.max_step or (o.t_end - o.t_start) / MIN_STEPS
        options = {
            "rtol": rtol,
            "atol": atol,
            "max_num_steps": max_num_steps,
            "max_step": max_step,
            "first_step": 1e-3 * max_step,
        }
        if machine.library is not None:
            return NativeIda(machine.functions, machine.library, **options)
        return PythonIda(machine.functions, **options)

    def loose_solver(self) -> Integrator:
        """A second integrator with looser tolerances (100x rtol, 1000x atol), for the
        short stretches where the strict one cannot get past a hard point."""
        machine = self._machine_now
        if machine.loose is None:
            o = self.options
            machine.loose = self._integrator(
                machine, max(100 * o.rtol, 1e-6), max(1e3 * o.atol, 1e-7), 2000
            )
        return machine.loose

    def solvers(self) -> list[Integrator]:
        """The integrators built so far (the strict one, and the loose one if used)."""
        out: list[Integrator] = []
        for m in self._variants.values():
            out += [m.solver] + ([m.loose] if m.loose is not None else [])
        return out

    # -- runs -----------------------------------------------------------------------
    def parameters(self) -> dict[str, float]:
        """Default parameter values by name (SI units)."""
        c = self.compiled
        return dict(zip(c.parameter_names, c.parameter_values.tolist()))

    def run(
        self,
        parameters: Mapping[str, Amount] | None = None,
        start: Mapping[str, Amount] | None = None,
    ) -> Result:
        """Simulate with ``parameters`` (name -> value) overriding the defaults.

        Parameters
        ----------
        parameters:
            Values by parameter name: numbers in the parameter's declared unit (SI), or
            quantities (``"3 kg"``, ``"300 g"``, a pint quantity) converted to it.
        start:
            Start values of states (fixed ones, or all in 'start' mode), numbers in
            the state's unit or quantities.

        Raises
        ------
        UnknownNameError
            A parameter or state the model does not have (a KeyError).
        QuantityError
            A value that is not a finite number or has the wrong dimension.
        SimulationError
            The run fails (``partial`` holds the results up to the failure).
        """
        tic = _time.perf_counter()
        c = self.compiled
        p = self._parameter_vector(parameters or {})
        x_start = c.state_start.copy()
        units = self.info.get("units", {})
        for name, value in (start or {}).items():
            if name not in c.state_names:
                raise UnknownNameError(
                    f"start: {name!r} is not a state; the states are {', '.join(c.state_names)}"
                )
            i = c.state_names.index(name)
            if not c.state_uses_start[i]:
                raise ValueError(
                    f"start: {name} starts at steady state (init='steady'), so a start value "
                    "would be ignored; declare it fixed=True or build with init='start'"
                )
            x_start[i] = in_unit(value, units.get(name, ""), f"start value of {name}")
        by_name = dict(zip(c.parameter_names, p.tolist()))
        bounds = np.array(
            [by_name[raw] if isinstance(raw, str) else float(raw) for _, _, raw in self.bounds]
        )
        # Nonsense physics (a negative mass) first: the divisor checks would only name
        # a symptom of it, and a run might even go through with it.
        self.check_parameter_domains(p)
        self.check_parameter_divisors(p, self._default.compiled)
        self._use(self._default)
        run = Run(self, p, bounds)
        try:
            try:
                run.execute(x_start)
            except Exception as err:
                if not raised_outside(err):
                    raise
                # Never a raw numpy/CasADi traceback: a SimulationError with the results.
                raise SimulationError(internal_error_text(err, "the run")) from None
        except (SimulationError, Interrupted) as err:
            err.partial = self._result(run, tic, complete=False, message=str(err))
            raise
        finally:
            self._use(self._default)  # the next run starts from the built state set
        return self._result(run, tic, complete=True, message="")

    def _check_cancellations(self, p: np.ndarray) -> None:
        """A cancellation found with the build's parameter values holds for those only."""
        values = dict(zip(self.compiled.parameter_names, p.tolist()))
        for conv in self.compilation.cancellations:
            changed = [(n, v0, values[n]) for n, v0 in conv.parameters if values.get(n, v0) != v0]
            if changed:
                what = ", ".join(f"{n} = {v:g} (built with {v0:g})" for n, v0, v in changed)
                raise SimulationError(
                    f"the model was converted for a cancellation ({', '.join(conv.cancelled)} "
                    f"cancel in {conv.combination}) that holds only for the parameter values "
                    f"of the build; this run has {what}. Build the simulator with these "
                    "values (bs.build): its structure (relative degree, states) may differ.",
                    time=self.options.t_start,
                )

    def _check_proofs(self, p: np.ndarray, c: CompiledModel) -> None:
        """Divisors proven non-zero with the build's parameter values must stay proven
        with this run's (checked only where the values differ)."""
        if np.array_equal(p, c.parameter_values):
            return
        key = id(c)
        if key not in self._proofs:  # (prepared with the machine; symbolic work)
            self._proofs[key] = pivot_proofs(c.sorted)
        values = dict(zip(c.parameter_names, p.tolist()))
        failed = failed_proofs(self._proofs[key], c.sorted, values)
        if failed:
            changed = ", ".join(
                f"{n} = {v:g}"
                for n, v, v0 in zip(c.parameter_names, p.tolist(), c.parameter_values.tolist())
                if v != v0
            )
            raise SimulationError(
                "with the parameter values of this run (" + changed + ") the tearing of the "
                "model may divide by zero: it was proven safe for the values of the build, "
                "but these divisors can vanish now: " + "; ".join(failed) + ". Build the "
                "simulator with these values (bs.build), so that the tearing avoids them.",
                time=self.options.t_start,
            )

    def check_parameter_domains(self, p: np.ndarray | Mapping[str, float]) -> None:
        """Every value of ``p`` (the parameter vector, or name -> SI value overriding the
        defaults) must lie in its parameter's declared domain; raises
        :class:`ParameterDomainError` naming each one outside, its component and domain."""
        if not isinstance(p, np.ndarray):
            p = self._parameter_vector(p)
        problems = []
        for info, value in zip(self._default.compiled.parameters, p.tolist(), strict=True):
            text = info.domain_problem(value)
            if text:
                problems.append((info.name, value, text))
        if problems:
            raise ParameterDomainError(
                "; ".join(text for _, _, text in problems)
                + ". The run is refused before it starts: give "
                + ("it a value" if len(problems) == 1 else "each a value")
                + " in that range.",
                tuple(problems),
                time=self.options.t_start,
            )

    def check_parameter_divisors(
        self, p: np.ndarray, compiled: CompiledModel | None = None
    ) -> None:
        """Divisors made of parameters must not vanish with this run's values ``p`` (of
        ``compiled``, default: the state set in use); raises :class:`SimulationError`."""
        c = compiled or self.compiled
        self._check_cancellations(p)
        self._check_proofs(p, c)
        if not c.parameter_pivot_labels:
            return
        with np.errstate(all="ignore"):
            values = np.asarray(c.parameter_pivots(p), dtype=float).ravel()
        bad = [
            label
            for label, v in zip(c.parameter_pivot_labels, values)
            if not (np.isfinite(v) and v != 0.0)
        ]
        if bad:
            given = ", ".join(f"{n} = {v:g}" for n, v in zip(c.parameter_names, p.tolist()))
            raise SimulationError(
                "with the parameter values of this run a divisor of the model is zero: "
                + "; ".join(bad)
                + f". Parameters: {given}. Choose values for which it is not zero.",
                time=self.options.t_start,
            )

    def _result(self, run: Run, tic: float, complete: bool, message: str) -> Result:
        c = self.compiled
        if run.columns:
            data = np.concatenate(run.columns, axis=1)
            tvec = np.concatenate(run.times)
        else:
            data = np.zeros((len(c.output_names), 0))
            tvec = np.zeros(0)
        values = {name: data[i] for i, name in enumerate(c.output_names)}
        for name, target, sign in self.info.get("aliases", ()):
            if target in values:
                values.setdefault(name, sign * values[target])
        critical = {}
        if run.critical_t:
            ct = np.array(run.critical_t)
            cv = np.column_stack(run.critical_v)  # watched x points
            row = {int(i): k for k, i in enumerate(self.watched_index)}
            for name, (i, sign) in self._names.items():
                if i in row:
                    critical[name] = (ct, sign * cv[row[i]])
        stats: dict[str, object] = {}
        for solver in self.solvers():
            for key, value in solver.counts().items():
                stats[key] = int(stats.get(key, 0)) + value  # type: ignore[call-overload]
        stats.update(
            restarts=run.restarts,
            roots_located=run.roots,
            events=len(run.events),
            output_points=len(tvec),
            compiled_code=self.compiled_code,
            solver_messages=tuple(run.messages),
            state_switches=tuple(run.state_switches),
        )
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
            critical=critical,
            stats=stats,
            model=self.model_name,
            bounds=self.resolved_bounds(run.p),
            energy_flows=self.energy_flows,
        )

    def resolved_bounds(self, p: np.ndarray) -> tuple[Bound, ...]:
        """The limits of a run with parameter vector ``p``: every variable's declared
        min/max (source ``"model"``) and ``options.limits`` (``"limits"``), with their
        values, on the preferred name of each quantity."""
        flat = self._default.compiled.sorted.model.flat
        declared = []
        for info in (*flat.variables, *(a.info for a in flat.aliases)):
            for side, raw in (("lower", info.min), ("upper", info.max)):
                if raw is not None:
                    declared.append(DeclaredLimit(info.name, side, raw, "model", info.description))
        for name, lower, upper in self.options.limits:
            for side, raw in (("lower", lower), ("upper", upper)):
                if raw is not None:
                    declared.append(DeclaredLimit(name, side, raw, "limits"))
        values = dict(zip(self._default.compiled.parameter_names, p.tolist()))
        return resolve_limits(declared, self.info.get("units", {}), values, self.aliases)

    def _parameter_vector(self, overrides: Mapping[str, Amount]) -> np.ndarray:
        """The default parameter vector with ``overrides`` (numbers in each parameter's
        declared unit, or quantities converted to it)."""
        c = self.compiled
        p = c.parameter_values.copy()
        index = {n: i for i, n in enumerate(c.parameter_names)}
        infos = {info.name: info for info in self._default.compiled.parameters}
        for name, value in overrides.items():
            if name not in index:
                raise unknown_name("parameter", name, index)
            info = infos.get(name)
            unit = info.unit if info is not None else ""
            p[index[name]] = in_unit(value, unit, f"parameter {name!r}")
        return p


#: Bytes a recorded value costs, all copies counted: the result's arrays, the
#: interpolation of tearing variables at output points, and a table written from it.
RESULT_BYTES_PER_VALUE = 32


def _check_result_memory(grid: OutputGrid, columns: int) -> None:
    """Refuse, before anything is allocated, a run whose results would not fit in the
    memory left (output points times recorded variables)."""
    points = 1 + sum(len(seg) for seg in grid.segments)
    need = points * max(columns, 1) * RESULT_BYTES_PER_VALUE
    avail = available_memory()
    if avail is not None and need > avail:
        raise BuildError(
            f"the results would take about {format_bytes(need)} ({points:,} output points "
            f"x {columns} variables), but {format_bytes(avail)} of memory is available: "
            "choose a larger output step; limits and extremes are found between output "
            "points whatever the step"
        )
