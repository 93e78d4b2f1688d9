"""The Monte Carlo study: runner, batched solvers, report, plot (on top of calib's core)."""
