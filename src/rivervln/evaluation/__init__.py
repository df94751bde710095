"""Evaluation: offline language/phase/grounding metrics (closed-loop metrics and tables come later)."""
