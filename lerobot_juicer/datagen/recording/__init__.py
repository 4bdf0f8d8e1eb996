"""Recording contracts: what an episode is (`Episode`, `Frame`, provenance), the `Expert` and
`EpisodeProducer` protocols, and the recorder that steps an expert in the env."""
