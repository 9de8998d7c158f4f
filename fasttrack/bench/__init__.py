"""Benchmarks: each module defines run(args) and prints a table of medians and ratios."""
