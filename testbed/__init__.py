"""MuJoCo test-bed of the Quanser 3-DOF Hover (paper, Section 7).

The package is light to import: MuJoCo is imported only by the modules that need it
(:mod:`testbed.model`, :mod:`testbed.plant`, :mod:`testbed.render`).

Modules
-------
schema       the ``[testbed]`` scenario section and the built-in experiments
model        finding, editing and loading the MJCF of ``models/``
plant        the plant as the hardware presents it (mixer, motors, encoders, local loops)
hover_rules  the Hover's constants and scalar rules in plain Python (no numba)
loop         the test-bed sample compiled (numba): encoders, local loops, MuJoCo steps
identify     least-squares identification of the roll model
experiments  variants of a scenario and their runs through ``etpc``'s closed loop
metrics      roll-tracking figures (settling time, overshoot, IAE, ...)
render       offscreen rendering (EGL, OSMesa fallback), video and snapshots
regression   roll-tracking regression: calibration, ensembles, baseline file, paired test
regress_cli  ``etpc testbed regress``

Recording, figures and progress (docs/recording.md): recording, figures, paper_figures,
report_cli, run_options, progress (the TOML writer they use is ``etpc.toml_dump``).
cli          ``etpc testbed``
"""

__all__ = []
