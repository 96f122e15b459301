"""The paper's experiments on the harness (planning/harness), each a module of its own:

- `simulated`: section 4.1, the simulated dynamics (+ `pomcp_budget`, `simulated_report`);
- `robot`: section 4.2's analysis (the Drake episodes run in sessions/experiment_robot.py);
- `calibration`: section 4.2's "estimating initial parameters" - the fit, the params file,
  the report and figures (the Drake trials run in sessions/calibrate.py).

Nothing here imports Drake.
"""
