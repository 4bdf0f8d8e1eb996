"""Episodes to a standard LeRobotDataset v3: the shared generation runner, per-episode parts and their
writer process, the merge, the dataset card, the Hub push and the env sidecar."""
