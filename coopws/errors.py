"""The one error type users see: bad input, reported as one line naming the field and the value."""


class InputError(ValueError):
    """Bad user input (robot file, CLI argument, point, study config).

    ``where`` names the file/row/field, ``value`` the offending value; ``str()`` is the
    one-line message the CLI prints before exiting with status 2.
    """

    def __init__(self, where: str, value, problem: str):
        self.where, self.value, self.problem = where, value, problem
        got = "" if value is None else f" (got {value!r})"
        super().__init__(f"{where}: {problem}{got}")
