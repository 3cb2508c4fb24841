"""Campaigns: the method's benchmark as one reproducible command (``rtaa bench``).

- `rtaa.bench.grid`: the grid of rollouts (`Campaign`, `RolloutKey`), campaign files;
- `rtaa.bench.methods`: the compared methods by name (`METHODS`);
- `rtaa.bench.rollout`: one rollout, its oracle labels and its record;
- `rtaa.bench.metrics`: the per-rollout metric definitions (detection, FRR);
- `rtaa.bench.executors`: serial, process pool and Ray, one interface;
- `rtaa.bench.campaign`: run a grid into a results directory, resumably;
- `rtaa.bench.report`: tables and figures from ``rollouts.jsonl``.
"""
