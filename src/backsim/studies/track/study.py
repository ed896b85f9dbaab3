"""The ``track`` study: the sized drive run forward in closed loop, judged against the
backward run (``backsim track``).

:func:`track` runs, for one variant of a case with a ``[control]`` table:

1. ``backward``: the case's backward run (perfect control: the input that makes the
   prescribed output follow its reference exactly), as ``backsim run`` does;
2. the controller: the case's PID, or a state feedback designed on the linearization of
   the forward model at a point of that run (:mod:`.design`);
3. ``closed_loop``: the case's model run forward with the controller driving its freed
   input, the reference of the prescribed output as the setpoint, the backward run's
   input fed forward if ``feedforward = true`` (:mod:`.loop`, :mod:`.runs`);
4. ``feedback_only`` (with feedforward): the same controller without it;
5. the robustness study (:mod:`.robustness`), unless ``robustness=False``.

The output folder holds what ``backsim run`` writes for each of the runs
(``NAME/timeseries.csv``, ``.parquet``, the figures, ``comparison.png``), plus
``NAME/tracking.png`` for each closed-loop run and ``robustness.csv``; ``summary.json``
last, with a ``tracking`` entry beside the runs: the controller, each closed-loop run's
tracking per phase, its comparison with the backward run and the loop's poles, and the
robustness rows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from backsim.io import OutputFolder
from backsim.library.control import gain_unit
from backsim.simulate import Result, UnknownNameError
from backsim.studies.case import Case, CaseError, ControlSpec, DesignSpec, PIDSpec
from backsim.studies.compare import COMPARE, write_files
from backsim.studies.evaluate import CompareOutcome, VariantRun, evaluate
from backsim.studies.outputs import write_png
from backsim.studies.study import ProgressCallback, StudyType, register
from backsim.studies.track.design import StateFeedbackDesign, design_state_feedback
from backsim.studies.track.figures import tracking_figure
from backsim.studies.track.loop import Law, LoopSignals
from backsim.studies.track.robustness import RobustnessRow, robustness
from backsim.studies.track.runs import LoopRun, LoopSimulator

__all__ = [
    "TRACK",
    "TrackOutcome",
    "TrackSettings",
    "TrackStudy",
    "control_of",
    "controller_law",
    "law_data",
    "track",
]

#: The run names: the folders of their files.
BACKWARD, CLOSED_LOOP, FEEDBACK_ONLY = "backward", "closed_loop", "feedback_only"


@dataclass(frozen=True, eq=False)
class TrackOutcome(CompareOutcome):
    """The runs of a ``track`` study (``runs``: the backward run first, then the
    closed-loop ones, as a ``compare`` study's, so that their files and figures are
    written alike), with ``variant`` (the variant tracked), ``control`` (the case's
    ``[control]``), ``law`` (the controller as run), ``loops`` (the closed-loop runs
    with their tracking), ``signals`` (where the results hold setpoint, output and
    command) and the ``robustness`` rows."""

    variant_name: str = ""
    control: ControlSpec | None = None
    law: Law | None = None
    loops: tuple[LoopRun, ...] = ()
    signals: Mapping[str, LoopSignals] = dataclasses.field(default_factory=dict)
    robustness: tuple[RobustnessRow, ...] = ()

    def loop(self, name: str) -> LoopRun:
        """The closed-loop run ``name`` (``closed_loop``, ``feedback_only``)."""
        for run in self.loops:
            if run.name == name:
                return run
        runs = ", ".join(r.name for r in self.loops)
        raise UnknownNameError(f"no closed-loop run {name!r}; runs: {runs}")

    def summary(self) -> dict[str, object]:
        """``compare``'s summary of the runs, plus ``tracking``."""
        data = super().summary()
        c = self.control
        assert c is not None and self.law is not None
        data["tracking"] = {
            "variant": self.variant_name,
            "input": c.input,
            "output": c.output,
            "output_unit": self.case.unit(c.output),
            "input_unit": self.case.unit(c.input),
            "feedforward": c.feedforward,
            "saturation": {"lower": c.lower, "upper": c.upper},
            "measurement_filter_s": c.filter_time,
            "start": "every state of the plant at the backward run's value at t_start",
            "controller": law_data(self.law, self.case, c),
            "runs": {run.name: run.to_dict() for run in self.loops},
            "robustness": [row.to_dict() for row in self.robustness],
        }
        return data


