"""Comparing saved results: metrics, gates, figures and report pages. Reads runs; never
solves (nothing here imports :mod:`reports.runner`)."""
