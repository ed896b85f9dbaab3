"""The simulator: stiff integration of a compiled model, forward or backward alike.

The time span is split at the known discontinuities of the sources (steps, kinks of
tables); each segment has its own SUNDIALS integrator (IDAS for a DAE with tearing
variables, CVODES for an ODE), built once. A run with other parameter values reuses them:
no symbolic work and no compilation.
"""

from __future__ import annotations

import time as _time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from backsim.compiler.codegen import CompiledModel
from backsim.compiler.errors import BuildError
from backsim.simulate.errors import SimulationError
from backsim.simulate.initialize import initial_point
from backsim.simulate.result import Result

__all__ = ["Simulator", "SimulationOptions"]


@dataclass(frozen=True)
class SimulationOptions:
    """Integration settings.

    ``rtol``/``atol``: tolerances (``atol`` applies to states scaled by their nominal
    values); ``output_step`` [s] or ``n_points``: the output grid; ``max_num_steps``:
    step limit per segment.
    """

    t_end: float
    t_start: float = 0.0
    output_step: float | None = None
    n_points: int = 501
    rtol: float = 1e-8
    atol: float = 1e-10
    max_num_steps: int = 200_000
    max_step: float | None = None


class Simulator:
    """Runs a compiled model; build it once, run it with many parameter sets."""

    def __init__(self, compiled: CompiledModel, options: SimulationOptions, info: dict):
        if not options.t_end > options.t_start:
            raise BuildError(
                f"t_end ({options.t_end}) must be after t_start ({options.t_start})"
            )
        self.compiled = compiled
        self.options = options
        self.info = info
        t0, t1 = options.t_start, options.t_end
        if options.output_step is not None:
            n = int(round((t1 - t0) / options.output_step))
            grid = t0 + options.output_step * np.arange(n + 1)
            grid = grid[grid <= t1 + 1e-12]
        else:
            grid = np.linspace(t0, t1, options.n_points)
        edges = [t0] + [b for b in compiled.breakpoints if t0 < b < t1] + [t1]
        self.time = np.unique(np.concatenate([grid, edges]))
        self.segments = []
        has_z = compiled.dae["z"].numel() > 0
        solver = "idas" if has_z else "cvodes"
        dae = {k: v for k, v in compiled.dae.items() if has_z or k not in ("z", "alg")}
        opts: dict = {
            "abstol": options.atol,
            "reltol": options.rtol,
            "max_num_steps": options.max_num_steps,
        }
        if options.max_step is not None:
            opts["max_step_size"] = options.max_step
        if solver == "cvodes":
            opts["linear_multistep_method"] = "bdf"
        for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
            tout = self.time[(self.time > a) & (self.time <= b)]
            integ = ca.integrator(f"segment{i}", solver, dae, float(a), list(tout), opts)
            outs = compiled.outputs.map(len(tout))
            self.segments.append((a, b, tout, integ, outs))
        self.output_at_start = compiled.outputs
        self._aliases = info.get("aliases", ())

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
            x_start[c.state_names.index(name)] = float(value)
        t0 = self.options.t_start
        xs0 = self._signal_states(t0)
        first_mid = 0.5 * (self.segments[0][0] + self.segments[0][1])
        w = initial_point(c, p, t0, xs0, x_start, c.init_guess, first_mid)
        x0 = np.concatenate([w[list(c.init_state_pos)], xs0])
        if x0.size == 0:
            x0 = np.zeros(1)
        x0 = x0 / c.x_scale
        z0 = w[list(c.init_tear_pos)] / c.z_scale if c.z_scale.size else np.zeros(0)

        columns = [np.asarray(
            self.output_at_start(t0, x0 * c.x_scale, z0 * c.z_scale, np.append(p, first_mid))
        ).ravel()[:, None]]
        times = [np.array([t0])]
        message, complete = "", True
        for a, b, tout, integ, outs in self.segments:
            mid = 0.5 * (a + b)
            pp = np.append(p, mid)
            try:
                sol = integ(x0=x0, z0=z0, p=pp)
            except RuntimeError as err:
                message = (
                    f"the integrator failed in the segment [{a:g}, {b:g}] s: "
                    f"{_first_line(err)}"
                )
                complete = False
                break
            xf = np.asarray(sol["xf"])
            zf = np.asarray(sol["zf"]) if c.z_scale.size else np.zeros((0, len(tout)))
            vals = np.asarray(outs(tout, xf * c.x_scale[:, None], zf * c.z_scale[:, None],
                                   np.repeat(pp[:, None], len(tout), axis=1)))
            bad = ~np.all(np.isfinite(vals), axis=0)
            if np.any(bad):
                k = int(np.argmax(bad))
                columns.append(vals[:, :k])
                times.append(tout[:k])
                names = [n for n, ok in zip(c.output_names, np.isfinite(vals[:, k])) if not ok]
                message = (
                    f"non-finite values at t = {tout[k]:g} s in {', '.join(names[:5])}"
                )
                complete = False
                break
            columns.append(vals)
            times.append(tout)
            x0 = xf[:, -1]
            z0 = zf[:, -1] if zf.size else z0
        data = np.concatenate(columns, axis=1)
        tvec = np.concatenate(times)
        values = {name: data[i] for i, name in enumerate(c.output_names)}
        for name, target, sign in self._aliases:
            if target in values:
                values.setdefault(name, sign * values[target])
        result = Result(
            time=tvec,
            values=values,
            units=self.info.get("units", {}),
            states=c.state_names,
            prescribed=tuple(self.info.get("prescribed", ())),
            parameters=dict(zip(c.parameter_names, p.tolist())),
            complete=complete,
            message=message,
            simulate_s=_time.perf_counter() - tic,
        )
        if not complete:
            raise SimulationError(
                message + " (results up to the failure are in error.partial)",
                time=float(tvec[-1]),
                partial=result,
            )
        return result

    # ---------------------------------------------------------------------------------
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

    def _signal_states(self, t0: float) -> np.ndarray:
        flat = self.compiled.sorted.model.flat
        parts = [np.asarray(k.signal.initial_state(t0), dtype=float) for k in flat.known]
        return np.concatenate(parts) if parts else np.zeros(0)


def _first_line(err: Exception) -> str:
    text = str(err).strip().splitlines()
    return text[-1] if text else type(err).__name__


def _unused(x: Sequence) -> None:  # pragma: no cover
    return None
