"""Benchmarks (commands, not tests): ``python -m ddpg_uav.bench.env`` (``make bench-env``) and
``python -m ddpg_uav.bench.agent`` (``make bench-agent``). Each prints a table and can write its dict as JSON."""
