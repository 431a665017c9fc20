import numpy as np

from benchmarks.support_context import repaint_supports
from robots.camera import CameraConfig, Frame


def test_repaint_supports_paints_only_the_supports_in_the_table_colour():
    seg = np.zeros((6, 6), np.int32)  # body 0: the table
    seg[1:5, 1:5] = 3  # the support
    seg[2:4, 2:4] = 4  # the object on it
    rgb = np.zeros((6, 6, 3), np.uint8)
    rgb[seg == 0], rgb[seg == 3], rgb[seg == 4] = (200, 180, 160), (20, 90, 30), (240, 10, 10)
    frame = Frame(rgb, np.ones((6, 6), np.float32), seg, CameraConfig())
    out = repaint_supports(frame, [3], table_id=0)
    assert (out.rgb[seg == 3] == (200, 180, 160)).all()
    assert np.array_equal(out.rgb[seg != 3], rgb[seg != 3])
    assert np.array_equal(frame.rgb, rgb)  # the input frame is left as it was
    assert np.array_equal(repaint_supports(frame, [], table_id=0).rgb, rgb)
