"""Fuzz tests and the regression corpus of hostile and careless input (issue 12)."""
