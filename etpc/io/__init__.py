"""Outputs shared by the linear simulator and the test-bed: MCAP recording, figures, progress
bars, per-sample CSV logs and the run-output options of the CLI.

Nothing here imports MuJoCo; mcap and matplotlib are imported only when a run writes with them.

Modules
-------
recording    MCAP recorder and reader of etpc runs
figures      roll/input traces drawn with matplotlib (Agg)
progress     tqdm progress observer
csvlog       per-sample CSV logs (``--log``, ``log-RUN.csv``), full precision
csvfmt       the compiled number formatting of csvlog (numba; imported only to compile it)
run_options  ``--mcap``, ``--plot``, ``--quiet`` shared by every command that runs a scenario
"""

__all__: list[str] = []
