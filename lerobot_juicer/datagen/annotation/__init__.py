"""Bottleneck annotation: the `bottleneck` dataset column, automatic proposals from the recorded
simulation, and the local review page (`web.py` + `static/`)."""
