"""The main job over the scenarios of rnsqp.sims: run all + report.html (claims, verdicts, figures), the
regression gate (compare), sweeps, and the `rnsqp run` commands. Imports flow cli -> jobs -> sims -> tasks -> engine."""
