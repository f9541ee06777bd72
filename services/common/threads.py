"""Per-service thread limits (docs/design.md "Concurrency": four services on two cores stall if each spawns
many threads)."""

import os
import sys

_THREAD_ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def limit_threads(n: int) -> None:
    """Cap BLAS/OpenMP/llvmpipe pools and, if it is loaded or later loaded, torch's intra-op pool."""
    for name in _THREAD_ENV:
        os.environ[name] = str(n)
    if "torch" in sys.modules:
        apply_torch_threads(n)


def apply_torch_threads(n: int) -> None:
    import torch

    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
    try:
        torch.set_num_interop_threads(n)
    except RuntimeError:
        pass  # can only be set once, before any inter-op work; the intra-op cap is what matters
