"""In-betweening methods behind one interface (:class:`tweenkit.methods.base.Method`)."""
from __future__ import annotations

import functools
import threading
from pathlib import Path

from tweenkit.errors import UsageError
from tweenkit.methods.base import Keyframes, Method
from tweenkit.methods.baselines import Cubic, Lerp, Slerp, ZeroVelocity

BASELINES = {"zerovel": ZeroVelocity, "lerp": Lerp, "slerp": Slerp, "cubic": Cubic}
METHOD_NAMES = ("zerovel", "lerp", "slerp", "cubic", "twtr")  # and "auto" in complete: TWTR, cubic or SLERP, whichever the clip's keys favour


def check_method(name: str | None) -> None:
    """A usage error naming the choices unless ``name`` is a method ``complete`` takes (None: the default)."""
    if name is not None and name not in BASELINES and name not in ("twtr", "auto"):
        raise UsageError(f"unknown method {name!r} (choose from {', '.join((*METHOD_NAMES, 'auto'))})")


def get_method(name: str, checkpoint: str | Path | None = None, runtime: str = "onnx") -> Method:
    """The method called ``name``; ``checkpoint`` selects TWTR weights (default: the packaged model),
    ``runtime`` what runs them (``onnx``: ONNX Runtime, ``torch``)."""
    check_method(name)
    if name in BASELINES:
        return BASELINES[name]()
    if name == "twtr":
        return _twtr(str(Path(checkpoint).resolve()) if checkpoint else None, runtime)
    raise UsageError("auto chooses a method for each clip: it is for complete, not here")


_LOADING = threading.Lock()


def _twtr(checkpoint: str | None, runtime: str) -> Method:
    with _LOADING:  # a load already under way (preload) is waited for, not repeated
        return _load_twtr(checkpoint, runtime)


@functools.lru_cache(maxsize=4)
def _load_twtr(checkpoint: str | None, runtime: str) -> Method:
    """TWTR is loaded once per process, checkpoint and runtime (a batch worker reuses it file after file)."""
    from tweenkit.methods.twtr import TwtrMethod

    return TwtrMethod.load(checkpoint, runtime)


def preload(name: str | None, checkpoint: str | Path | None = None, runtime: str = "onnx") -> None:
    """Start loading TWTR in the background when ``name`` may need it, so that its import and session
    creation overlap reading and retargeting the clip (about 40 ms of a one-file ``complete``).
    A failure is left for the call that needs the model to raise."""
    if name not in ("twtr", "auto"):
        return

    def load() -> None:
        try:
            get_method("twtr", checkpoint, runtime)
        except Exception:  # said again, properly, by the call that needs it
            pass

    threading.Thread(target=load, name="tweenkit-preload", daemon=True).start()


__all__ = ["Keyframes", "Method", "check_method", "get_method", "preload", "METHOD_NAMES", "BASELINES"]
