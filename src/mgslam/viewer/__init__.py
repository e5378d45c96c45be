"""L7: the web viewer (viser). ``mgslam view`` shows a finished run or a PLY file
(:mod:`.run_view`); ``mgslam run --viewer`` shows a run as it goes (:mod:`.live`, an observer of
the pipeline's events, never imported by tracking or mapping). viser is an optional dependency
(``pip install 'mgslam[viewer]'``); only :mod:`.server` imports it.
"""
