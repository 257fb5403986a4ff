"""Drag-free control of GRM (seed 003, chapter 4): ``od dragfree [JOB]``."""
