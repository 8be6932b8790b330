class UserError(Exception):
    """An error the user can fix; its message is one sentence saying what is wrong and what to do.

    The command line prints it without a traceback.
    """


class NonFiniteLoss(UserError):
    """A loss became NaN or infinite; training stops before the next checkpoint can be overwritten."""
