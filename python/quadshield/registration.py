"""Registers the Gymnasium ids of DESIGN.md §6."""
import gymnasium

def register_envs() -> None:
    pass
