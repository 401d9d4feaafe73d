"""Robustness studies: designs, batch runs, and their summaries, figures and pages."""