def law_data(law: Law, case: Case, control: ControlSpec) -> dict[str, object]:
    """The controller as plain data: its kind and gains with their units."""
    if isinstance(law, StateFeedbackDesign):
        return law.to_dict()
    u, y = case.unit(control.input), case.unit(control.output)
    units = {
        "k_p": gain_unit(u, y),
        "k_i": gain_unit(u, y, -1),
        "k_d": gain_unit(u, y, 1),
        "T_f": "s",
        "T_t": "s",
    }
    gains = {k: {"value": getattr(law, k), "unit": unit} for k, unit in units.items()}
    return {"kind": "pid", "gains": {k: v for k, v in gains.items() if v["value"] is not None}}


def _describe(law: Law) -> str:
    """The controller in a few words, for labels."""
    if isinstance(law, PIDSpec):
        parts = "P" + ("I" if law.k_i is not None else "") + ("D" if law.k_d is not None else "")
        return f"{parts} control"
    return f"{'LQR' if law.method == 'lqr' else 'pole placement'} state feedback"


def control_of(case: Case) -> ControlSpec:
    """The case's ``[control]`` table; a :class:`CaseError` pointing to the docs
    without one."""
    if case.control is None:
        raise CaseError(
            case.path,
            "control",
            "the case has no [control] table, so there is no controller to run or export",
            'a [control] table with controller = {kind = "pid", ...} or {kind = "design", '
            "...} (see docs/forward-stage.md)",
        )
    return case.control


def controller_law(case: Case, control: ControlSpec, backward: Result) -> Law:
    """The controller of ``control`` for the plant of ``backward`` (its variant): the
    case's PID as it is, or the state feedback designed on the linearization there.

    Raises :class:`CaseError` if the design gives no gain (:func:`design_state_feedback`).
    """
    spec = control.controller
    if isinstance(spec, DesignSpec):
        return design_state_feedback(case, control, spec, backward)
    return spec


def track(
    case: Case,
    variant: str | None = None,
    *,
    jit: bool | None = None,
    robustness_study: bool = True,
    progress: Callable[[str], None] | None = None,
) -> TrackOutcome:
    """The ``track`` study of ``case`` for ``variant`` (default: the baseline), see the
    module docstring; ``progress`` is told what runs next (a line of text).

    Raises
    ------
    CaseError
        The case has no ``[control]`` table, or its controller cannot be designed.
    SimulationError
        The backward run or a closed-loop run fails (a failed robustness run is a row
        that says why instead).
    """
    control = control_of(case)
    chosen = case.variant(variant) if variant is not None else case.baseline

    def say(text: str) -> None:
        if progress is not None:
            progress(text)

    say(f"backward run of {chosen.name}")
    base = evaluate(case, [chosen.name], jit=jit)
    backward = _renamed(base.runs[0], BACKWARD, f"{chosen.label}, backward (perfect control)")
    spec = control.controller
    if isinstance(spec, DesignSpec):
        say(f"{spec.method} design at t = {spec.time:g} s")
    law = controller_law(case, control, backward.result)
    what = _describe(law)
    plans = [(CLOSED_LOOP, control.feedforward)]
    if control.feedforward:
        plans.append((FEEDBACK_ONLY, False))
    loops: list[LoopRun] = []
    signals: dict[str, LoopSignals] = {}
    rows: tuple[RobustnessRow, ...] = ()
    build_s = base.build_s
    for name, feedforward in plans:
        label = f"{chosen.label}, {what}" + (" + feedforward" if feedforward else " only")
        say(f"closed loop: {label}")
        sim = LoopSimulator(case, control, law, backward, feedforward=feedforward, jit=jit)
        build_s += sim.build_s
        loops.append(sim.run(name, label, chosen.parameters))
        signals[name] = sim.signals
        if name == CLOSED_LOOP and robustness_study and control.robustness:
            units = {p: case.model.parameters[p].unit for p in case.model.parameters}
            rows = robustness(
                sim,
                chosen,
                loops[0],
                control.robustness,
                units,
                lambda text: say(f"robustness: {text}"),
            )
    return TrackOutcome(
        case=case,
        runs=(backward, *(run.run for run in loops)),
        build_s=build_s,
        structure=base.structure,
        aliases=base.aliases,
        compiled_code=base.compiled_code,
        variant_name=chosen.name,
        control=control,
        law=law,
        loops=tuple(loops),
        signals=signals,
        robustness=rows,
    )


