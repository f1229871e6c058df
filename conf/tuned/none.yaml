# @package _global_
# tuned=none: the package defaults (Lillicrap et al.'s settings) for any task, without the per-task tuning.
