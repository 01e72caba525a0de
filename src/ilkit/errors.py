"""The one exception type users see: its message is a complete one-line explanation."""


class IlkitError(Exception):
    """Bad input or state, explained in one line that names the file, field or value and what to do."""
