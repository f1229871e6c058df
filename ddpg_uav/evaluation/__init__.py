"""Evaluation: test episodes, their reports and figures, videos and Tacview replays."""
