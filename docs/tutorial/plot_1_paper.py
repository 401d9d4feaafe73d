"""
Reproducing the paper
=====================

placeholder
"""
import rrr_analysis as rrr

print(rrr.__version__)
