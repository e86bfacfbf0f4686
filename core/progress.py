"""Progress and cancel for long core computations: a callback `progress(fraction)` that may
return False to stop, which core functions turn into Cancelled."""


class Cancelled(Exception):
    """Raised when a progress callback asks to stop."""


def report(progress, fraction):
    if progress is not None and progress(fraction) is False:
        raise Cancelled()
