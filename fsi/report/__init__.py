"""``python -m fsi.report`` — the validation report: error against run time.

    python -m fsi.report [validation] [--spacings 4,2,1] [--gate-spacings 4,2,1] [--ranks 2]
                         [--runs runs] [--out report]
    python -m fsi.report studies      # damping study (zeta = 0, 2, 5, 8 %), what limits the Antoci
                                      # comparison, the load on the gate, cost vs |d| (Fig. 15)
    python -m fsi.report stability    # the stability envelope
    python -m fsi.report convergence  # each fluid model against its own refinement (Antoci gate,
                                      # obstacle, dam break), two-error work-precision, the Antoci
                                      # input band, the flow at the tip, pressure noise
    python -m fsi.report lifting_gate # the dam break through a lifting gate (walls that move)
    python -m fsi.report all

The package: ``runner`` runs (or reuses, or resumes) the cases in ``RUNS/<case>/<label>/``;
``reference`` reads the reference data in the repository's ``validation/`` and measures errors
against them; ``plots`` draws the figures; ``sections`` holds the report's sections, one module
per subcommand (how to add one: its docstring); ``cli`` puts them together into Markdown with
PNG figures in ``OUT/``.
"""
from fsi.report.cli import main

__all__ = ["main"]
