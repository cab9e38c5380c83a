"""Recorded takes fused whole, in Python around the compiled `mvmocap.Fuser`: `association` (which
body tracks are one person) and `takes` (a take's persons fused with every method, measured)."""
