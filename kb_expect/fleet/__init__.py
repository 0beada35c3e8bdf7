"""Fleet-scale offline work: many worlds and logs at once (``kb-expect batch``), on a local
process pool or on Ray.

* :mod:`~kb_expect.fleet.executor`: the executor contract (one outcome per item as it
  finishes, a lost worker retried once) and :func:`~kb_expect.fleet.executor.in_order`;
* :mod:`~kb_expect.fleet.process` and :mod:`~kb_expect.fleet.ray_executor`: the two
  executors; :mod:`~kb_expect.fleet.workers`: workers that die with their parent;
* :mod:`~kb_expect.fleet.inputs`: folders, globs and manifests;
  :mod:`~kb_expect.fleet.batch`: one input checked or replayed, as one line;
  :mod:`~kb_expect.fleet.run`: the whole batch, its outputs and ``--resume``;
  :mod:`~kb_expect.fleet.summary`: the CSV summary and the distribution plot.

Nothing here imports Ray or matplotlib until it is used.
"""
