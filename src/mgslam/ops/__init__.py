"""L2: the only importer of :mod:`mgslam._core`; each native op has a pure numpy/torch twin here."""
