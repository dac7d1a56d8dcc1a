"""Failures of a running simulation (as opposed to :class:`fsi.case.CaseError`,
which is a bad case found before any work)."""


class RunFailure(RuntimeError):
    """A run that cannot go on: says what went wrong, where and when.

    ``what``: a short cause ("NaN in the fluid", "Newton did not converge", ...);
    ``where``: a particle index and position, a structural node, ...;
    ``time``: the simulated time of the step that failed.
    """

    def __init__(self, what: str, where: str = "", time: float | None = None):
        self.what, self.where, self.time = what, where, time
        msg = what
        if where:
            msg += f" at {where}"
        if time is not None:
            msg += f" (t = {time:.6g} s)"
        super().__init__(msg)
