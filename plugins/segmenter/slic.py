"""SLIC superpixels (Achanta et al., TPAMI 2012) as numba kernels.

k-means in (L, a, b, x, y) restricted to a 2S x 2S window around each centre, S the grid
step, distance sqrt(dc^2 + (ds / S)^2 m^2); then small disconnected fragments are merged
into a neighbour, as in the authors' implementation.
"""
import threading

import cv2
import numpy as np

from fusionstereo.matching.jit import load_numba, njit, prange

_LAB_TABLES: list[threading.Thread] = []      # the thread that had OpenCV fill them
_LAB_LOCK = threading.Lock()


def prepare_lab() -> None:
    """Have OpenCV fill its CIELAB tables in a thread of its own, once a process: its first
    conversion does (0.05 to 0.09 s, the GIL let go), where a match's start leaves a core
    idle. OpenCV fills them unguarded, so ``slic`` waits for that thread before it converts."""
    with _LAB_LOCK:
        if not _LAB_TABLES:
            thread = threading.Thread(target=cv2.cvtColor, name="fusionstereo-lab", daemon=True,
                                      args=(np.zeros((1, 1, 3), np.float32), cv2.COLOR_RGB2Lab))
            thread.start()
            _LAB_TABLES.append(thread)


@njit(cache=True, nogil=True)
def _band_lists(centers, order, step, H, bands):
    """The centres whose window meets each band of rows, in ``order``: band b's are
    listed[start[b]:start[b + 1]]. Each band testing every centre cost a time that does not
    grow with the image: bands x centres tests, both fixed by the count (about 47 000 a call
    at 585 x 395 with 1500 centres, beside some 38 000 rows of windows)."""
    K = order.size
    counts = np.zeros(bands + 1, np.int64)
    first = np.empty(K, np.int64)
    last = np.empty(K, np.int64)
    for j in range(K):
        cy = centers[order[j], 3]
        y0, y1 = max(0, int(cy - step)), min(H, int(cy + step) + 1)
        # band b holds rows [b * H // bands, (b + 1) * H // bands); row y is in band
        # ((y + 1) * bands - 1) // H
        first[j] = ((y0 + 1) * bands - 1) // H if y0 < y1 else 0
        last[j] = (y1 * bands - 1) // H if y0 < y1 else -1
        for b in range(first[j], last[j] + 1):
            counts[b + 1] += 1
    start = np.cumsum(counts)
    listed = np.empty(start[bands], np.int64)
    fill = start[:bands].copy()
    for j in range(K):
        for b in range(first[j], last[j] + 1):
            listed[fill[b]] = order[j]
            fill[b] += 1
    return start, listed


@njit(cache=True, nogil=True, parallel=True)
def _assign(L, A, B, centers, order, step, wsp, labels, dist, bands):
    """Each pixel to the nearest centre among those whose 2S x 2S window holds it, ties to
    the lower centre (the sequential loop's answer, whatever the order of the visits).
    Bands of rows run in parallel; within a band the centres are visited in ``order``,
    column by column of the seed grid, so that the pixels in use at a time are a few
    windows' and not a band's whole width (which leaves the cache at a few megapixels).
    L, A, B: the colour planes (H x W), apart so that a window's row is three contiguous
    runs and the loop vectorises."""
    H, W = L.shape
    start, listed = _band_lists(centers, order, step, H, bands)
    for b in prange(bands):
        r0, r1 = b * H // bands, (b + 1) * H // bands
        for y in range(r0, r1):
            dist[y, :] = np.inf
        for j in range(start[b], start[b + 1]):
            k = listed[j]
            cy, cx = centers[k, 3], centers[k, 4]
            y0, y1 = max(r0, int(cy - step)), min(r1, int(cy + step) + 1)
            x0, x1 = max(0, int(cx - step)), min(W, int(cx + step) + 1)
            l0, a0, b0 = centers[k, 0], centers[k, 1], centers[k, 2]
            # the planes indexed in place instead of five views per window row (2 to 8 % of
            # SLIC's time), by unsigned indices: numba tests a signed one for a negative
            # value, which kept the loop from vectorising
            n = x1 - x0
            ux0 = np.uint64(x0)
            for y in range(y0, y1):
                dy = y - cy
                uy = np.uint64(y)
                for i in range(n):
                    ux = ux0 + np.uint64(i)
                    dl = L[uy, ux] - l0
                    da = A[uy, ux] - a0
                    db = B[uy, ux] - b0
                    # through int32, which AVX2 converts to float64 four at a time (int64
                    # has no vector conversion); exact, as columns fit in int32
                    dx = np.float64(np.int32(x0 + i)) - cx
                    dd = dl * dl + da * da + db * db + wsp * (dx * dx + dy * dy)
                    # selects, not a branch, and every entry stored: were the distance
                    # stored back as loaded, LLVM would drop that store and make the others
                    # a masked vector store, slow on AMD's processors (0.86 to 0.96 of the
                    # time without one). od + 0.0 is od (a distance is never -0.0), which
                    # LLVM may not assume
                    od, ol = dist[uy, ux], labels[uy, ux]
                    better = (dd < od) | ((dd == od) & (k < ol))
                    dist[uy, ux] = dd if better else od + 0.0
                    labels[uy, ux] = k if better else ol


