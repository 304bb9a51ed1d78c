"""Compilation of the per-contact kernels with numba, when it is installed.

The wheel–rail kernels work on 24 contacts per step (8 wheels × 3 zones); as numpy expressions each costs a few µs of call
overhead per operation, which dominates a step. Written as plain loops over the contacts and compiled
with numba (``@kernel``), they cost about a microsecond; a step's kernels call one another, so that a
step is a few compiled calls. Without numba (or with ``VTF_DISABLE_NUMBA=1``) the same functions run as
ordinary Python: the same results to rounding (the track solve then is LAPACK's over the whole band, see
envelope_cholesky_solve), the steps slower. Compiled code is cached beside the sources (``__pycache__``),
keyed by every physics source (_install_cache_locator), so a process pays the compilation (tens of
seconds) only the first time on a machine.
"""
from __future__ import annotations

import hashlib
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.linalg.lapack import dpbtrs as _scipy_dpbtrs

try:
    if os.environ.get("VTF_DISABLE_NUMBA", "") not in ("", "0"):
        raise ImportError("disabled by VTF_DISABLE_NUMBA")
    import numba
except ImportError:            # pragma: no cover - exercised with VTF_DISABLE_NUMBA=1
    numba = None

COMPILED = numba is not None


PHYSICS_DIR = Path(__file__).resolve().parent
PACKAGE_ROOT = PHYSICS_DIR.parent                       # the package's other kernels (simulator.py's outputs)


def _install_cache_locator() -> bool:
    """Key numba's on-disk cache of this package's kernels by the contents of every physics module (and,
    for a kernel outside physics/, of its own file too), not only the kernel's own file's time and size.

    numba decides whether a cached kernel is current from its own source file; a kernel that calls a
    kernel of another module (the step's fused kernels call the contact, creep and track kernels) would
    keep the callee's old code after that module changed, silently. With this locator any edit of
    physics/ compiles the kernels anew (tens of seconds, once); an installed package, whose files do not
    change, loads its cache as before. Being keyed by contents, not file times, the cache also loads from a
    copy of the package under the same import name (the FMU's bundle: current_kernel_cache). Uses numba's
    cache-locator hook (numba.core.caching); where it is missing the default per-file check stays (returns
    False)."""
    from numba.core import caching
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    base = getattr(caching, "InTreeCacheLocator", None) or getattr(caching, "_InTreeCacheLocator", None)
    if impl is None or base is None or not hasattr(impl, "_locator_classes"):
        return False

    class PhysicsSourcesLocator(base):
        """numba's in-tree cache (``__pycache__`` beside the sources), stamped with the physics sources."""
        package_root = PACKAGE_ROOT          # one locator per copy of the package in a process (an FMU's bundle)

        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve().parent not in (PHYSICS_DIR, PACKAGE_ROOT):
                return None                            # not this package's kernel: numba's own locators
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):
            return kernel_source_stamp(Path(self._py_file))

    if not any(getattr(c, "package_root", None) == PACKAGE_ROOT for c in impl._locator_classes):
        impl._locator_classes.insert(0, PhysicsSourcesLocator)
    return True


