"""The one error type the CLI turns into a one-line message."""


class ExploreNavError(Exception):
    """A user-facing problem: bad input, missing file, impossible argument.

    The message must name the thing at fault; the CLI prints it on one line
    and exits with status 2, with no traceback.
    """


def describe_validation_error(err) -> str:
    """The first problem of a pydantic ValidationError as `dotted.path: message`."""
    e = err.errors()[0]
    where = ".".join(str(p) for p in e["loc"]) or "<top level>"
    msg = "unknown key" if e["type"] == "extra_forbidden" else e["msg"]
    return f"{where}: {msg}"
