"""Scripted experts for every task, composed from the shared 6-DoF primitives (`primitives/`)."""
