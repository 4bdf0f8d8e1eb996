"""Test doubles (a pose-holding expert, a random CLIP text encoder) for tests and benchmarks; no product
code imports them."""
