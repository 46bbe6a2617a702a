"""Running a controller against MuJoCo and recording what MuJoCo measured, one concern per module:

- :mod:`rnsqp.sim.loop`: :func:`~rnsqp.sim.loop.simulate`, the closed loop (rate, zero-order hold, NaN ticks);
- :mod:`rnsqp.sim.disturbance`: external wrenches on bodies, written into ``MjData`` before every step;
- :mod:`rnsqp.sim.probes`: MuJoCo measurements (contact forces in world axes, normal loads and CoP,
  unplanned joint-limit forces and contacts, a mesh foot's flat sole, contact friction);
- :mod:`rnsqp.sim.tally`: the per-tick counters and the closed-form certificate behind a run's metrics;
- :mod:`rnsqp.sim.ticklog`: the tick log, in memory or streamed to disk;
- :mod:`rnsqp.sim.record`: :class:`~rnsqp.sim.record.Run` (save, load, plot) and runs read back from disk;
- :mod:`rnsqp.sim.metrics`: signal metrics over a log (base attitude, a free body's tilt/yaw/slip, path length,
  settling, period, decay);
- :mod:`rnsqp.sim.variant`: a model file with named elements replaced (a scenario's scene);
- :mod:`rnsqp.sim.plots`: what the scenarios' figures share (figure and axes, labels, saving, the controllers
  of a comparison on the same axes);
- :mod:`rnsqp.sim.bisection`: the push trials and the bisection over a push's magnitude (S6);
- :mod:`rnsqp.sim.scenario`: the :class:`~rnsqp.sim.scenario.Scenario` type a scenario is configured in, with
  its :class:`~rnsqp.sim.scenario.Setup` and one shared ``run()``.

``rnsqp.simulate``, ``rnsqp.Run`` and ``rnsqp.Disturbance`` are the same objects. Units: SI.
"""