@lru_cache(maxsize=4)
def _physics_sources_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(folder.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


@lru_cache(maxsize=None)
def kernel_source_stamp(py_file: Path) -> str:
    """The cache stamp of a kernel defined in ``py_file`` of a copy of this package: the digest of that copy's
    physics sources, and for a file outside physics/ also that file's own."""
    py_file = py_file.resolve()
    physics = py_file.parent if py_file.parent.name == "physics" else py_file.parent / "physics"
    stamp = _physics_sources_digest(physics)
    if py_file.parent != physics:
        stamp += ":" + hashlib.sha256(py_file.read_bytes()).hexdigest()
    return stamp


CACHE_KEYED_BY_PHYSICS_SOURCES = numba is not None and _install_cache_locator()


def current_kernel_cache(package_root: Path = PACKAGE_ROOT) -> dict[str, Path]:
    """numba's cache files — each index (``.nbi``) and the compiled code it lists (``.nbc``) — of the kernels
    of the package copy at ``package_root`` compiled from its present sources, by path in the package
    (``physics/__pycache__/…``).

    An index counts when its stamp is the present one (kernel_source_stamp of its source file) and this numba
    version wrote it. numba checks the stamp, its version, the function's bytecode and the CPU when it loads
    them — but the compiled code refers to the other kernels it calls by module name, so the files load only
    where the package is imported under the name it had when they were compiled (an FMU's bundle: the build
    compiles them in the bundle, fmi/build.py). Stale indexes and ones being written meanwhile are left out."""
    if not CACHE_KEYED_BY_PHYSICS_SOURCES:
        return {}
    import pickle
    package_root = Path(package_root).resolve()
    files = {}
    for folder in (package_root / "physics", package_root):
        for index in sorted((folder / "__pycache__").glob("*.nbi")):
            source = folder / (index.name.split(".", 1)[0] + ".py")
            try:
                with open(index, "rb") as f:  # numba's index: its version, then (source stamp, {key: data file})
                    if pickle.load(f) != numba.__version__:
                        continue
                    stamp, overloads = pickle.loads(f.read())
                current = source.is_file() and stamp == kernel_source_stamp(source)
            except Exception:                 # noqa: BLE001 - unreadable or half-written: not shipped
                continue
            data = [index.parent / name for name in overloads.values()]
            if current and data and all(d.is_file() for d in data):
                for path in (index, *data):
                    files[path.relative_to(package_root).as_posix()] = path
    return files


def kernel(fn):
    """Compile ``fn`` in nopython mode (cached, no fast-math: results match the interpreted code)."""
    if numba is None:
        return fn
    return numba.njit(cache=True, nogil=True)(fn)


def float_arrays(*arrays, shape=None) -> list:
    """The arrays as C-contiguous float64 arrays of one shape — ``shape``, or else their broadcast
    shape — as the kernels take them; no copy where they already are (the common case is checked first:
    this runs several times a step)."""
    out = [v if type(v) is np.ndarray and v.dtype == np.float64 and v.flags.c_contiguous
           else np.ascontiguousarray(v, dtype=float) for v in arrays]
    target = out[0].shape if shape is None else tuple(shape)
    if all(v.shape == target for v in out):
        return out
    if shape is None:
        target = np.broadcast_shapes(*(v.shape for v in out))
    return [v if v.shape == target else np.ascontiguousarray(np.broadcast_to(v, target)) for v in out]


# ---- the track's banded solve in compiled code ---------------------------------------------------
def envelope_cholesky_solve(chol, envelope, diag_inverse, b):
    """x with Uᵀ U x = b for the upper banded Cholesky factor ``chol`` ((kd + 1, n), Fortran order, as
    scipy.linalg.cholesky_banded(lower=False) gives it), whose column j is zero above band row
    ``envelope[j]`` (its envelope, or skyline: Cholesky fills no entry outside the matrix's envelope; the
    track's bays leave ~40 % of its band zero); ``diag_inverse`` = 1 / chol[kd] (the factor's diagonal,
    inverted once: a division's latency is on the substitution's critical path, a product's is a third
    of it). Returns x.

    From Python: LAPACK's dpbtrs over the whole band (the same x to rounding). Inside a kernel: forward
    and back substitution over the envelope only (the overload below), the forward pass starting at the
    first nonzero of b (a contact load is zero ahead of the first loaded DOF).
    """
    x, info = _scipy_dpbtrs(chol, b, lower=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"dpbtrs failed ({info})")
    return x


def banded_right_hand_side(indptr, indices, values, u, v, a, af, f_prev):
    """r = A_u u + A_v v + A_a a + αf f_prev for three sparse matrices on one CSR pattern (indptr,
    indices; ``values`` (nnz, 3): their entries side by side, so an index is read once for three products).
    The generalized-α step's known right-hand side (track.GeneralizedAlphaTrack.rhs). From Python: scipy's
    CSR products; inside a kernel: one pass over the pattern (the overload below)."""
    import scipy.sparse as sp
    n = indptr.size - 1
    r = af * np.asarray(f_prev, dtype=float)
    for k, x in enumerate((u, v, a)):
        r = r + sp.csr_matrix((values[:, k], indices, indptr), shape=(n, n)) @ x
    return r


if numba is not None:
    from numba.extending import overload as _overload

    @_overload(envelope_cholesky_solve, jit_options={"cache": True, "nogil": True})
    def _envelope_cholesky_solve_compiled(chol, envelope, diag_inverse, b):
        if getattr(chol, "layout", None) != "F" or getattr(b, "ndim", None) != 1:
            raise numba.core.errors.TypingError("envelope_cholesky_solve takes a Fortran-ordered factor and "
                                                "one right-hand side")

        def solve(chol, envelope, diag_inverse, b):
            kd, n = chol.shape[0] - 1, chol.shape[1]
            x = b.copy()
            j0 = 0
            while j0 < n and x[j0] == 0.0:
                j0 += 1
            # forward, Uᵀ y = b: y_j = (b_j − Σ U_ij y_i) / U_jj over column j's envelope, the column
            # contiguous in the band (row kd + i − j); four partial sums (a fixed order, no fast-math)
            for j in range(j0, n):
                first = envelope[j]
                col = chol[first:kd, j]
                seg = x[j - kd + first:j]
                m = seg.size
                s0, s1, s2, s3 = 0.0, 0.0, 0.0, 0.0
                r = 0
                while r + 4 <= m:
                    s0 += col[r] * seg[r]
                    s1 += col[r + 1] * seg[r + 1]
                    s2 += col[r + 2] * seg[r + 2]
                    s3 += col[r + 3] * seg[r + 3]
                    r += 4
                while r < m:
                    s0 += col[r] * seg[r]
                    r += 1
                x[j] = (x[j] - ((s0 + s1) + (s2 + s3))) * diag_inverse[j]
            # back, U x = y, by columns: x_j = y_j / U_jj, then y_i −= U_ij x_j over the envelope
            for j in range(n - 1, -1, -1):
                xj = x[j] * diag_inverse[j]
                x[j] = xj
                first = envelope[j]
                col = chol[first:kd, j]
                seg = x[j - kd + first:j]
                for r in range(seg.size):
                    seg[r] -= col[r] * xj
            return x
        return solve

    @_overload(banded_right_hand_side, jit_options={"cache": True, "nogil": True})
    def _banded_right_hand_side_compiled(indptr, indices, values, u, v, a, af, f_prev):
        def rhs(indptr, indices, values, u, v, a, af, f_prev):
            # unsigned indices (uint32): numba then skips the negative-index wraparound test per access,
            # which made a CSR product in numba ~1.8× slower than scipy's
            n = indptr.shape[0] - 1
            r = np.empty(n)
            for i in range(n):
                s_u, s_v, s_a = 0.0, 0.0, 0.0
                for k in range(indptr[i], indptr[i + 1]):
                    c = indices[k]
                    s_u += values[k, 0] * u[c]
                    s_v += values[k, 1] * v[c]
                    s_a += values[k, 2] * a[c]
                r[i] = (s_u + s_v + s_a) + af * f_prev[i]
            return r
        return rhs
