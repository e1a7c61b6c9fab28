"""Access to the compiled core ``empt._empt`` with a clear error when a build lacks a function."""

from __future__ import annotations


def core(function: str):
    """The named function of the compiled core, or a clear error if this build lacks it.

    Looked up on every call, so that tests can stand in for the core's functions.
    """
    try:
        from . import _empt
    except ImportError as exc:  # pragma: no cover - depends on the build
        raise ImportError(
            "empt's compiled core (empt._empt) is not built: run `maturin develop` in the "
            "source tree or install a wheel"
        ) from exc
    fn = getattr(_empt, function, None)
    if fn is None:
        raise NotImplementedError(f"this build of empt._empt has no {function}()")
    return fn
