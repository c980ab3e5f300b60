"""Synthesis: random streams, the event timeline and per-eye curves (numpy only, no USD)."""
