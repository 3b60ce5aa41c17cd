"""The one exception hierarchy of bcbs_ros.

Exceptions are for caller mistakes (bad input); numerical failure of a solve is a
status on the result (:class:`bcbs_ros.core.solver.SolveStatus`), never an exception.
"""


class BcbsError(Exception):
    """Base class of every error raised by bcbs_ros."""


class InvalidInputError(BcbsError, ValueError):
    """An input value is out of its domain. The message names the field and the value."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {value!r}: {reason}")


class ScenarioError(InvalidInputError):
    """A scenario file (YAML) is malformed; ``field`` is the dotted key path."""


class PlanFormatError(InvalidInputError):
    """A plan or trigger message does not match the layout in ``msg_schemas/``."""
