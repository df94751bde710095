"""Evaluation: offline metrics (language, phase, grounding; Table I), the closed-loop evaluation and its
tables, DAgger, and the episodes' exports and live view."""
