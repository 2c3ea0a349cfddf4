"""Adapters for RL libraries that need more than the Gymnasium / PettingZoo APIs.

Each module imports its library at import time and is never imported by ``rcdpr_env``
itself, so the package works without any of them.
"""
