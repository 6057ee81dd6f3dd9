"""Feature images shared by several costs: channel stacks and colour handling."""
import numpy as np

from fusionstereo import Param, grey

COLOR = Param(str, "grey", "colour handling: 'grey' compares BT.601 luma; 'rgb' averages the "
              "per-channel term over R, G, B", choices=("grey", "rgb"))


def channels(image: np.ndarray, color: str) -> np.ndarray:
    """Image -> C x H x W float32 stack: one luma plane, or the colour planes."""
    if color == "rgb" and image.ndim == 3:
        return np.ascontiguousarray(np.moveaxis(image, -1, 0), dtype=np.float32)
    return grey(image)[None]
