"""Example plugins: the log-zncc cost and the shadow condition."""
import numpy as np

from fusionstereo import Condition, Param, TermCost, decode, encode, grey, hookimpl, quantise


class LogZNCC(TermCost):
    """ZNCC of log(max(grey, floor)), as (1 + z) / 2: invariant to gain and gamma.

    The floor (not an offset, which would break both invariances) keeps black pixels finite.
    """

    name = "log-zncc"
    summary = "zero-mean NCC of log grey levels; gain- and gamma-invariant"
    invariances = frozenset({"gain", "gamma"})
    n_terms = 5
    parameters = {"floor": Param(float, 1 / 512, "grey levels below it count as it", min=1e-9)}

    def features(self, image):
        f = np.log(np.maximum(grey(image), self.floor).astype(np.float64))
        # centring changes no correlation but keeps the float32 moment sums precise
        # (a gain is then an exact no-op, a gamma an exact scaling)
        return (f - f.mean())[None].astype(np.float32)

    def terms(self, fl, fr, d, out):
        # left columns x0..x1 meet right columns x0-d..x1-d; the rest is ignored
        W = fl.shape[2]
        x0, x1 = max(0, d), min(W, W + d)
        l, r = fl[0, :, x0:x1], fr[0, :, x0 - d:x1 - d]
        out[0, :, x0:x1], out[1, :, x0:x1] = l, r
        out[2, :, x0:x1], out[3, :, x0:x1], out[4, :, x0:x1] = l * l, r * r, l * r

    def finish(self, sums, n):
        s = sums.astype(np.float64)
        vl = s[2] - s[0] ** 2 / n
        vr = s[3] - s[1] ** 2 / n
        cov = s[4] - s[0] * s[1] / n
        # one pixel, or a log spread below 1e-3 (0.1 % in intensity): no defined correlation.
        # The bound sits far above the rounding of float32 logs, so a gain cannot cross it.
        flat = (n < 2) | (vl <= 1e-6 * n) | (vr <= 1e-6 * n)
        z = cov / np.sqrt(np.maximum(vl * vr, 1e-300))
        return np.where(flat, 0.5, 0.5 * (1 + np.clip(z, -1, 1)))


class Shadow(Condition):
    """A band of lower irradiance (``depth``) with soft edges across the view."""

    name = "shadow"
    summary = "soft-edged shadow band across one view"
    parameters = {
        "position": Param(float, 0.5, "band centre across the width, 0..1", min=0.0, max=1.0),
        "width": Param(float, 0.25, "band width, fraction of the image width", min=0.01, max=1.0),
        "depth": Param(float, 0.5, "irradiance inside the band", min=0.0, max=1.0),
    }

    def apply(self, image, context):
        W = image.shape[1]
        x = np.arange(W) / max(W - 1, 1)
        edge = 1 / (1 + np.exp(-(self.width / 2 - np.abs(x - self.position)) * 40))
        field = 1 - (1 - self.depth) * edge
        lin = decode(image, "srgb")
        lin = lin * (field[None, :, None] if image.ndim == 3 else field[None, :])
        return quantise(encode(lin, "srgb"), 8)


@hookimpl
def register_costs(register):
    register(LogZNCC)


@hookimpl
def register_conditions(register):
    register(Shadow)
