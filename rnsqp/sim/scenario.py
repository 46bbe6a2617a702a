"""What a scenario is: a thin configuration with one shared ``run()`` (the type the paper's scenarios, sims/,
are written in, and any of one's own: nothing here is a scenario's configuration).

    SCENARIOS = [Scenario("space-arm7", robot="space-arm7", controllers=("qp", "closed-form", "none"),
                          duration_s=16.0, quick_duration_s=1.0, build=build, metrics=metrics, figures=figures)]

``build(controller, **params) -> Setup`` makes the system, the controller and what the run needs (initial
state, disturbances, extra log signals); ``metrics(run, setup) -> dict`` reads the scenario's numbers from
the run (MuJoCo's state, logged by the runner); ``figures(run, setup, out)`` writes its plots. ``run()``
does the rest the same way for every scenario: check the controller name, simulate, collect metrics, save.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..system import State, System
from .bisection import TrialRunner
from .loop import simulate
from .record import Run
from .trialstore import TRIALS_FILE


@dataclass
class Setup:
    """What one run of a scenario simulates (made by ``Scenario.build``).

    Attributes:
        system: the robot (MuJoCo simulates it; the controller plans with its Pinocchio model).
        controller: an :class:`rnsqp.Controller` (or anything with ``step(state)``, ``reset()``).
        state: initial state (None: the home keyframe).
        disturbances: :class:`rnsqp.sim.disturbance.Disturbance` s applied in MuJoCo.
        on_tick: ``(t, state, command, data) -> dict`` of extra log signals read from MuJoCo's data.
        metrics: descriptive metrics known at build time (gains, stack, model notes), added to the run's.
        context: what the scenario's ``metrics``/``figures`` need from the build (a task, a law, a monitor).
        signals: the log signals (keys or group prefixes) to plot with ``out`` (None: every signal).
        full_length: set by :meth:`Scenario.run`: True when no duration was given (the scenario's own, full-length
            one; an explicit ``duration`` equal to it counts as not full length).
        progress: set by :meth:`Scenario.run`: whether the run shows its progress (so may the work its
            ``metrics`` do, e.g. a bisection's trials).
        trial_runner: set by :meth:`Scenario.run`: what runs the further closed loops a scenario's ``metrics``
            make (a push bisection's trials, :class:`rnsqp.sim.bisection.TrialRunner`); None: one after the
            other in this process.
        trials_file: set by :meth:`Scenario.run`: where the trials of a full-length run's push bisection are saved
            as they finish and read back when the run is made again (:mod:`rnsqp.sim.trialstore`); None: not saved.
        certificates: per-run checks that see every tick (``reset()``, ``on_tick(t, state, command, data)``,
            ``metrics() -> dict``), e.g. :class:`rnsqp.sim.mujoco_reference.ReferenceCertificate`; their
            metrics join the run's in :meth:`Scenario.run`.
    """

    system: System
    controller: Any
    state: State | None = None
    disturbances: Sequence[Any] = ()
    on_tick: Callable | None = None
    metrics: dict = field(default_factory=dict)
    context: Any = None
    signals: Sequence[str] | None = None
    full_length: bool = False
    progress: bool = False
    trial_runner: TrialRunner | None = None
    trials_file: Path | None = None
    certificates: Sequence[Any] = ()

    def simulate(self, controller: str, duration: float, progress: bool = False, log_every: int = 1) -> Run:
        """The closed loop of this set-up for ``duration`` [s], recorded as ``controller`` (log one tick in
        ``log_every``): :func:`rnsqp.sim.loop.simulate` from the state with the disturbances and ``on_tick``."""
        for c in self.certificates:
            c.reset()
        return simulate(self.system, self.controller, duration, state=self.state, disturbances=self.disturbances,
                        on_tick=self._on_tick(), progress=progress, controller_name=controller, log_every=log_every)

    def _on_tick(self) -> Callable | None:
        """``on_tick`` with the certificates called first (they log nothing); None if there is neither."""
        if not self.certificates:
            return self.on_tick
        log, certs = self.on_tick, tuple(self.certificates)

        def on_tick(t, state, command, data):
            for c in certs:
                c.on_tick(t, state, command, data)
            return log(t, state, command, data) if log is not None else None

        return on_tick


@dataclass(frozen=True)
class Scenario:
    """One closed-loop scenario: name, robot, controllers, durations [s], its three functions and the metrics to show.

    ``duration`` None in :meth:`run` is the full-length run (``duration_s``); ``quick_duration_s`` is what
    ``rnsqp run all --quick`` uses. ``targets``: metric key -> a note, the metrics a report shows for a
    scenario of one's own (the paper's scenarios state theirs once, in jobs/claims.py: targets and reported
    metrics).
    ``trials``: its full-length ``metrics`` run further closed loops (S6's push bisection) on the run's
    ``trial_runner``, which can spread them over worker processes.
    """

    name: str
    robot: str
    controllers: tuple[str, ...]
    duration_s: float
    quick_duration_s: float
    build: Callable[..., Setup]
    metrics: Callable[[Run, Setup], dict] | None = None
    figures: Callable[[Run, Setup, Path], Any] | None = None
    description: str = ""
    targets: dict = field(default_factory=dict)
    trials: bool = False

    @property
    def parameters(self) -> tuple[str, ...]:
        """Keyword parameters a run takes beyond the controller (a sweep's ``[grid.params]``)."""
        return tuple(p for p in inspect.signature(self.build).parameters if p != "controller")

    def run(self, controller: str = "qp", duration: float | None = None, out: str | Path | None = None,
            progress: bool = True, trial_runner: TrialRunner | None = None, trials_file: str | Path | None = None,
            **params) -> Run:
        """Simulate one controller; with ``out``: save metrics.json, log.npz, the signal plots and the figures.
        ``trial_runner``: runs the trials the metrics make (see :attr:`Setup.trial_runner`); ``trials_file``: where
        they are saved and resumed from (default with ``out``: ``out/trials.jsonl``; see :attr:`Setup.trials_file`)."""
        if controller not in self.controllers:
            raise ValueError(f"scenario {self.name!r}: controller must be one of {self.controllers}, got {controller!r}")
        unknown = set(params) - set(self.parameters)
        if unknown:
            raise ValueError(f"scenario {self.name!r} takes no parameter {sorted(unknown)} (takes: {list(self.parameters)})")
        setup = self.build(controller, **params)
        setup.full_length, setup.progress, setup.trial_runner = duration is None, progress, trial_runner
        if trials_file is None and out is not None:
            trials_file = Path(out) / TRIALS_FILE
        setup.trials_file = None if trials_file is None else Path(trials_file)
        run = setup.simulate(controller, self.duration_s if duration is None else duration, progress)
        if self.metrics is not None:
            run.metrics.update(self.metrics(run, setup))
        for c in setup.certificates:
            run.metrics.update(c.metrics())
        run.metrics["scenario"] = self.name
        run.metrics.update(setup.metrics)
        if out is not None:
            out = Path(out)
            run.save(out)
            run.plot(out, signals=None if setup.signals is None else list(setup.signals))
            if self.figures is not None:
                self.figures(run, setup, out)
        return run
