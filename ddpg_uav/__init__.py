"""DDPG for UAV maneuvering decisions under endpoint constraints (EUCASS 2019-419)."""
