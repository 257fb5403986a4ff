"""Estimators and applications: jobs, command line (``od``), and later the estimators."""
