"""The one exception hierarchy of bcbs_ros.

Exceptions are for caller mistakes (bad input); numerical failure of a solve is a
status on the result (:class:`bcbs_ros.core.solver.SolveStatus`), never an exception.
"""


class BcbsError(Exception):
    """Base class of every error raised by bcbs_ros."""


#: Longest rendering of an offending value in a message: a hostile input (a YAML alias
#: bomb, a huge array) must not turn into a megabyte log line.
MAX_VALUE_CHARS = 200


def _short_repr(value) -> str:
    text = repr(value)
    if len(text) > MAX_VALUE_CHARS:
        text = f"{text[:MAX_VALUE_CHARS]}... ({len(text)} characters)"
    return text


class InvalidInputError(BcbsError, ValueError):
    """An input value is out of its domain. The message names the field and the value."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field} = {_short_repr(value)}: {reason}")


class ScenarioError(InvalidInputError):
    """A scenario file (YAML) is malformed; ``field`` is the dotted key path."""


class PlanFormatError(InvalidInputError):
    """A plan or trigger message does not match the layout in ``msg_schemas/``."""
