"""TWTR through ONNX Runtime: the exported network (:mod:`tweenkit.model.export`) without torch.

One ``InferenceSession`` per process and file (:func:`load` is cached), on the CPU execution
provider with one thread per call: callers run batches concurrently instead, as many as
``OMP_NUM_THREADS`` says (batch workers set 1: one process per core), else the machine's cores
(on two cores, two one-thread calls at once did 10-20% more windows than one two-thread call).
The file's metadata carries the checkpoint's ``config.json``, so the model settings and the
calibration table come from the file itself.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.errors import CheckpointError
from tweenkit.model.config import TwtrConfig

METADATA_KEY = "tweenkit"  # the checkpoint's config.json, as tweenkit.model.export writes it
INPUTS = ("rot", "root", "vel", "tta", "kind", "want")  # files exported before "want" came have the first five


@dataclass
class OnnxNetwork:
    """A :class:`tweenkit.model.config.Network` run by ONNX Runtime."""

    session: object
    config: TwtrConfig
    concurrency: int = 1  # calls that may run at once, each on one thread

    wants: bool = True  # whether the file takes the "want" input

    def run(
        self,
        rot: np.ndarray,
        root: np.ndarray,
        vel: np.ndarray,
        tta: np.ndarray,
        kind: np.ndarray,
        want: np.ndarray | None = None,
    ) -> tuple[np.ndarray, ...]:
        feed = {n: np.ascontiguousarray(x, dtype=np.float32) for n, x in zip(INPUTS, (rot, root, vel, tta))}
        feed["kind"] = np.ascontiguousarray(kind, dtype=np.int64)
        if self.wants:
            feed["want"] = np.ascontiguousarray(kind == 1 if want is None else want, dtype=bool)
        return tuple(self.session.run(None, feed))


def threads() -> int:
    """How many one-thread calls may run at once: ``OMP_NUM_THREADS`` where set, else the CPU count."""
    try:
        return max(1, int(os.environ["OMP_NUM_THREADS"]))
    except (KeyError, ValueError):
        return os.cpu_count() or 1


@functools.lru_cache(maxsize=4)
def _session(path: str):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.enable_cpu_mem_arena = (
        False  # activations freed after each call, not kept in a growing arena (a long clip peaked 50 MB lower)
    )
    options.log_severity_level = 3  # errors only: no notices on stderr
    return ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])


def load(path: str | Path) -> tuple[OnnxNetwork, dict]:
    """The network in the ONNX file at ``path`` and its checkpoint info (``config.json``'s contents)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError("no such ONNX model", path)
    try:
        session = _session(str(path.resolve()))
    except Exception as e:  # onnxruntime raises its own exception types, one per failure kind
        raise CheckpointError(f"not an ONNX model ONNX Runtime can run ({str(e).splitlines()[0][:200]})", path) from None
    raw = session.get_modelmeta().custom_metadata_map.get(METADATA_KEY)
    try:
        info = json.loads(raw)
        config = TwtrConfig.from_dict(info["model"])
    except (TypeError, ValueError, KeyError) as e:
        raise CheckpointError(f"not a tweenkit TWTR model: its metadata has no TWTR config ({e})", path) from None
    names = [i.name for i in session.get_inputs()]
    if names not in (list(INPUTS), list(INPUTS[:-1])):
        raise CheckpointError(f"not a tweenkit TWTR model: its inputs are {', '.join(names)}", path)
    return OnnxNetwork(session, config, threads(), wants="want" in names), info
