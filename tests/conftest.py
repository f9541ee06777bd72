"""Process-wide test settings: offscreen MuJoCo on the CPU, one thread per library, no hub access."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
# The orchestration, sim and evaluation tests assert exact episodes of the rule planner, the
# deterministic reference; the default planner (hf, the fine-tuned SmolLM2) is the subject of
# tests/planner and of the end-to-end tests that unset this (tests/orchestrator/test_end_to_end.py).
os.environ.setdefault("PLANNER_BACKEND", "symbolic")
for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "LP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
