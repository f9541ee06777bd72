"""The learned planner: SmolLM2 with a LoRA adapter trained on the symbolic expert's decisions.

- ``world.py``: a ground-truth world of each task family that runs the expert's steps with the
  sim's disturbances and answers with the feedback an episode sends (violations, the sim's
  refusal reasons, failed success checks);
- ``phrasings.py``: free-form phrasings of each goal and the candidate canonical goals of a scene;
- ``dataset.py``: ``doremi planner dataset``: planning and grounding examples, split by seed,
  objects and phrasing, with a checksum;
- ``train.py``: ``doremi planner train`` (LoRA, one CPU thread, on the short prompt of
  ``backends/hf/short_prompt.py``); ``evaluate.py``: ``doremi planner eval``.

The committed adapter lives in ``adapter/`` with the JSON record of how it was trained.
"""
