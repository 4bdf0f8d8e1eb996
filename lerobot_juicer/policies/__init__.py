"""Policies shipped by lerobot-juicer; each registers its config when its configuration module is imported."""
