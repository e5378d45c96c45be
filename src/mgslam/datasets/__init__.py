"""L3: RGB-D sequence loaders (TUM, Replica, ScanNet, ICL-NUIM, the shared layout) and synthetic scenes."""
