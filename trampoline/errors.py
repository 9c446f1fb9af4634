"""Errors the command line reports as one line and exit code 2."""


class InputError(Exception):
    """Bad input from outside (a file, a folder, a flag). The message names the input and the problem."""