def _renamed(run: VariantRun, name: str, label: str) -> VariantRun:
    """``run`` under another name (its folder) and label."""
    return dataclasses.replace(
        run, variant=dataclasses.replace(run.variant, name=name, label=label)
    )


@dataclass(frozen=True)
class TrackSettings:
    """What a ``track`` study runs: the ``variant`` tracked, compiled code or not
    (``jit``, None: automatic) and whether the robustness study runs."""

    variant: str
    jit: bool | None = None
    robustness: bool = True


class TrackStudy(StudyType[TrackSettings, TrackOutcome]):
    """A variant of a case run forward in closed loop (:func:`track`). Its progress is
    a line of text per run."""

    name = "track"
    marker = "summary.json"

    def read_settings(
        self, case: Case, table: Mapping[str, Any], overrides: Mapping[str, Any]
    ) -> TrackSettings:
        """The settings from the ``overrides`` ``variant`` (None: the baseline), ``jit``
        and ``robustness`` (None: true); the case's ``[control]`` table says the rest,
        its ``[study.track]`` table takes no keys."""
        self.refuse_keys(
            case, table, "no keys: the closed loop is described by the [control] table"
        )
        control_of(case)
        name = overrides.get("variant")
        variant = case.variant(name) if name is not None else case.baseline
        jit = overrides.get("jit")
        study = overrides.get("robustness")
        return TrackSettings(
            variant.name, None if jit is None else bool(jit), study is None or bool(study)
        )

    def compute(
        self,
        case: Case,
        settings: TrackSettings,
        folder: OutputFolder,
        *,
        progress: ProgressCallback | None = None,
    ) -> TrackOutcome:
        """:func:`track` for the settings."""
        for name in (BACKWARD, CLOSED_LOOP, FEEDBACK_ONLY):
            folder.final(name)  # each run's folder lies under the output folder
        return track(
            case,
            settings.variant,
            jit=settings.jit,
            robustness_study=settings.robustness,
            progress=progress,
        )

    def write(self, outcome: TrackOutcome, folder: OutputFolder, *, figures: bool) -> list[Path]:
        """``tracking.png`` of each closed-loop run (with figures), ``robustness.csv``
        (with a robustness study), then the files of ``compare`` for every run, its
        ``summary.json`` last."""
        written: list[Path] = []
        assert outcome.control is not None
        if figures:
            for run in outcome.loops:
                fig = tracking_figure(run, outcome.signals[run.name], outcome.case, outcome.control)
                written.append(write_png(fig, folder, f"{run.name}/tracking.png"))
        if outcome.robustness:
            written.append(_write_robustness(outcome, folder))
        return written + write_files(outcome, folder, figures=figures)

    def keep(
        self, error: BaseException, folder: OutputFolder, outcome: TrackOutcome | None
    ) -> None:
        """As ``compare`` keeps: a failed run's results up to the failure in
        ``NAME/partial_timeseries.csv``, a stopped study's finished time series."""
        COMPARE.keep(error, folder, outcome)


def _write_robustness(outcome: TrackOutcome, folder: OutputFolder) -> Path:
    """``robustness.csv``: one row per change (see :class:`RobustnessRow`)."""
    import pandas as pd

    frame = pd.DataFrame([row.to_dict() for row in outcome.robustness])
    return folder.write("robustness.csv", lambda tmp: frame.to_csv(tmp, index=False))


#: The registered ``track`` study (``backsim track``).
TRACK = TrackStudy()
register(TRACK)
