"""Errors a user can cause by giving bad input (the CLI turns them into exit code 2)."""


class InputError(ValueError):
    """Bad input: a malformed file, an unknown name, an impossible parameter."""
