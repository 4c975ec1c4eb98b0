"""One camera's coloured regions of the last :func:`~ivr_pin.vision.segmentation.find_blobs`
call, and their blobs: what lets a region that repeats keep its blobs."""

from collections.abc import Hashable

from ivr_pin.vision.blob import Blob


class BlobMemory:
    """One camera's coloured regions of the last :func:`~ivr_pin.vision.segmentation.find_blobs`
    call, and their blobs.

    A region's blobs are a function of its window's pixels alone (the hue classes there, the
    region's outline, the window's place in the image, the colours and least area asked for):
    where all of these are the same as in the last call, ``find_blobs`` takes the blobs made
    then (the same objects) instead of segmenting the region again. That is most frames for
    what does not move: the yellow sphere on the base, the blue one turning in place, a target
    standing still. Only the last call's regions are kept.

    A call goes: :meth:`start_call` with the call's settings; then for each region
    :meth:`recall` (the blobs the last call made of a region with the same key) and
    :meth:`keep` (what this call made of it, for the next call). The keys are the caller's:
    anything hashable that determines a region's blobs.
    """

    def __init__(self) -> None:
        self._settings: Hashable | None = None
        self._last: dict[Hashable, tuple[Blob, ...]] = {}
        self._now: dict[Hashable, tuple[Blob, ...]] = {}

    def start_call(self, settings: Hashable) -> bool:
        """Begin a call with these settings (e.g. the colours and least area asked for).

        Returns:
            Whether the last call was made with the same settings, so that its regions can be
            recalled (otherwise none are, and this call need not keep any).
        """
        same = self._settings == settings
        self._last = self._now if same else {}
        self._settings, self._now = settings, {}
        return same

    def recall(self, key: Hashable) -> tuple[Blob, ...] | None:
        """The blobs the last call made of the region with ``key``, or ``None``."""
        return self._last.get(key)

    def keep(self, key: Hashable, blobs: tuple[Blob, ...]) -> None:
        """Remember that this call made ``blobs`` of the region with ``key``."""
        self._now[key] = blobs
