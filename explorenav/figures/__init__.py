"""`explorenav figures`: every paper figure, drawn from measured results."""
