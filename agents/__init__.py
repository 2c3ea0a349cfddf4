"""Policies that choose the internal motions (baselines and learned); filled by the env issue."""
