"""In-betweening methods behind one interface (:class:`tweenkit.methods.base.Method`)."""

from __future__ import annotations

import functools
import threading
from pathlib import Path

from tweenkit.errors import UsageError
from tweenkit.methods.base import Keyframes, Method
from tweenkit.methods.baselines import Cubic, Lerp, Slerp, ZeroVelocity

BASELINES = {"zerovel": ZeroVelocity, "lerp": Lerp, "slerp": Slerp, "cubic": Cubic}
# Every method ``complete`` takes. "auto" is whichever of TWTR (where a retarget map fits), cubic and
# SLERP fills the clip's own held-out keys best: the pipeline chooses it per clip (tweenkit.pipeline).
METHOD_NAMES = ("zerovel", "lerp", "slerp", "cubic", "twtr", "auto")
AUTO = "auto"
DEFAULT_METHOD = "cubic"  # what `complete` uses unless told: twtr once it never does worse than cubic on other studios (issue #45, docs/rules/gate.txt)


def check_method(name: str | None) -> None:
    """A usage error naming the choices unless ``name`` is a method ``complete`` takes (None: the default)."""
    if name is not None and name not in METHOD_NAMES:
        raise UsageError(f"unknown method {name!r} (choose from {', '.join(METHOD_NAMES)})")


def get_method(name: str, checkpoint: str | Path | None = None, runtime: str = "onnx") -> Method:
    """The method called ``name``; ``checkpoint`` selects TWTR weights (default: the packaged model),
    ``runtime`` what runs them (``onnx``: ONNX Runtime, ``torch``)."""
    check_method(name)
    if name in BASELINES:
        return BASELINES[name]()
    if name == "twtr":
        return _twtr(_key(checkpoint), runtime)
    raise UsageError("auto chooses a method for each clip: it is for complete, not here")


_LOADING = threading.Lock()
_LOADED: set[tuple[str | None, str]] = set()  # (checkpoint, runtime) of every TWTR this process holds


def _key(checkpoint: str | Path | None) -> str | None:
    return str(Path(checkpoint).resolve()) if checkpoint else None


def _twtr(checkpoint: str | None, runtime: str) -> Method:
    with _LOADING:  # a load already under way (preload) is waited for, not repeated
        method = _load_twtr(checkpoint, runtime)
    _LOADED.add((checkpoint, runtime))
    return method


@functools.lru_cache(maxsize=4)
def _load_twtr(checkpoint: str | None, runtime: str) -> Method:
    """TWTR is loaded once per process, checkpoint and runtime (a batch worker reuses it file after file)."""
    from tweenkit.methods.twtr import TwtrMethod

    return TwtrMethod.load(checkpoint, runtime)


def preload(name: str | None, checkpoint: str | Path | None = None, runtime: str = "onnx") -> None:
    """Start loading TWTR in the background when ``name`` may need it, so that its import and session
    creation overlap reading and retargeting the clip (about 40 ms of a one-file ``complete``).
    A failure is left for the call that needs the model to raise. Nothing is started when the model
    is already loaded (a batch worker's second file on: a thread a file cost it about half a millisecond)."""
    if name not in ("twtr", AUTO) or (_key(checkpoint), runtime) in _LOADED:
        return

    def load() -> None:
        try:
            get_method("twtr", checkpoint, runtime)
        except Exception:  # said again, properly, by the call that needs it
            pass

    threading.Thread(target=load, name="tweenkit-preload").start()  # not a daemon: exit waits for it (a
    # daemon thread inside ONNX Runtime session creation at exit aborted the process, exit 134, after a clean error)


__all__ = ["Keyframes", "Method", "check_method", "get_method", "preload", "METHOD_NAMES", "AUTO", "DEFAULT_METHOD", "BASELINES"]
