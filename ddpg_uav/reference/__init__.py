"""What a policy is measured against: the minimum-time optima and the hand-written baseline policies."""
