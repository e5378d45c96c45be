"""L1: reading and writing files: TUM trajectories, images, PLY, checkpoints."""
