"""`UserError`: a problem the user can fix (a missing dataset, a busy port); commands print it as one line."""


class UserError(Exception):
    """Raised with a message that says what is wrong and what to do next; never a bug."""
