"""Collect-and-infer: roll a policy out in the env and keep its successful episodes."""
