"""Test helper: two blobs the same in every field (``Blob`` holds arrays, so it has no ``==``)."""

import numpy as np

from ivr_pin.vision.blob import Blob


def same_blob(a: Blob, b: Blob) -> bool:
    """Whether ``a`` and ``b`` agree exactly: colour, area, box, centroid, outline and fits."""
    return (
        a.colour == b.colour
        and a.area == b.area
        and a.bbox == b.bbox
        and np.array_equal(a.centroid, b.centroid)
        and np.array_equal(a.contour, b.contour)
        and a.radius == b.radius
        and a.circle_fill == b.circle_fill
    )
