"""Tests of the documentation: its tutorials, generated parts and built site."""
