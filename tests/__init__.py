"""Test package (imports of the shared helpers go through it)."""
