"""Exception types.

Errors a user can cause (bad files, bad options) are :class:`InputError` subclasses whose message
names the file or field; the CLI prints them as one line and exits with code 2. A
:class:`ValidationError` means a solver returned a wrong solution: that is a bug, never user error.
"""


class InputError(ValueError):
    """Bad input from the user: the message names the file or field at fault."""


class InstanceError(InputError):
    """A malformed instance file or an invalid instance parameter."""


class ResourceError(InputError):
    """An input too large for this machine, found before trying: the message names the file or
    field, the memory it would take and what is available."""


class SolverError(InputError):
    """An unknown solver, backend or option, or an option value out of range."""


class ValidationError(AssertionError):
    """A solution failed the independent validator (a solver bug)."""


class InternalError(AssertionError):
    """A proof contradicted by a validated solution: a lower bound above a solution's cost, or
    "infeasible" with a solution in hand. Always a bug in a model, cut or bound, never reported
    as a result."""
