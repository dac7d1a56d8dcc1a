"""The coupled Newton's settings have one default: the case format's (``structure.newton_tol``,
``structure.newton_max_iter``, fsi.case.schema, which imports nothing of the solvers) and the
keyword defaults of the classes that run that Newton outside a case (fsi.coupling) agree."""
from __future__ import annotations

import inspect

from fsi.case.schema import SCHEMA


def _default(fn, name):
    return inspect.signature(fn).parameters[name].default


def test_newton_defaults_agree_between_the_case_format_and_the_coupling():
    from fsi.coupling.coupler import Coupler
    from fsi.coupling.newton import StoppingTest
    from fsi.coupling.structure_step import StructureStep
    tol = SCHEMA["structure"]["newton_tol"].default
    maxit = SCHEMA["structure"]["newton_max_iter"].default
    assert _default(StoppingTest, "tol") == tol
    assert _default(StoppingTest, "maxit") == maxit
    for cls in (Coupler, StructureStep):
        assert _default(cls, "newton_tol") == tol, cls.__name__
        assert _default(cls, "newton_max_iter") == maxit, cls.__name__
