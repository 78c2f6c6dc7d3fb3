"""In-betweening methods behind one interface (:class:`tweenkit.methods.base.Method`)."""
from __future__ import annotations

from pathlib import Path

from tweenkit.errors import UsageError
from tweenkit.methods.base import Keyframes, Method
from tweenkit.methods.baselines import Lerp, Slerp, ZeroVelocity

BASELINES = {"zerovel": ZeroVelocity, "lerp": Lerp, "slerp": Slerp}
METHOD_NAMES = ("zerovel", "lerp", "slerp", "twtr")


def get_method(name: str, checkpoint: str | Path | None = None) -> Method:
    """The method called ``name``; ``checkpoint`` selects TWTR weights (default: the packaged model)."""
    if name in BASELINES:
        return BASELINES[name]()
    if name == "twtr":
        from tweenkit.methods.twtr import TwtrMethod

        return TwtrMethod.load(checkpoint)
    raise UsageError(f"unknown method {name!r} (choose from {', '.join(METHOD_NAMES)})")


__all__ = ["Keyframes", "Method", "get_method", "METHOD_NAMES", "BASELINES"]
