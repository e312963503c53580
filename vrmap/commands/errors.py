"""The one error a command raises for bad input."""


class CliError(Exception):
    """Bad input; the message is one line naming the file or option and the problem."""
