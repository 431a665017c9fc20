"""The command-grasp dataset: generation from the simulation, the on-disk index, torch views.

- ``generate``: ``python -m cgnet.data.generate --out DIR ...`` renders and labels scenes.
- ``records``: the directory layout and the per-scene JSONL record.
- ``dataset``: ``CommandGraspDataset`` (one item per scene) and ``CommandGraspSamples``
  (one item per command, for evaluation).
- ``augment``: seeded flips, quarter turns, shifts and colour jitter that move the grasps.
- ``card``: ``python -m cgnet.data.card --data DIR`` writes docs/data_card.md.
"""