@njit(cache=True, nogil=True, parallel=True)
def _sums(L, A, B, labels, centers, step, groups, sums):
    """sums[k] = (colour sums, y sum, x sum, count) of label k's pixels, each label's
    colours added in raster order (the order of a sequential pass, so the centres do not
    depend on the threads). A label's pixels lie within a grid step of the centre they were
    assigned to, so the labels are split into ``groups`` by the row of that centre, and a
    group reads only the rows its labels can reach: the groups run in parallel and each
    label's additions stay those of the sequential pass."""
    H, W = L.shape
    K = centers.shape[0]
    group = np.empty(K, np.int64)
    for k in range(K):
        group[k] = min(groups - 1, max(0, int(centers[k, 3] * groups / H)))
    sums[:] = 0.0
    for g in prange(groups):
        y0 = max(0, int(g * H / groups - step) - 1)
        y1 = min(H, int((g + 1) * H / groups + step) + 2)
        for y in range(y0, y1):
            lrow, crow0, crow1, crow2 = labels[y], L[y], A[y], B[y]
            x = 0
            while x < W:
                k = lrow[x]
                end = x + 1
                while end < W and lrow[end] == k:
                    end += 1
                if k >= 0 and group[k] == g:
                    # a run's colours in registers (a chain through memory otherwise), its
                    # coordinates and count at once (integers: exact)
                    s0, s1, s2 = sums[k, 0], sums[k, 1], sums[k, 2]
                    for i in range(x, end):
                        s0 += crow0[i]
                        s1 += crow1[i]
                        s2 += crow2[i]
                    sums[k, 0], sums[k, 1], sums[k, 2] = s0, s1, s2
                    n = end - x
                    sums[k, 3] += y * n
                    sums[k, 4] += (x + end - 1) * n // 2
                    sums[k, 5] += n
                x = end


@njit(cache=True, nogil=True)
def _slic_iterate(L, A, B, centers, order, step, compactness, iters, bands, groups):
    """L, A, B: float32 planes (the colours as converted; float64 arithmetic on them gives
    what float64 planes would, at two thirds of the memory traffic)."""
    H, W = L.shape
    K = centers.shape[0]
    labels = -np.ones((H, W), np.int32)
    dist = np.empty((H, W), np.float64)
    wsp = (compactness / step) ** 2
    sums = np.zeros((K, 6), np.float64)
    for _ in range(iters):
        _assign(L, A, B, centers, order, step, wsp, labels, dist, bands)
        _sums(L, A, B, labels, centers, step, groups, sums)
        for k in range(K):
            if sums[k, 5] > 0:
                for j in range(5):
                    centers[k, j] = sums[k, j] / sums[k, 5]
    return labels


