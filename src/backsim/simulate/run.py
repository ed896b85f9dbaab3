"""One run of a simulator: the integration loop.

Each segment between two source breakpoints is integrated by one IDA session that
delivers the output points one after the other; nothing restarts at an output point.
A restart (a new BDF history from consistent values) happens only

- at the start (consistent initialization, :func:`~backsim.simulate.initialize.consistent_start`),
- at a source breakpoint (a source or one of its derivatives jumps: the states hold,
  every algebraic value is solved again block by block with the new segment), and
- at an event: a switching function of a locked mode crossed zero, located by IDA's
  root finding between its accepted steps; the modes flip and the algebraic values are
  solved again with the states held.

The same root finding locates, between output points, every crossing of a watched
limit and every extreme of a watched variable (a zero of its time derivative); those
points are recorded in :attr:`Result.critical`, so that limit checks and peaks do not
depend on the output grid.
"""

from __future__ import annotations

import contextlib
import time as _time
from typing import TYPE_CHECKING

import numpy as np

from backsim import interrupts
from backsim.compiler.errors import BuildError
from backsim.simulate.capture import captured_output
from backsim.simulate.diagnostics import (
    RUN_RANK_TOL,
    Point,
    diagnosis,
    health,
    limits_broken,
    lost_influence,
    row_sizes,
    switched_off,
    zero_dynamics,
)
from backsim.simulate.errors import InitializationError, NotInvertibleError, SimulationError
from backsim.simulate.events import CHATTER, EventLog, decode_stop, modes_after_jump
from backsim.simulate.guards import integrator_failure, time_limit_passed, work_exceeded
from backsim.simulate.initialize import check_invertible, consistent_start, initial_point
from backsim.simulate.states import (
    model_outputs,
    selection_point,
    solver_vector,
    state_watch_negative,
    unscaled,
)

if TYPE_CHECKING:
    from backsim.simulate.simulator import Simulator

__all__ = ["Run"]

#: Output points between two checks of the zero dynamics along a backward run.
ZERO_DYNAMICS_EVERY = 200
#: Output points integrated per call of the integrator otherwise.
TARGETS_PER_CALL = 200
#: Roots located within one output interval that mean the integrator is crawling.
ROOT_FLOOD = 500
#: max_num_steps steps that got less far than this fraction of the largest step mean
#: the integrator is crawling (independent of the output grid).
CRAWL = 1e-4


