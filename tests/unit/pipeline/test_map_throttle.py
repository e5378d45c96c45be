"""MapThrottle: at most one map copy per interval, every final one, a failing copy skipped."""

from mgslam.pipeline.events import MapThrottle, MapUpdated


def _event(n: int, *, final: bool = False, fail: bool = False) -> MapUpdated:
    def snapshot():
        if fail:
            raise RuntimeError("mapper gone")
        return f"map {n}"

    return MapUpdated(n, n, snapshot, final=final)


def test_one_copy_per_interval_and_every_final_one(caplog):
    now = [0.0]
    throttle = MapThrottle(every_s=3.0, clock=lambda: now[0])
    taken = []
    for step in range(10):  # an update every second
        now[0] = float(step)
        taken.append(throttle.take(_event(step)))
    assert [t for t in taken if t is not None] == ["map 0", "map 3", "map 6", "map 9"]
    assert throttle.take(_event(10, final=True)) == "map 10"  # 1 s after the last copy, but final
    now[0] = 20.0
    assert throttle.take(_event(11, fail=True)) is None
    assert "copying the map for an observer failed" in caplog.text
