"""The paper's control laws and the reusable controllers, one home each, gains as constructor arguments.

Each module is a law a user can put on their own robot (``Controller(..., closed_form=law)`` or a
controller of its own), not scenario wiring; the scenarios in ``sims/`` only configure them. The
equation-level algebra (pure functions of matrices, per equation of the paper) lives in
:mod:`rnsqp.closed_form`; the shared pseudoinverse cascade in :mod:`rnsqp.laws.cascade`.
Engine rule: nothing here imports ``tasks`` or ``sims``.
"""
