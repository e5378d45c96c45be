"""The mapping worker thread: consumes :mod:`~mgslam.pipeline.messages` in order and drives the Mapper."""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable

from mgslam.mapping import Mapper
from mgslam.pipeline.messages import NewKeyframe, PosesUpdated, Stop

logger = logging.getLogger(__name__)


class MappingWorker:
    """Runs :class:`~mgslam.mapping.Mapper` on its own thread.

    Messages are processed strictly in the order they were sent, so in ``offline`` mode the map
    depends only on the messages (deterministic). In ``realtime`` mode a keyframe that arrives while
    others wait gets fewer iterations (``iters_per_keyframe / (1 + backlog)``, at least
    ``min_realtime_iters``) — the final refinement catches up.

    Args:
        mapper: the mapper it owns while running.
        realtime: shorten the optimisation when a backlog builds up.
        skip_messages: number of leading messages already contained in a restored mapper state
            (``--resume``): they are counted but not applied again.
        on_keyframe_mapped: called on the worker thread after each keyframe with
            ``(n_messages_done, stats)``; the pipeline writes checkpoints from it.
    """

    def __init__(
        self,
        mapper: Mapper,
        *,
        realtime: bool = False,
        skip_messages: int = 0,
        on_keyframe_mapped: Callable[[int, dict], None] | None = None,
        min_realtime_iters: int = 5,
    ) -> None:
        self.mapper = mapper
        self.realtime = realtime
        self.min_realtime_iters = min_realtime_iters
        self._skip = int(skip_messages)
        self._on_keyframe_mapped = on_keyframe_mapped
        self._queue: queue.Queue = queue.Queue()
        self._done = 0
        self._stats: list[dict] = []
        self._error: BaseException | None = None
        self._abort = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mgslam-mapping", daemon=True)
        self._thread.start()

    @property
    def n_done(self) -> int:
        """Messages processed (or skipped on resume) so far."""
        return self._done

    @property
    def keyframe_stats(self) -> list[dict]:
        """One stats dict per keyframe mapped by this worker (Mapper.add_keyframe output + kf_id)."""
        return list(self._stats)

    @property
    def backlog(self) -> int:
        return self._queue.qsize()

    def send(self, message: NewKeyframe | PosesUpdated) -> None:
        self._raise_if_failed()
        self._queue.put(message)

    def finish(self) -> None:
        """Processes every queued message, then stops the thread; re-raises a worker error."""
        self._queue.put(Stop())
        self._thread.join()
        self._raise_if_failed()

    def abort(self) -> None:
        """Stops after the message in progress (Ctrl-C); queued messages are dropped."""
        self._abort.set()
        self._queue.put(Stop())
        self._thread.join()

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise self._error

    def _loop(self) -> None:
        try:
            while not self._abort.is_set():
                message = self._queue.get()
                if isinstance(message, Stop):
                    return
                if self._skip > 0:
                    self._skip -= 1
                    self._done += 1
                    continue
                self._handle(message)
                self._done += 1
                if isinstance(message, NewKeyframe) and self._on_keyframe_mapped is not None:
                    self._on_keyframe_mapped(self._done, self._stats[-1])
        except BaseException as exc:  # re-raised on the tracking thread by send()/finish()
            logger.exception("mapping worker failed")
            self._error = exc

    def _handle(self, message: NewKeyframe | PosesUpdated) -> None:
        if isinstance(message, PosesUpdated):
            self.mapper.apply_pose_updates(message.world_from_cam_by_kf)
            return
        iters = None
        if self.realtime and self.backlog > 0:
            full = self.mapper.config.iters_per_keyframe
            iters = max(self.min_realtime_iters, full // (1 + self.backlog))
        start = time.perf_counter()
        extra = {} if iters is None else {"n_iters": iters}
        stats = self.mapper.add_keyframe(
            message.kf_id, message.frame, message.world_from_cam, message.line_segments_px, **extra
        )
        stats = dict(stats, kf_id=message.kf_id, wall_ms=(time.perf_counter() - start) * 1e3)
        self._stats.append(stats)
