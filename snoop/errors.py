"""Errors that the command line turns into one-line messages and exit codes, and the
exit codes themselves (README, "Commands"): the only place they are defined."""

EXIT_OK = 0                 # done, nothing found
EXIT_FOUND = 1              # gross errors found and eliminated
EXIT_INPUT = 2              # bad input or a bad option value
EXIT_ADJUSTMENT = 3         # the adjustment failed (datum defect, divergence)
EXIT_INTERNAL = 4           # internal error (a bug); in a batch also a time-out or a dead worker
EXIT_INTERRUPTED = 130      # Ctrl-C


def one_line(text: str) -> str:
    """``text`` with every character that would break the line or hide in it (control
    characters, form feeds, line separators, a BOM) escaped as ``\\x0c``: messages
    quote the user's fields, and must stay one line."""
    return "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)


class SnoopError(Exception):
    """Base class; ``exit_code`` is what the command line returns."""

    exit_code = 1


class InputError(SnoopError):
    """Bad input: names the file, the line (1-based, or None) and what is wrong. Exit 2."""

    exit_code = EXIT_INPUT

    def __init__(self, path, line, message):
        self.path, self.line, self.message = one_line(str(path)), line, one_line(message)
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {self.message}")


class AdjustmentError(SnoopError):
    """The adjustment cannot be made (datum defect, divergence, no redundancy). Exit 3."""

    exit_code = EXIT_ADJUSTMENT


class DatumDefect(AdjustmentError):
    """The normal equations are singular: ``parameters`` names what is not determined."""

    def __init__(self, message, parameters=()):
        self.parameters = list(parameters)
        super().__init__(message)


class UsageError(SnoopError):
    """A bad command-line value. Exit 2."""

    exit_code = EXIT_INPUT
