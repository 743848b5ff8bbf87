"""The one error type the command line turns into a clear line and exit status 2."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from a person: a protocol file, a participant id, a data folder, a device.

    The message names the file, the field and the fix. The CLI prints it on one line
    (no traceback) and exits with status 2; nothing already recorded is touched.
    """

    exit_code = 2

    def __init__(self, where: str, problem: str, fix: str = "") -> None:
        self.where, self.problem, self.fix = where, problem, fix
        text = f"{where}: {problem}"
        if fix:
            text += f" — {fix}"
        super().__init__(text)

    def __reduce__(self) -> tuple[type[UserError], tuple[str, str, str]]:
        # rebuilt from its three parts: a dry-run worker's error reaches the parent
        # process (pickled) as the same one-line message
        return (type(self), (self.where, self.problem, self.fix))
