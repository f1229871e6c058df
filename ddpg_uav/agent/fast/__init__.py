"""The agent's speed paths: the same maths as ``agent/ddpg.py``, in fewer operations or on faster kernels.

  manual.py       the hand-derived update strategy (``agent.gradients``), behind ``ddpg.UpdateStrategy``
  manual_grad.py  the actor's and critic's forward and backward passes written out by hand
  products.py     which kernels multiply those passes' matrices: torch's, or oneDNN's (``agent.onednn_min_width``)
  adam.py         one Adam step from given gradients (the fused kernel, no ``.grad`` fields), gradient clipping
  precision.py    bfloat16 autocast for the update (``agent.precision``)
  threads.py      how many torch threads a run uses (``train.torch_threads``)

Each is measured in docs/performance.md; none changes a result except where its docstring says so (oneDNN's
products and bfloat16 round differently). Import the modules themselves: this package imports nothing, so that
``hyperparams.py`` can import ``manual_grad`` while ``manual.py`` imports ``hyperparams``.
"""