@njit(cache=True)
def _enforce_connectivity(labels, min_size):
    H, W = labels.shape
    out = -np.ones((H, W), np.int32)
    qy = np.empty(H * W, np.int32)
    qx = np.empty(H * W, np.int32)
    dy4 = (-1, 0, 1, 0)
    dx4 = (0, -1, 0, 1)
    nxt = 0
    for y0 in range(H):
        for x0 in range(W):
            if out[y0, x0] >= 0:
                continue
            adjacent = -1
            for j in range(4):
                yy, xx = y0 + dy4[j], x0 + dx4[j]
                if 0 <= yy < H and 0 <= xx < W and out[yy, xx] >= 0:
                    adjacent = out[yy, xx]
            lab = labels[y0, x0]
            out[y0, x0] = nxt
            qy[0], qx[0] = y0, x0
            head, tail = 0, 1
            while head < tail:
                y, x = qy[head], qx[head]
                head += 1
                for j in range(4):
                    yy, xx = y + dy4[j], x + dx4[j]
                    if 0 <= yy < H and 0 <= xx < W and out[yy, xx] < 0 and labels[yy, xx] == lab:
                        out[yy, xx] = nxt
                        qy[tail], qx[tail] = yy, xx
                        tail += 1
            if tail <= min_size and adjacent >= 0:
                for i in range(tail):
                    out[qy[i], qx[i]] = adjacent
            else:
                nxt += 1
    return out


def slic(image: np.ndarray, n_segments: int, compactness: float = 10.0, iters: int = 10,
         sigma: float = 0.0) -> np.ndarray:
    """Label map (H x W int32, 0..n-1) of about ``n_segments`` SLIC superpixels."""
    rgb = image if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
    rgb = np.ascontiguousarray(rgb, np.float32)
    if sigma > 0:
        rgb = cv2.GaussianBlur(rgb, (0, 0), sigma)
    # numba set up before the wait for prepare_lab's thread: OpenCV fills its tables while
    # numba is imported (the first kernel of a process does it anyway)
    threads = load_numba().get_num_threads()
    for thread in _LAB_TABLES:                      # prepare_lab's, if it ran: done first
        thread.join()
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2Lab)       # float32; float64 wherever computed on
    H, W = lab.shape[:2]
    step = max(1.0, np.sqrt(H * W / max(1, n_segments)))
    ys = np.arange(step / 2, H, step)
    xs = np.arange(step / 2, W, step)
    gy, gx = np.meshgrid(ys, xs, indexing="ij")
    iy = np.clip(gy.astype(int), 0, H - 1).ravel()
    ix = np.clip(gx.astype(int), 0, W - 1).ravel()
    # move each seed to the lowest-gradient pixel of its 3x3 neighbourhood (the squared
    # central differences of L, infinite on the border), computed at those 9 pixels only
    g = lab[..., 0]
    best_y, best_x, best_g = iy.copy(), ix.copy(), np.full(iy.shape, np.inf)

    def at(y, x):
        return g[y, x].astype(np.float64)

    for oy in (-1, 0, 1):
        for ox in (-1, 0, 1):
            yy, xx = np.clip(iy + oy, 0, H - 1), np.clip(ix + ox, 0, W - 1)
            inner = (yy > 0) & (yy < H - 1) & (xx > 0) & (xx < W - 1)
            # on the border the differences are read at clamped pixels and discarded
            ya, yb = np.maximum(yy - 1, 0), np.minimum(yy + 1, H - 1)
            xa, xb = np.maximum(xx - 1, 0), np.minimum(xx + 1, W - 1)
            v = (at(yy, xb) - at(yy, xa)) ** 2 + (at(yb, xx) - at(ya, xx)) ** 2
            v = np.where(inner, v, np.inf)
            better = v < best_g
            best_y[better], best_x[better], best_g[better] = yy[better], xx[better], v[better]
    centers = np.column_stack([lab[best_y, best_x].astype(np.float64), best_y.astype(float),
                               best_x.astype(float)])
    # bands about a grid step high: a band's rows of the image stay in cache while its
    # centres are visited
    bands = max(1, min(H, max(4 * threads, int(H / step))))
    # the seeds' grid column by column (seed k is row k // len(xs), column k % len(xs))
    order = np.arange(len(ys) * len(xs)).reshape(len(ys), len(xs)).T.ravel().copy()
    planes = [np.ascontiguousarray(lab[..., i]) for i in range(3)]
    labels = _slic_iterate(*planes, np.ascontiguousarray(centers), order, step, compactness,
                           iters, bands, 2 * threads)
    min_size = max(1, int(H * W / max(1, len(centers)) / 4))
    return _enforce_connectivity(labels, min_size)
