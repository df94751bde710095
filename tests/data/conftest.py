"""The tiny dataset fixture lives in tests/conftest.py (shared with the navigation tests)."""
