"""L6: the SLAM system — sequences tracking and mapping, threads, pose updates, outputs, resume."""
