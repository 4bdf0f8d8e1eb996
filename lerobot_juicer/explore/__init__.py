"""Exploration: ScalingUp's LLM-guided data generation. A task tree (`tree`) with a success check at
every node is run by the executor (`executor`) with verify & retry on the skills (`skills`), which
drive the env through the experts' 6-DoF primitives; `oracle` holds the hand-written trees."""