class Run:
    """The state of one simulation run.

    Parameters
    ----------
    sim:
        The simulator (model functions, solver, grid, options).
    p:
        Parameter values (SI), in ``sim.compiled.parameter_names`` order.
    bounds:
        Values of the watched limits for these parameters.
    """

    def __init__(self, sim: Simulator, p: np.ndarray, bounds: np.ndarray):
        self.sim = sim
        self.c = sim.compiled
        self.p = p
        self.bounds = bounds
        self.modes = np.zeros(len(self.c.sorted.model.flat.modes))
        self.t_seg = sim.grid.edges[0]
        self.columns: list[np.ndarray] = []
        self.times: list[np.ndarray] = []
        self.critical_t: list[float] = []
        self.critical_v: list[np.ndarray] = []
        self.event_log = EventLog(sim.options.max_events)
        self.warnings: list[str] = []
        self.messages: list[str] = []
        self.restarts = 0
        self.roots = 0
        #: Calls of the integrator that used up max_num_steps and went on.
        self.resumed = 0
        #: Dynamic state selection: {"time", "states", "previous"} per switch.
        self.state_switches: list[dict[str, object]] = []
        self.last_values: np.ndarray | None = None
        self.health0: dict[str, float] = {}
        self.jacobian_rows0: np.ndarray | None = None  # system Jacobian row sizes at t0
        self._pending: list[tuple[float, np.ndarray]] = []
        self._pending_roots: list[tuple[float, np.ndarray]] = []
        self._outputs_recorded = 0
        self._last_row_t: float | None = None
        self._loose_stretches: list[list] = []  # [start, end, diagnosis] [s]
        self._deadline: float | None = None

    @property
    def events(self) -> list[tuple[float, str]]:
        """The events so far: (t [s], text of the mode that flipped)."""
        return self.event_log.events

    # -- helpers ------------------------------------------------------------------------
    def p_all(self, modes: np.ndarray | None = None) -> np.ndarray:
        return np.concatenate([self.p, [self.t_seg], self.modes if modes is None else modes])

    def split(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nx = self.sim.functions.nx
        return np.array(y[:nx]), np.array(y[nx:])

    def point(self, t: float, y: np.ndarray) -> Point:
        x, z = self.split(y)
        return Point(t, x, z, self.p_all(), self.modes.copy())

    # -- the run ----------------------------------------------------------------------
    def execute(self, x_start: np.ndarray) -> None:
        """Initialize and integrate over every segment; raises SimulationError."""
        limit = self.sim.options.max_wall_s
        self._deadline = None if limit is None else _time.perf_counter() + limit
        for solver in self.sim.solvers():
            solver.reset_counts()
        # Overflow in a trial value is caught by the finiteness checks, not a warning.
        # Ctrl-C / SIGTERM raise at the checks of the loop, not inside the integrator's
        # callbacks (which would take them for a failed evaluation and go on).
        with interrupts.deferred(), captured_output(self.messages), np.errstate(all="ignore"):
            try:
                y = self._start(x_start)
                grid = self.sim.grid
                for k in range(len(grid.segments)):
                    interrupts.check()
                    a, b = float(grid.edges[k]), float(grid.edges[k + 1])
                    if k > 0:
                        self.t_seg = 0.5 * (a + b)
                        y = self._settle(a, self._restart_values(a, y))
                        self._record_now(a, y)  # the right limit at the breakpoint
                    y = self._segment(k, a, b, y)
            except BaseException:
                # Keep what was integrated; the original error (or an interrupt) wins.
                with contextlib.suppress(SimulationError):
                    self._flush()
                self._note_loose_stretches()
                raise
            self._flush()
            self._note_loose_stretches()

    def _start(self, x_start: np.ndarray) -> np.ndarray:
        c, sim = self.c, self.sim
        t0 = float(sim.grid.edges[0])
        edges = sim.grid.edges
        self.t_seg = 0.5 * (edges[0] + edges[1])
        w, self.modes = consistent_start(
            c, self.p, t0, self.t_seg, sim.signal_x0, x_start, sim.functions.init_blocks
        )
        check_invertible(c, w, self.p_all(), t0, sim.signal_x0)
        self.jacobian_rows0 = row_sizes(c, w, self.p_all(), t0, sim.signal_x0)
        y = solver_vector(c, w, sim.signal_x0)
        self.health0 = health(c, self.point(t0, y))
        if sim.info.get("backward") and sim.options.check_stability:
            zero_dynamics(c, self.point(t0, y), sim.info, initial=True)
        self._record_now(t0, y)
        if self._watch_negative(t0, y):  # the built choice is poor at the start values
            y = self._reselect(t0, y, preferences=False)
        return y

    def _segment(self, k: int, a: float, b: float, y: np.ndarray) -> np.ndarray:
        """Integrate segment ``k`` from ``a`` to ``b`` [s] starting at ``y``."""
        sim = self.sim
        targets = sim.grid.segments[k]
        # A bounded number of output points per call: the work limits, the wall-clock
        # guard and Ctrl-C are checked between calls.
        chunk = ZERO_DYNAMICS_EVERY if self._watch_zero_dynamics() else TARGETS_PER_CALL
        self._begin(a, y)
        i = 0
        t_last = a
        trouble = 0  # hard points met at the present output interval
        while i < len(targets):
            interrupts.check()  # one call of the integrator at most since the last check
            self._check_work(t_last)
            if targets[i] - t_last <= 1e-12 * max(1.0, abs(t_last)):
                # A restart at (or just before) an output point: nothing to integrate
                # (IDA refuses a step shorter than its round-off); the restart's own rows
                # stand for the output point.
                if self._last_row_t is None or targets[i] - self._last_row_t > 1e-12 * max(
                    1.0, abs(t_last)
                ):
                    self._pending.append((float(targets[i]), y.copy()))
                i += 1
                continue
            layout = sim.functions.layout  # (changes with the state set)
            out = sim.solver.advance(targets[i : i + chunk], b, layout.stops, ROOT_FLOOD)
            n_reached = out.reached.shape[1]
            for j in range(n_reached):
                self._pending.append((float(targets[i + j]), out.reached[:, j].copy()))
            if n_reached:
                i += n_reached
                t_last, y = float(targets[i - 1]), out.reached[:, -1]
                trouble = 0
                self._outputs_recorded += n_reached
            if len(out.roots_t):
                self.roots += len(out.roots_t)
                self._critical_columns(out.roots_t, out.roots_y)
                if out.roots_t[-1] > t_last:
                    t_last, y = float(out.roots_t[-1]), out.roots_y[:, -1]
            if out.status in ("done", "more"):
                if out.status == "done" and chunk < len(targets) and i < len(targets):
                    self._check_zero_dynamics(t_last, y)
                continue
            if out.status == "steps" and out.t - t_last >= CRAWL * sim.solver.options["max_step"]:
                # max_num_steps steps short of the next output point, but they got on: a
                # long output interval. The same session goes on from there (after the
                # work guards at the top of the loop), so the step budget does not
                # depend on the output grid.
                t_last, y = out.t, out.y
                self.resumed += 1
                continue
            if out.status == "switch":
                stop = decode_stop(out.roots_info[-1], self.modes, layout)
                if stop.switch:
                    values = self._values_at(out.t, out.y)
                    self._pending.append((out.t, out.y.copy()))
                    self._switch(out.t, stop.modes, values)  # records the left limit first
                    y = self._restart_values(out.t, out.y)
                    # Other switches the jump moved across zero flip too (a cascade); the
                    # one that crossed keeps the side its crossing gave it.
                    y = self._settle(out.t, y, keep=stop.crossed != 0)
                    self._record_now(out.t, y)  # the right limit, with the new modes
                    self._begin(out.t, y)
                    if self._watch_negative(out.t, y):  # a state watch crossed as well
                        y = self._reselect(out.t, y, preferences=False)
                    t_last = out.t
                    continue
                if stop.reselect:
                    y = self._reselect(out.t, out.y)
                    t_last = out.t
                    continue
                if stop.singular:
                    # Stops if the inverse ceases to exist; else the loop is singular
                    # through the state choice: choose again by conditioning.
                    self._singular_loop(out.t, out.y)
                    y = self._reselect(out.t, out.y, preferences=False)
                    t_last = out.t
                continue
            # failed or crawling (roots at every step, or max_num_steps steps that
            # together got less far than one largest step): a hard point. Restart from
            # the last good point with a new BDF history; if that does not get past it,
            # cross it with looser tolerances up to the next output point.
            trouble += 1
            target = float(targets[i])
            if trouble == 1:
                y = self._restart_values(t_last, y)
                self._begin(t_last, y)
                continue
            if trouble == 2:
                crossed = self._cross_loosely(t_last, y, target, b)
                if crossed is not None:
                    t_last, y = target, crossed
                    i += 1
                    trouble = 0  # the next hard point gets its own restart and crossing
                    self._begin(t_last, y)
                    continue
            self._flush()
            reason = self._trouble_reason(out.status, out.message)
            self._fail(t_last, target, reason, out.t, out.y)
        self._flush()  # these points belong to this segment's t_seg and modes
        return y

    def _trouble_reason(self, status: str, message: str) -> str:
        """Why the integrator could not get past a hard point, in words."""
        if status == "failed":
            return message
        if status == "steps":
            o = self.sim.solver.options
            return (
                f"it is crawling ({o['max_num_steps']:,} steps (max_num_steps) got it less "
                f"far than {CRAWL:g} of its largest step, {o['max_step']:.3g} s)"
            )
        return f"it is crawling (more than {ROOT_FLOOD} roots within one output interval)"

    def _cross_loosely(self, t: float, y: np.ndarray, target: float, b: float) -> np.ndarray | None:
        """Integrate from ``t`` to the output point ``target`` with looser tolerances
        (a hard point the strict solver cannot pass); None if that fails too or meets a
        switch. A warning says where and how much accuracy was given up."""
        loose = self.sim.loose_solver()
        p_all = self.p_all()
        loose.set_parameters(p_all, self.bounds)
        loose.start(t, y, self.sim.functions.restart_derivative(t, y, p_all))
        out = loose.advance(np.array([target]), b, len(self.modes), ROOT_FLOOD)  # no stops
        if len(out.roots_t):
            self._critical_columns(out.roots_t, out.roots_y)
        if out.status != "done":
            return None
        y_end = out.reached[:, -1]
        self._pending.append((target, y_end.copy()))
        last = self._loose_stretches[-1] if self._loose_stretches else None
        if last is not None and abs(last[1] - t) <= 1e-12 * max(1.0, abs(t)):
            last[1] = target  # the same hard stretch goes on
        else:
            where = diagnosis(self.c, self.point(target, y_end), self.health0, threshold=1.0)
            self._loose_stretches.append([t, target, where])
        return y_end

    def _note_loose_stretches(self) -> None:
        """One warning per stretch crossed with looser tolerances."""
        o = self.sim.loose_solver().options if self._loose_stretches else {}
        for a, b, where in self._loose_stretches:
            self.warnings.append(
                f"from t = {a:.6g} s to {b:.6g} s the integrator needed looser tolerances "
                f"(rtol {o['rtol']:g}, atol {o['atol']:g}) to get past a hard point.{where} "
                "Results there are less accurate than asked."
            )
        self._loose_stretches = []

    def _begin(self, t: float, y: np.ndarray) -> None:
        """Start IDA at ``t`` from consistent ``y`` with the present parameters."""
        sim = self.sim
        p_all = self.p_all()
        sim.solver.set_parameters(p_all, self.bounds)
        sim.solver.start(t, y, sim.functions.restart_derivative(t, y, p_all))
        self.restarts += 1

    def _switch(self, t: float, new: np.ndarray, values: np.ndarray) -> None:
        """Record the event at ``t`` (and the points before it) and flip the modes."""
        flat = self.c.sorted.model.flat
        flipped = [flat.modes[k].text for k in np.flatnonzero(new != self.modes)]
        chatter = self.event_log.add(t, flipped)
        self._flush()  # the points before the event, with the old modes
        if chatter is not None:
            raise chatter
        self.last_values = values
        self.modes = new

    def _settle(self, t: float, y: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
        """Modes that agree with the switching functions after a jump at ``t``.

        A jump (breakpoint, event) can move other switching functions across zero
        without a crossing for the root finding to see: each such mode flips (an event),
        the algebraic values are solved again, and so on until nothing changes.
        ``keep``: modes that must not flip here (the switch that just happened).
        """
        if not len(self.modes):
            return y
        c = self.c
        for _ in range(CHATTER):
            xu, zu = unscaled(c, y, self.sim.functions.nx)
            g = np.asarray(c.switching(t, xu, zu, self.p_all()), dtype=float).ravel()
            new = modes_after_jump(g, self.modes, keep)
            if np.array_equal(new, self.modes):
                return y
            self._switch(t, new, self._values_at(t, y))
            y = self._restart_values(t, y)
        return y

    def _restart_values(self, t: float, y: np.ndarray) -> np.ndarray:
        """Consistent algebraic values at a jump (breakpoint or event): the states hold,
        every other node is solved block by block from the values just before it."""
        c = self.c
        if not self.sim.functions.nz:
            return y
        x, _z = self.split(y)
        n = c.n_model_states
        x_unscaled = x * c.x_scale
        if self.last_values is None:
            self.last_values = self._values_at(t, y)
        guess = self.last_values[c.init_from_outputs]
        try:
            w = initial_point(
                c,
                self.p_all(),
                t,
                x_unscaled[n:],
                x_unscaled[:n],
                guess,
                self.t_seg,
                blocks=self.sim.functions.reinit_blocks,
            )
        except InitializationError:
            return y  # keep the old values: IDA's first Newton iteration corrects them
        z_new = w[list(c.init_tear_pos)] / c.z_scale
        return np.concatenate([x, z_new])

    # -- recording --------------------------------------------------------------------
    def _values_at(self, t: float, y: np.ndarray) -> np.ndarray:
        x, z = self.split(y)
        return self.sim.functions.outputs_at_point(t, x, z, self.p_all())

    def _record_now(self, t: float, y: np.ndarray) -> None:
        self._last_row_t = t
        self._pending.append((t, y.copy()))
        self._flush()
        if self.columns and self.columns[-1].shape[1]:
            self._critical(t, self.columns[-1][:, -1])

    def _critical_columns(self, t: np.ndarray, ys: np.ndarray) -> None:
        """Located roots (columns of ``ys``): their watched values are evaluated with the
        next flush, in the same vectorized call as the output points."""
        self._pending_roots.extend((float(tk), ys[:, k].copy()) for k, tk in enumerate(t))

    def _critical(self, t: float, values: np.ndarray) -> None:
        self.critical_t.append(t)
        self.critical_v.append(values[self.sim.watched_index])

    def _flush(self) -> None:
        """Evaluate every output at the points integrated since the last flush, and the
        watched values at the roots located meanwhile (one vectorized call per 128
        points)."""
        if not self._pending and not self._pending_roots:
            return
        pending, self._pending = self._pending, []
        roots, self._pending_roots = self._pending_roots, []
        both = pending + roots
        t = np.array([p[0] for p in both])
        ys = np.column_stack([p[1] for p in both])
        nx = self.sim.functions.nx
        vals = self.sim.functions.outputs_at(t, ys[:nx], ys[nx:], self.p_all())
        if roots:
            self.critical_t.extend(t[len(pending) :].tolist())
            self.critical_v.extend(vals[self.sim.watched_index, len(pending) :].T)
            vals, t = vals[:, : len(pending)], t[: len(pending)]
        if not pending:
            return
        bad = ~np.all(np.isfinite(vals), axis=0)
        if np.any(bad):
            k = int(np.argmax(bad))
            self.columns.append(vals[:, :k])
            self.times.append(t[:k])
            names = [n for n, ok in zip(self.c.output_names, np.isfinite(vals[:, k])) if not ok]
            raise SimulationError(
                f"non-finite values at t = {t[k]:.6g} s in {', '.join(names[:6])}: the "
                "inverse model ceased to exist there (a division by zero or a singular "
                "solve); see which of these variables a component computes",
                time=float(t[k]),
            )
        self.columns.append(vals)
        self.times.append(t)
        self.last_values = vals[:, -1]

    # -- checks -------------------------------------------------------------------------
    def _watch_zero_dynamics(self) -> bool:
        sim = self.sim
        return bool(sim.info.get("backward")) and sim.options.check_stability and not self.warnings

    def _check_zero_dynamics(self, t: float, y: np.ndarray) -> None:
        msg = zero_dynamics(self.c, self.point(t, y), self.sim.info, initial=False)
        if msg:
            self.warnings.append(msg)

    def _check_work(self, t: float) -> None:
        opts = self.sim.options
        work = sum(solver.work for solver in self.sim.solvers())
        if work > opts.max_work:
            self._flush()
            raise work_exceeded(t, work, opts.max_work)
        if self._deadline is not None and _time.perf_counter() > self._deadline:
            self._flush()
            raise time_limit_passed(t, opts.max_wall_s or 0.0)

    def _watch_negative(self, t: float, y: np.ndarray) -> bool:
        """Whether an alternative state set is already far better at ``(t, y)``: its
        watch would never change sign, so the choice is made again now."""
        x, z = self.split(y)
        return state_watch_negative(self.c, t, x, z, self.p_all())

    def _reselect(self, t: float, y: np.ndarray, preferences: bool = True) -> np.ndarray:
        """Dynamic state selection at ``t``: choose the dummy derivatives again at the
        present values, carry the point over to the new state set and restart there.
        Returns the new solver vector (the old one if the choice stays)."""
        sim, c = self.sim, self.c
        xu, zu = unscaled(c, y, sim.functions.nx)
        out = model_outputs(c, t, xu, zu, self.p_all())
        point = selection_point(c, t, out, self.p, self.modes)
        self._flush()  # rows so far belong to the old state set (no row at the switch)
        try:
            new = sim.switch_states(point, preferences)
        except BuildError as err:
            raise SimulationError(
                f"at t = {t:.6g} s the chosen states ({', '.join(c.state_names)}) became "
                f"ill-conditioned, and choosing again failed: {err} Results up to "
                f"t = {t:.6g} s are kept.",
                time=t,
            ) from None
        if new is None:
            return y
        sim.check_parameter_divisors(self.p)
        self.c = new
        # The point carries over: the new set's states and tearing variables are outputs.
        y_new = solver_vector(new, out[new.init_from_outputs], xu[c.n_model_states :])
        self.state_switches.append(
            {"time": t, "states": new.state_names, "previous": c.state_names}
        )
        self.health0 = health(new, self.point(t, y_new))
        if preferences and self._watch_negative(t, y_new):
            # The preferred set is worse than a watched alternative already: choose by
            # conditioning alone (its watches start positive).
            return self._reselect(t, y_new, preferences=False)
        self._begin(t, y_new)
        return y_new

    def _singular_loop(self, t: float, y: np.ndarray) -> None:
        """A torn loop's determinant changed sign at ``t``: stop if the freed inputs lose
        their influence there (no inverse); else the loop only passed a point where its
        tearing is singular and the integration goes on."""
        lost = self._lost_influence(t, y, exact=True)
        if not lost:
            return
        # No row at the singular point itself: the freed inputs are undetermined there.
        self._flush()
        raise NotInvertibleError(
            f"the run stops at t = {t:.6g} s: {lost} Results up to t = {t:.6g} s are kept.",
            time=t,
        )

    def _lost_influence(self, t: float, y: np.ndarray, exact: bool = False) -> str:
        """The freed input that lost its influence at ``(t, y)``, in words ("" if none)."""
        c = self.c
        xu, zu = unscaled(c, y, self.sim.functions.nx)
        try:
            out = model_outputs(c, t, xu, zu, self.p_all())
        except RuntimeError:
            return ""
        w = out[c.init_from_outputs]
        xs = xu[c.n_model_states :]
        tol = 1e-4 if exact else RUN_RANK_TOL  # at a located root the matrix is singular
        return lost_influence(c, w, self.p_all(), t, xs, tol, self.jacobian_rows0)

    def _fail(
        self, t_last: float, t_target: float, reason: str, t_fail: float, y_fail: np.ndarray
    ) -> None:
        """Raise the error of an integrator that failed after ``t_last`` [s] (short of the
        output point ``t_target``), having reached ``t_fail``, with what is known there."""
        point = self.point(t_fail, y_fail)
        lost = self._lost_influence(t_fail, y_fail)
        if lost:
            where = f" There, {lost}" + switched_off(self.c, point.modes)
        else:
            where = diagnosis(self.c, point, self.health0)
        broken = ""
        if self.last_values is not None:
            params = dict(zip(self.c.parameter_names, self.p.tolist()))
            broken = limits_broken(self.c, self.last_values, params)
        raise integrator_failure(
            self.c, (t_last, t_target), reason, t_fail, self.split(y_fail), where, broken, lost
        )
