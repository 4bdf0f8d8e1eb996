"""JUICER's backward trajectory augmentation: perturb at a bottleneck, reverse into a correction, keep
what rejoins the demonstration."""
