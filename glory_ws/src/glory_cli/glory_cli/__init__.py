"""A ros2cli-compatible ``ros2`` command line for Glory's pip-wheel install."""


def interrupted(exc: BaseException | None) -> bool:
    """``exc`` is a Ctrl-C, or an error a Ctrl-C caused: a KeyboardInterrupt raised while an
    extension module was being imported comes out as that import's error (numpy's C core:
    an ImportError "from" it, ci26), so the chain is searched."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False
