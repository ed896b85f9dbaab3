"""The simulator: a compiled model, its integrator and its watched variables, built once
and run with many parameter sets, forward or backward alike.

Building prepares everything a run needs and no run repeats it: the output grid and
the segments between source breakpoints (:mod:`backsim.simulate.grid`), the watched
variables and limits (:mod:`backsim.simulate.watch`), the residual, Jacobian and root
functions, compiled to machine code when a C compiler is there
(:mod:`backsim.simulate.functions`, :mod:`backsim.simulate.jit`), the proofs the
parameter checks use (:mod:`backsim.simulate.parameters`) and the IDA integrator
(:mod:`backsim.simulate.solver`), one per state set used. :meth:`Simulator.run` then
integrates (:mod:`backsim.simulate.run`) and returns a
:class:`~backsim.simulate.result.Result` (:mod:`backsim.simulate.assemble`).
"""

from __future__ import annotations

import time as _time
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from backsim.compiler import Compilation, reselect_states
from backsim.compiler.codegen import CompiledModel
from backsim.compiler.errors import internal_error_text, raised_outside
from backsim.errors import BacksimWarning
from backsim.interrupts import Interrupted
from backsim.model.energy import EnergyFlows
from backsim.simulate import native
from backsim.simulate.assemble import assemble_result
from backsim.simulate.errors import SimulationError
from backsim.simulate.functions import ModelFunctions
from backsim.simulate.grid import check_result_memory, output_grid
from backsim.simulate.inputs import Amount, QuantityError
from backsim.simulate.jit import JitError, jit_default
from backsim.simulate.limits import Bound
from backsim.simulate.options import MIN_STEPS, SimulationOptions
from backsim.simulate.parameters import ParameterChecks, parameter_vector, start_vector
from backsim.simulate.result import Result
from backsim.simulate.run import Run
from backsim.simulate.solver import Integrator, NativeIda, PythonIda
from backsim.simulate.watch import Watch, name_index, resolved_bounds

__all__ = ["Simulator", "SimulationOptions", "JitNote"]


class _Machine:
    """One state set's compiled model, model functions and integrators."""

    def __init__(self, compiled: CompiledModel, functions: ModelFunctions, library: Any) -> None:
        self.compiled = compiled
        self.functions = functions
        self.library = library  # the loaded C library, None when interpreted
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
    model_name:
        The name of the model's system component, for results.
    energy_flows:
        The energies the model declares as drawn, delivered and lost
        (:func:`backsim.model.energy.declared_flows`), for results.

    Raises
    ------
    BuildError
        A watched or limited variable the model does not have, a grid too fine for
        the memory left.
    """

    def __init__(
        self,
        compilation: Compilation,
        options: SimulationOptions,
        build_s: float = 0.0,
        *,
        model_name: str = "",
        energy_flows: EnergyFlows | None = None,
    ) -> None:
        tic = _time.perf_counter()
        compiled = compilation.compiled
        #: What the compiler passes found (``compilation.report()``: states, loops, ...).
        self.compilation = compilation
        self.compiled = compiled
        self.options = options
        self.info = compilation.info()
        self.grid = output_grid(
            options.t_start,
            options.t_end,
            compiled.breakpoints,
            options.output_step,
            options.n_points,
            options.output_times,
        )
        # Too large a result is refused before anything else is prepared.
        check_result_memory(
            self.grid, len(name_index(compiled.output_names, self.info.get("aliases", ())))
        )
        #: The watched variables and limits (:class:`~backsim.simulate.watch.Watch`).
        self.watch = Watch.of(compiled, self.info, options)
        self.watched = self.watch.watched
        self.watched_index = self.watch.watched_index
        self.watched_sign = self.watch.watched_sign
        self.bounds = self.watch.bounds
        #: Names that stand for the same quantity (limits are reported on the preferred).
        self.aliases = self.watch.aliases
        #: The name of the model's system component, for results.
        self.model_name = model_name
        #: The energies the model declares as drawn, delivered and lost.
        self.energy_flows = energy_flows
        #: Why compiled code is not used, if it was asked for ("" otherwise).
        self.jit_note = ""
        self._jit = jit_default() if options.jit is None else bool(options.jit)
        self._checks = ParameterChecks(compilation, options.t_start)
        self._library: Any = None
        self.functions: ModelFunctions
        self.solver: Integrator
        self._variants: dict[frozenset[tuple[int, int]], _Machine] = {}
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
    def _machine(self, compiled: CompiledModel, warn: bool = False) -> _Machine:
        """Functions and integrator of ``compiled`` (compiled to C if asked and possible),
        cached by its dummy derivatives (one per state set used)."""
        key = frozenset(compiled.sorted.model.dummies)
        if key in self._variants:
            return self._variants[key]
        layout = self.watch.layout(compiled)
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
        self._checks.prepare(compiled)  # no symbolic work per run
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
            A value that is not a finite number or has the wrong dimension, or
            ``parameters`` or ``start`` that is not a mapping.
        StartValueError
            A start value for a state that starts at steady state (a ValueError).
        ParameterDomainError
            A parameter value outside its declared domain.
        SimulationError
            The run fails (``partial`` holds the results up to the failure).
        """
        tic = _time.perf_counter()
        for what, given in (("parameters", parameters), ("start", start)):
            if given is not None and not isinstance(given, Mapping):
                raise QuantityError(
                    f"run: {what} must be a mapping {{name: value}}, such as "
                    f'{{"m": "3 kg"}}; got {given!r}'
                )
        default = self._default.compiled
        p = parameter_vector(default, parameters or {})
        x_start = start_vector(default, start or {}, self.info.get("units", {}))
        bounds = self.watch.bound_values(dict(zip(default.parameter_names, p.tolist())))
        # Nonsense physics (a negative mass) first: the divisor checks would only name
        # a symptom of it, and a run might even go through with it.
        self._checks.domains(default, p)
        self._checks.divisors(default, p)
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
            err.partial = assemble_result(self, run, tic, complete=False, message=str(err))
            raise
        finally:
            self._use(self._default)  # the next run starts from the built state set
        return assemble_result(self, run, tic, complete=True, message="")

    def check_parameter_domains(self, p: np.ndarray | Mapping[str, float]) -> None:
        """Every value of ``p`` (the parameter vector, or name -> SI value overriding the
        defaults) must lie in its parameter's declared domain; raises
        :class:`ParameterDomainError` naming each one outside, its component and domain."""
        default = self._default.compiled
        if not isinstance(p, np.ndarray):
            p = parameter_vector(default, p)
        self._checks.domains(default, p)

    def check_parameter_divisors(
        self, p: np.ndarray, compiled: CompiledModel | None = None
    ) -> None:
        """Divisors made of parameters must not vanish with this run's values ``p`` (of
        ``compiled``, default: the state set in use); raises :class:`SimulationError`."""
        self._checks.divisors(compiled or self.compiled, p)

    def resolved_bounds(self, p: np.ndarray) -> tuple[Bound, ...]:
        """The limits of a run with parameter vector ``p``: every variable's declared
        min/max (source ``"model"``) and ``options.limits`` (``"limits"``), with their
        values, on the preferred name of each quantity."""
        return resolved_bounds(
            self._default.compiled, self.options, self.info.get("units", {}), self.aliases, p
        )
