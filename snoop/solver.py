"""The *solver*: sparse reduced normal equations, rank check and selected inversion.

N = A'PA is split into point parameters (``point_blocks``: each block couples only with
itself) and the rest (orientations). The point blocks are inverted block by block and
eliminated (seed 001, eq. 12a and 15: the reduced normal equations are the Schur
complement S = N_rr - N_re N_ee^-1 N_er). S is ordered by a breadth-first level
structure of its graph; consecutive levels only touch their neighbours, so S is
block-tridiagonal and is factorised level by level with dense LAPACK blocks. The same
sweep gives the *selected inverse*: the blocks of S^-1 on the block-tridiagonal pattern
(which contains the pattern of S), from which a_i Qxx a_i' follows for every
observation without forming Qxx or Qvv (Takahashi's idea in its block-tridiagonal form,
also known as the recursive Green's function algorithm).

Cost: the sum over levels of (level width)^3; for strip blocks the width is that of
a front across the block, so a block of 50 strips x 200 models costs a few 10^9 flops.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as la
from threadpoolctl import ThreadpoolController
import scipy.sparse as sp
from scipy.sparse import csgraph

from snoop import schur
from snoop.errors import DatumDefect

_DPOTRS = la.get_lapack_funcs("potrs", (np.zeros(1),))


def _potrs(lower: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """cho_solve without its per-call checks (the solves of a screening are many and small)."""
    x, info = _DPOTRS(lower, rhs, lower=1)
    if info != 0:                                   # pragma: no cover - LAPACK argument error
        raise la.LinAlgError(f"potrs failed (info {info})")
    return x


PIVOT_TOLERANCE = 1e-10   # smallest admissible pivot of the Jacobi-scaled matrix
NULL_SPACE = 1e-8         # eigenvalues below this share of the largest span a datum defect
MIN_LEVEL_SIZE = 48       # merge BFS levels into blocks of at least this many unknowns
_CONTROLLER: list = []


def _one_blas_thread():
    """A context with BLAS limited to one thread. The controller is made once, on first
    use: threadpool_limits inspects the loaded libraries on every call (0.14 ms against
    0.01 ms), and multi-column solves are on the screening's hot path."""
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


SOLVE_COLUMNS = 32        # right-hand sides per sweep, in one BLAS thread: threaded, 16 columns
                          # took 2.0 s on the 10 000-model block against 0.09 s in one thread
                          # (166 columns at once on 2 000 models: 1.26 s against 0.07 s in chunks)
DENSE_INVERSE = 1000      # reduced systems up to this size also keep their dense inverse
DENSE_MAX = 9000          # ... and up to this size are factorised dense when they fill (dense_reduced_system)
SYMMETRISE_ROWS = 256      # tile size when the dense inverse is made symmetric
QUADRATIC_CHUNK = 4_000_000   # Qrr entries gathered at a time for the groups' quadratic forms
DENSE_SHARE = 0.25        # the share of S that the groups' supports must be able to fill for dense


def _bfs_levels(sub: sp.csr_matrix, sources) -> np.ndarray:
    """Breadth-first distance of every node from the nearest of ``sources``."""
    n = sub.shape[0]
    sources = np.atleast_1d(np.asarray(sources, np.int64))
    if len(sources) == 1:
        d = csgraph.shortest_path(sub, unweighted=True, directed=False, indices=int(sources[0]))
        return d.astype(np.int64)
    # a virtual node joined to all sources
    extra = sp.csr_matrix((np.ones(len(sources), bool), (np.zeros(len(sources), np.int64), sources)), shape=(1, n))
    aug = sp.bmat([[sub, extra.T], [extra, None]], format="csr")
    d = csgraph.shortest_path(aug, unweighted=True, directed=False, indices=n)[:n]
    return d.astype(np.int64) - 1


def _cost(levels: np.ndarray) -> float:
    counts = np.bincount(levels).astype(float)
    return float(np.sum(counts ** 3))


def level_structure(pattern: sp.spmatrix) -> tuple[np.ndarray, np.ndarray]:
    """Breadth-first levels of a symmetric sparsity graph, component by component.

    Returns (component label per node, level per node); levels are numbered globally,
    so that nodes of different components never share or touch a level, and every edge
    joins nodes whose levels differ by at most one. The root is a pseudo-peripheral
    node (George & Liu); the levels seen from the whole last level of that search are
    used instead when they are cheaper (sum of width^3): for a strip block that turns
    diagonal fronts into fronts across the strips.
    """
    graph = sp.csr_matrix(pattern, dtype=bool)
    n_comp, labels = csgraph.connected_components(graph, directed=False)
    levels = np.empty(graph.shape[0], dtype=np.int64)
    offset = 0
    for c in range(n_comp):
        nodes = np.flatnonzero(labels == c)
        if len(nodes) == 1:
            levels[nodes] = offset
            offset += 1
            continue
        sub = graph[nodes][:, nodes]
        start = 0
        dist = _bfs_levels(sub, start)
        for _ in range(4):  # pseudo-peripheral start node
            far = int(np.argmax(dist))
            d_far = _bfs_levels(sub, far)
            if d_far.max() <= dist.max():
                break
            start, dist = far, d_far
        best = dist
        rev = _bfs_levels(sub, np.flatnonzero(dist == dist.max()))
        if _cost(rev) < _cost(best):
            best = rev
        levels[nodes] = best + offset
        offset += int(best.max()) + 1
    return labels, levels


def _merge_levels(levels: np.ndarray, min_size: int) -> np.ndarray:
    """Merge consecutive levels into blocks of at least ``min_size`` nodes."""
    counts = np.bincount(levels)
    block_of_level = np.empty(len(counts), dtype=np.int64)
    block, size = 0, 0
    for lev, c in enumerate(counts):
        block_of_level[lev] = block
        size += c
        if size >= min_size:
            block, size = block + 1, 0
    return block_of_level[levels]


class Ordering:
    """The symbolic part of a block-tridiagonal factorisation: the components, the level
    blocks and every unknown's position in its block. Computed once per sparsity pattern
    and reused by every factorisation whose pattern it covers (the iterations of one
    adjustment, the refactorisations of a screening: eliminations only remove edges)."""

    def __init__(self, pattern: sp.spmatrix, min_level_size: int = MIN_LEVEL_SIZE):
        n = pattern.shape[0]
        self.n = n
        self.component, lev = level_structure(pattern)
        blocks = _merge_levels(lev, min_level_size)
        order = np.argsort(blocks, kind="stable")
        self.block_of = blocks
        self.n_blocks = int(blocks.max()) + 1 if n else 0
        bounds = np.searchsorted(blocks[order], np.arange(self.n_blocks + 1))
        self.index = [order[bounds[k]:bounds[k + 1]] for k in range(self.n_blocks)]
        self.pos = np.empty(n, dtype=np.int64)
        for idx in self.index:
            self.pos[idx] = np.arange(len(idx))


class BlockTridiagonalFactor:
    """LDL'-type block factorisation of an SPD matrix that is block-tridiagonal in a
    level ordering, with a rank check, solves and the selected inverse. ``ordering``
    reuses the symbolic part of an earlier factorisation whose pattern covers this one."""

    def __init__(self, matrix: sp.spmatrix, labels=None, min_level_size: int = MIN_LEVEL_SIZE,
                 structure: sp.spmatrix | None = None, ordering: Ordering | None = None):
        matrix = sp.csr_matrix(matrix)
        n = matrix.shape[0]
        self.n = n
        self.labels = labels
        diag = matrix.diagonal()
        bad = np.flatnonzero(~(diag > 0))
        if len(bad):
            raise DatumDefect(self._name("not determined (no observation acts on it)", bad), self._names(bad))
        self.scale = 1.0 / np.sqrt(diag)
        scaled = sp.diags(self.scale) @ matrix @ sp.diags(self.scale)
        if ordering is None or ordering.n != n:
            pattern = scaled if structure is None else (abs(scaled) + abs(structure)).tocsr()
            ordering = Ordering(pattern, min_level_size)
        self.ordering = ordering
        self.component = ordering.component
        self.block_of = ordering.block_of
        self.n_blocks = ordering.n_blocks
        self.index = ordering.index
        self.pos = ordering.pos
        scaled = scaled.tocsr()
        self._diag = [scaled[idx][:, idx].toarray() for idx in self.index]
        self._upper = [scaled[self.index[k]][:, self.index[k + 1]].toarray()
                       for k in range(self.n_blocks - 1)]
        # the blocks are small (a few hundred): BLAS threads cost more than they bring
        with _one_blas_thread():
            self._factor()

    # -- naming -----------------------------------------------------------------
    def _names(self, idx):
        return _names(self.labels, idx)

    def _name(self, what, idx):
        return _name(self.labels, what, idx)

    # -- factorisation ----------------------------------------------------------
    def _factor(self):
        self._chol = []     # Cholesky factors of the pivot blocks Sigma_k
        self._w = []        # W_k = Sigma_k^-1 B_k
        prev_w, prev_b = None, None
        for k in range(self.n_blocks):
            sigma = self._diag[k].copy()
            if k > 0:
                sigma -= prev_b.T @ prev_w
            try:
                c = la.cho_factor(sigma, lower=True, check_finite=False)
                pivots = np.diag(c[0]) ** 2
                ok = pivots.min() > PIVOT_TOLERANCE
            except la.LinAlgError:
                ok = False
            if not ok:
                self._raise_defect(k, sigma)
            self._chol.append(c)
            if k < self.n_blocks - 1:
                b = self._upper[k]
                w = la.cho_solve(c, b, check_finite=False)
                self._w.append(w)
                prev_w, prev_b = w, b

    def _raise_defect(self, k, sigma):
        rank, local = null_space_unknowns(sigma)
        involved = self.index[k][local]
        comp = self.component[self.index[k][0]]
        members = np.flatnonzero(self.component == comp)
        raise DatumDefect(
            self._name(f"not determined (datum defect of rank {rank}; "
                       f"the part has {len(members)} unknowns)", involved),
            self._names(involved))

    @property
    def entries(self) -> int:
        """The numbers the factorisation keeps: the pivot factors and the W_k and B_k
        blocks (what one solve reads)."""
        return int(sum(c[0].size for c in self._chol) + sum(w.size for w in self._w)
                   + sum(b.size for b in self._upper))

    # -- solves -----------------------------------------------------------------
    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x = M^-1 rhs for a vector or a matrix of right-hand sides (rows = unknowns);
        many right-hand sides go SOLVE_COLUMNS at a time."""
        rhs = np.asarray(rhs, float)
        if rhs.ndim == 1 or rhs.shape[1] == 1:
            return self._solve(rhs)
        with _one_blas_thread():
            return np.hstack([self._solve(rhs[:, k:k + SOLVE_COLUMNS]) for k in range(0, rhs.shape[1], SOLVE_COLUMNS)])

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        vec = rhs.ndim == 1
        b = (rhs.reshape(self.n, -1) * self.scale[:, None])
        y = [b[idx] for idx in self.index]
        for k in range(1, self.n_blocks):
            y[k] = y[k] - self._w[k - 1].T @ y[k - 1]
        x = [None] * self.n_blocks
        for k in range(self.n_blocks - 1, -1, -1):
            t = y[k] if k == self.n_blocks - 1 else y[k] - self._upper[k] @ x[k + 1]
            x[k] = _potrs(self._chol[k][0], t)
        out = np.empty_like(b)
        for idx, xk in zip(self.index, x):
            out[idx] = xk
        out *= self.scale[:, None]
        return out[:, 0] if vec else out

    # -- selected inverse -------------------------------------------------------
    def selected_inverse(self):
        """Blocks of M^-1 (scaled): diagonal blocks G_kk and upper blocks G_k,k+1."""
        if hasattr(self, "_g_diag"):
            return self._g_diag, self._g_up
        with _one_blas_thread():
            return self._selected_inverse()

    def _selected_inverse(self):
        kb = self.n_blocks
        g_diag = [None] * kb
        g_up = [None] * max(kb - 1, 0)
        for k in range(kb - 1, -1, -1):
            inv = la.cho_solve(self._chol[k], np.eye(len(self.index[k])), check_finite=False)
            if k == kb - 1:
                g_diag[k] = inv
            else:
                w = self._w[k]
                g_next = g_diag[k + 1]
                wg = w @ g_next
                g_up[k] = -wg
                g_diag[k] = inv + wg @ w.T
        self._g_diag, self._g_up = g_diag, g_up
        return g_diag, g_up

    def dense_inverse(self) -> np.ndarray | None:
        """M^-1 as a dense matrix when M is small (at most DENSE_INVERSE unknowns: the
        reduced system of a close-range block, a few hundred orientation and camera
        unknowns), else None. Gathering entries from it is much cheaper than locating
        them in the selected inverse's blocks."""
        if self.n > DENSE_INVERSE:
            return None
        if not hasattr(self, "_dense_inverse"):
            with _one_blas_thread():
                inv = self.solve(np.eye(self.n))
            self._dense_inverse = 0.5 * (inv + inv.T)
        return self._dense_inverse

    def inverse_entries(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Entries (rows[t], cols[t]) of M^-1; each pair must lie on the block-tridiagonal
        pattern (levels at most one apart), which holds for every pair coupled in M."""
        rows = np.asarray(rows, np.int64)
        cols = np.asarray(cols, np.int64)
        dense = self.dense_inverse()
        if dense is not None:
            return dense[rows, cols]
        g_diag, g_up = self.selected_inverse()
        out = np.empty(len(rows))
        bi, bj = self.block_of[rows], self.block_of[cols]
        if np.any(np.abs(bi - bj) > 1):
            raise ValueError("inverse_entries: a pair lies outside the selected pattern")
        lo = np.minimum(bi, bj)
        order = np.argsort(lo, kind="stable")
        bounds = np.searchsorted(lo[order], np.arange(self.n_blocks + 1))
        pi, pj = self.pos[rows], self.pos[cols]
        for k in range(self.n_blocks):
            sel = order[bounds[k]:bounds[k + 1]]
            if len(sel) == 0:
                continue
            same = bi[sel] == bj[sel]
            s = sel[same]
            out[s] = g_diag[k][pi[s], pj[s]]
            s = sel[~same & (bi[sel] < bj[sel])]
            if len(s):
                out[s] = g_up[k][pi[s], pj[s]]
            s = sel[~same & (bi[sel] > bj[sel])]
            if len(s):
                out[s] = g_up[k][pj[s], pi[s]]
        return out * self.scale[rows] * self.scale[cols]


class DenseOrdering:
    """The ordering of a reduced system factorised dense (:class:`DenseFactor`): kept, like
    :class:`Ordering`, so that the refactorisations of one adjustment and of a screening
    make the same choice without measuring the pattern again."""

    kind = "dense"

    def __init__(self, n: int):
        self.n = n


class DenseFactor:
    """Dense Cholesky factorisation of an SPD reduced system (LAPACK, multithreaded BLAS),
    with the interface of :class:`BlockTridiagonalFactor`: rank check, solves and
    entries of the inverse (here from the whole inverse, made once on request)."""

    def __init__(self, matrix, labels=None, ordering: DenseOrdering | None = None, rebuild=None):
        """A dense ``matrix`` is factorised in place (the caller hands it over);
        ``rebuild()`` makes it again when the rank check fails and the null space must
        be named (the factorisation has overwritten it; without ``rebuild`` a copy is
        kept for that)."""
        dense = matrix.toarray() if sp.issparse(matrix) else np.asarray(matrix, float)
        n = dense.shape[0]
        self.n = n
        self.labels = labels
        self.ordering = ordering if ordering is not None and ordering.n == n else DenseOrdering(n)
        self.component = np.zeros(n, np.int64)
        diag = dense.diagonal().copy()
        bad = np.flatnonzero(~(diag > 0))
        if len(bad):
            raise DatumDefect(_name(labels, "not determined (no observation acts on it)", bad), _names(labels, bad))
        self.scale = 1.0 / np.sqrt(diag)
        keep = dense.copy() if rebuild is None and not sp.issparse(matrix) else None
        dense *= self.scale[:, None]
        dense *= self.scale[None, :]
        try:
            self._chol = la.cho_factor(dense, lower=True, overwrite_a=True, check_finite=False)
            ok = np.diag(self._chol[0]).min() ** 2 > PIVOT_TOLERANCE if n else True
        except la.LinAlgError:
            ok = False
        if not ok:
            original = matrix if sp.issparse(matrix) else keep if keep is not None else rebuild()
            original = original.toarray() if sp.issparse(original) else original
            rank, involved = null_space_unknowns(original * self.scale[:, None] * self.scale[None, :])
            raise DatumDefect(_name(labels, f"not determined (datum defect of rank {rank}; the reduced system has "
                                            f"{n} unknowns)", involved), _names(labels, involved))
        self._inverse = None

    @property
    def entries(self) -> int:
        return int(self.n * self.n)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        rhs = np.asarray(rhs, float)
        vec = rhs.ndim == 1
        b = rhs.reshape(self.n, -1) * self.scale[:, None]
        x = la.cho_solve(self._chol, b, check_finite=False) * self.scale[:, None]
        return x[:, 0] if vec else x

    def dense_inverse(self) -> np.ndarray:
        """The whole inverse M^-1 (made once, LAPACK potri)."""
        if self._inverse is None:
            inv, info = la.lapack.dpotri(self._chol[0], lower=1)
            if info != 0:                               # pragma: no cover - the factor is regular
                raise la.LinAlgError(f"potri failed (info {info})")
            # the upper triangle from the lower one, a band of rows at a time (no n x n temporaries)
            n = self.n
            t = SYMMETRISE_ROWS
            for i0 in range(0, n, t):
                i1 = min(i0 + t, n)
                diag = np.tril(inv[i0:i1, i0:i1])
                inv[i0:i1, i0:i1] = diag + np.tril(diag, -1).T
                for j0 in range(i1, n, t):                  # tile by tile (cache-sized transposes)
                    j1 = min(j0 + t, n)
                    inv[i0:i1, j0:j1] = inv[j0:j1, i0:i1].T
            inv *= self.scale[:, None]
            inv *= self.scale[None, :]
            self._inverse = inv
        return self._inverse

    def inverse_entries(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return self.dense_inverse()[np.asarray(rows, np.int64), np.asarray(cols, np.int64)]


def null_space_unknowns(scaled: np.ndarray) -> tuple[int, np.ndarray]:
    """(rank of the defect, the unknowns that span the null space: positions in
    ``scaled``) of a scaled symmetric matrix the rank check refused."""
    vals, vecs = la.eigh(scaled)
    null = vecs[:, vals < max(PIVOT_TOLERANCE, NULL_SPACE * vals.max())]
    if null.shape[1] == 0:
        null = vecs[:, :1]
    weight = np.sqrt((null ** 2).sum(axis=1))
    return null.shape[1], np.flatnonzero(weight > 0.05 * weight.max())


def _names(labels, idx):
    return [f"unknown {i}" for i in idx] if labels is None else [labels[i] for i in idx]


def _name(labels, what, idx):
    names = _names(labels, idx)
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"{shown}: {what}"


def dense_reduced_system(n_reduced: int, support_sizes: np.ndarray) -> bool:
    """The documented rule that chooses the factorisation of the reduced system S:
    dense (:class:`DenseFactor`) when S has more than DENSE_INVERSE and at most
    DENSE_MAX unknowns and the row groups' supports could fill at least DENSE_SHARE of
    it (sum over groups of support size^2 >= DENSE_SHARE n^2: images that see each
    other irregularly, as in structure from motion and close range); else the
    block-tridiagonal level factorisation, which keeps strip blocks and networks
    sparse. Small systems (up to DENSE_INVERSE) keep the level factorisation and a dense
    inverse, as before."""
    if not (DENSE_INVERSE < n_reduced <= DENSE_MAX):
        return False
    sizes = np.asarray(support_sizes, float)
    return float(np.sum(sizes * sizes)) >= DENSE_SHARE * float(n_reduced) ** 2


def _scale_rows(a: sp.csr_matrix, p: np.ndarray) -> sp.csr_matrix:
    """diag(p) A for a CSR matrix A, without a matrix product."""
    return sp.csr_matrix((a.data * np.repeat(np.asarray(p, float), np.diff(a.indptr)), a.indices, a.indptr),
                         shape=a.shape)


def invert_spd_blocks(dense: np.ndarray, names) -> np.ndarray:
    """Inverses of SPD blocks (k, b, b), batched (LAPACK). A block that is not positive
    definite means that point is not determined: DatumDefect names it (``names(bad)``:
    the names of the blocks ``bad``)."""
    scale = np.sqrt(np.abs(np.einsum("kii->ki", dense)))
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = dense / scale[:, :, None] / scale[:, None, :]
    scaled = np.nan_to_num(scaled)
    # smallest eigenvalue > PIVOT_TOLERANCE: 1 / trace(inverse) is a lower bound of
    # it, so only the blocks that fail the bound need their eigenvalues
    try:
        inv = np.linalg.inv(scaled)
        d = np.einsum("kii->ki", inv)
        low = np.where(np.all(d > 0, axis=1), 1.0 / d.sum(axis=1), 0.0)   # (a normal matrix is never indefinite)
    except np.linalg.LinAlgError:
        inv, low = None, np.zeros(len(dense))
    unsure = np.flatnonzero(~(low > PIVOT_TOLERANCE))
    if len(unsure):
        eig = np.linalg.eigvalsh(scaled[unsure])
        bad = unsure[~(eig.min(axis=1) > PIVOT_TOLERANCE)]
        if len(bad):
            names = names(bad)
            shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
            raise DatumDefect(f"{shown}: point not determined (too few observations)", names)
        if inv is None:
            inv = np.linalg.inv(scaled)
    return inv / scale[:, :, None] / scale[:, None, :]


def block_diagonal_inverse(matrix: sp.csr_matrix, blocks: list, labels=None) -> sp.csr_matrix:
    """Inverse of a block-diagonal SPD matrix given by index blocks, as a sparse matrix.

    Blocks of equal size are inverted together (batched LAPACK). A block that is not
    positive definite means that point is not determined: DatumDefect names it.
    """
    n = matrix.shape[0]
    rows, cols, vals = [], [], []
    by_size: dict[int, list] = {}
    for blk in blocks:
        by_size.setdefault(len(blk), []).append(blk)
    coo = sp.coo_matrix(matrix)
    coo.sum_duplicates()
    for size, group in by_size.items():
        idx = np.array(group, dtype=np.int64)           # (m, size)
        r = np.repeat(idx, size, axis=1).reshape(-1)
        c = np.tile(idx, (1, size)).reshape(-1)
        # the blocks' entries, placed by (block, position) of row and column (entries
        # outside the blocks are not read: the caller checks that there are none)
        which = np.full(n, -1, np.int64)
        where = np.zeros(n, np.int64)
        which[idx.ravel()] = np.repeat(np.arange(len(group)), size)
        where[idx.ravel()] = np.tile(np.arange(size), len(group))
        keep = (which[coo.row] >= 0) & (which[coo.row] == which[coo.col])
        dense = np.zeros((len(group), size, size))
        dense[which[coo.row[keep]], where[coo.row[keep]], where[coo.col[keep]]] = coo.data[keep]
        inv = invert_spd_blocks(dense, lambda bad: [labels[group[b][0]] if labels is not None
                                                    else f"unknown {group[b][0]}" for b in bad])
        rows.append(r)
        cols.append(c)
        vals.append(inv.reshape(-1))
    if not rows:
        return sp.csr_matrix((n, n))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


class ReducedNormalEquations:
    """Normal equations N = A'PA with point blocks eliminated; solves and Qxx pieces.

    ``jacobian`` A (n x u), ``weights`` p (n,), ``point_blocks`` lists index arrays of
    point parameters. ``structure_rows`` marks the rows whose sparsity (not weight)
    must be covered by the selected inverse: all rows, so that inactive observations
    (weight 0) can be tested too.
    """

    def __init__(self, jacobian: sp.csr_matrix, weights, point_blocks: list, labels=None,
                 ordering: Ordering | DenseOrdering | None = None, owner=None):
        a = sp.csr_matrix(jacobian)
        n, u = a.shape
        self.u = u
        self.labels = labels
        is_point = np.zeros(u, bool)
        if point_blocks:
            pidx = np.concatenate([np.asarray(b, np.int64) for b in point_blocks])
            is_point[pidx] = True
        self.e = np.flatnonzero(is_point)         # eliminated (point) unknowns
        self.r = np.flatnonzero(~is_point)        # reduced (orientation) unknowns
        pos = np.empty(u, np.int64)
        pos[self.e] = np.arange(len(self.e))
        pos[self.r] = np.arange(len(self.r))
        lab_e = None if labels is None else [labels[j] for j in self.e]
        lab_r = None if labels is None else [labels[j] for j in self.r]
        blocks_local = [pos[np.asarray(b, np.int64)] for b in point_blocks]
        pattern = self._point_pattern(a, weights, point_blocks, ordering, owner)
        if pattern is not None:                   # dense, built point by point (snoop.schur)
            invert = lambda v: invert_spd_blocks(                                            # noqa: E731
                v, lambda bad: [lab_e[int(k) * pattern.b] if lab_e is not None else f"point block {k}" for k in bad])
            built = schur.build(pattern, a, np.asarray(weights, float), invert)
            self.a_e, self.a_r, self.n_ee_inv = built["a_e"], built["a_r"], built["n_ee_inv"]
            self.n_er, self.m, schur_matrix = built["n_er"], built["m"], built["schur"]
            self.factor = DenseFactor(schur_matrix, labels=lab_r,
                                      ordering=ordering if isinstance(ordering, DenseOrdering) else None,
                                      rebuild=lambda: schur.build(pattern, a, np.asarray(weights, float), invert)["schur"])
            del schur_matrix, built
            self.factor.ordering.point_pattern = pattern
            self._support_rows = schur.SupportRows(pattern, self.a_r, self.a_e, self.m)
        else:
            self.a_e = a[:, self.e].tocsr()
            self.a_r = a[:, self.r].tocsr()
            if sp.issparse(weights):              # correlated clusters: P is a sparse matrix
                pa_e, pa_r = (weights @ self.a_e).tocsr(), (weights @ self.a_r).tocsr()
            else:                                 # diagonal P: scale the rows (no product with diag(p))
                pa_e, pa_r = _scale_rows(self.a_e, weights), _scale_rows(self.a_r, weights)
            n_ee = (pa_e.T @ self.a_e).tocsr()
            n_er = (pa_e.T @ self.a_r).tocsr()
            n_rr = (pa_r.T @ self.a_r).tocsr()
            if ordering is None:                  # a property of the pattern: checked once
                self._check_point_blocks(n_ee, blocks_local)
            self.n_ee_inv = block_diagonal_inverse(n_ee, blocks_local, lab_e)
            self.n_er = n_er
            self.m = (self.n_ee_inv @ n_er).tocsr()               # N_ee^-1 N_er
            schur_matrix = (n_rr - n_er.T @ self.m).tocsr()
            self.factor = None
            self._support_rows = None
        # rows grouped by the point block they observe: all rows of one group (and the
        # rows of M for that block's unknowns) live on one small set of reduced unknowns
        block_of_e = np.full(len(self.e), -1, np.int64)
        if blocks_local:
            sizes = np.array([len(b) for b in blocks_local], np.int64)
            block_of_e[np.concatenate(blocks_local)] = np.repeat(np.arange(len(blocks_local)), sizes)
        first_e = np.full(n, -1, np.int64)
        ae = self.a_e
        has = np.diff(ae.indptr) > 0
        first_e[has] = block_of_e[ae.indices[ae.indptr[:-1][has]]]
        self._row_group = np.where(first_e >= 0, first_e, len(blocks_local) + np.arange(n))
        self._m_group = block_of_e
        self._n_groups = len(blocks_local) + n
        self._groups_cache = self._t = self._e_rows_cache = self._support = None
        # the selected inverse must cover every row's reduced support, inactive rows too:
        # the union of the groups' supports (the pattern of T'T, T below)
        if pattern is None and len(self.r):
            structure = self.group_support.T @ self.group_support if ordering is None else None
            self.factor = BlockTridiagonalFactor(schur_matrix, labels=lab_r, structure=structure, ordering=ordering)
        self.ordering = self.factor.ordering if self.factor is not None else None

    def _point_pattern(self, a, weights, point_blocks, ordering, owner):
        """The pattern of the dense point-by-point build (:mod:`snoop.schur`) when the rule
        (:func:`dense_reduced_system`) chooses it for this block, else None: kept on the
        ordering, so that later factorisations of the same pattern reuse it."""
        if sp.issparse(weights) or not point_blocks or not len(self.r):
            return None
        if isinstance(ordering, DenseOrdering):
            kept = getattr(ordering, "point_pattern", None)
            if kept is not None and kept.covers(a):
                return kept
        elif ordering is not None or not (DENSE_INVERSE < len(self.r) <= DENSE_MAX):
            return None
        pattern = schur.PointSchurPattern(a, point_blocks, owner)
        if not pattern.usable:
            return None
        if not isinstance(ordering, DenseOrdering) and not dense_reduced_system(len(self.r), pattern.support_sizes):
            return None
        return pattern

    @property
    def t(self) -> sp.csr_matrix:
        """T = A_r - A_e N_ee^-1 N_er: the rows' reduced "effective" Jacobian (built on
        the first request: the iterations only solve)."""
        if self._t is None:
            self._t = (self.a_r - self.a_e @ self.m).tocsr()
            self._t.eliminate_zeros()
        return self._t

    @property
    def _e_rows(self) -> sp.csr_matrix:
        """A_e N_ee^-1 (on request)."""
        if self._e_rows_cache is None:
            self._e_rows_cache = (self.a_e @ self.n_ee_inv).tocsr()
        return self._e_rows_cache

    @property
    def group_support(self) -> sp.csr_matrix:
        """(groups x reduced unknowns) pattern, sorted: the reduced unknowns that the rows
        of each group touch in A_r, active or not. Every row of T and every row of M of
        a group's point block lies in it (M's rows couple through A_e' P A_r)."""
        if self._support is None and self._support_rows is not None:
            self._support = self._support_rows.support()
        if self._support is None:
            ar = self.a_r.tocoo()
            sup = sp.csr_matrix((np.ones(len(ar.row), np.float64), (self._row_group[ar.row], ar.col)),
                                shape=(self._n_groups, len(self.r)))
            sup.sum_duplicates()
            sup.sort_indices()
            sup.data[:] = 1.0
            self._support = sup
        return self._support

    @property
    def _groups(self):
        """The dense Qrr blocks of the row groups, from the selected inverse: computed on
        the first request for hat values or Qxx (never for solves alone)."""
        if self._groups_cache is None and len(self.r):
            self._groups_cache = _Groups(self, self._n_groups)
        return self._groups_cache

    @staticmethod
    def _check_point_blocks(n_ee, blocks):
        inside = np.full(n_ee.shape[0], -1, np.int64)
        for k, b in enumerate(blocks):
            inside[b] = k
        coo = n_ee.tocoo()
        if np.any(inside[coo.row] != inside[coo.col]):
            raise ValueError("point blocks couple with each other: they cannot be eliminated blockwise")

    def solve_rows(self, rows, jacobian) -> np.ndarray:
        """Qxx A_rows' (u x k) for rows of ``jacobian``."""
        return self.solve(jacobian[np.asarray(rows, np.int64)].T.toarray())

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x = N^-1 rhs (vector or matrix with u rows)."""
        rhs = np.asarray(rhs, float)
        vec = rhs.ndim == 1
        rhs = rhs.reshape(self.u, -1)
        x_r = self.factor.solve(self.reduced_rhs(rhs)) if len(self.r) else None
        x = self.complete(rhs, x_r)
        return x[:, 0] if vec else x

    def reduced_rhs(self, rhs: np.ndarray) -> np.ndarray:
        """b_r - M' b_e (u_r x k) for rhs (u x k): the right-hand side of the reduced
        system S x_r = b_r - M' b_e. For rhs = A_rows', this is T_rows'."""
        return rhs[self.r] - self.m.T @ rhs[self.e]

    def complete(self, rhs: np.ndarray, x_r: np.ndarray | None) -> np.ndarray:
        """The whole solution x (u x k) of N x = rhs from its reduced part x_r = S^-1
        (b_r - M' b_e): the point unknowns by back-substitution, x_e = N_ee^-1 (b_e -
        N_er x_r). ``x_r`` may come from elsewhere than the factor (a product of kept
        columns S^-1 T_R' with coefficients, in the screening's low-rank updates)."""
        b_e = rhs[self.e]
        x = np.empty((self.u, rhs.shape[1]), np.result_type(rhs, float))
        if x_r is not None and len(self.r):
            x[self.r] = x_r
            x[self.e] = self.n_ee_inv @ (b_e - self.n_er @ x_r)
        else:
            x[self.e] = self.n_ee_inv @ b_e
        return x

    def _qrr_entries(self, rows, cols):
        return self.factor.inverse_entries(rows, cols)

    def hat_diagonal(self) -> np.ndarray:
        """h_i = a_i Qxx a_i' for every row of A (active or not). The same pass keeps the
        reduced part of t_i Qrr t_j' for every pair of rows of one group (the products are
        made per group anyway): the test units' pairs then cost a lookup (hat_pairs)."""
        h = np.asarray(self._e_rows.multiply(self.a_e).sum(axis=1)).ravel()
        if len(self.r):
            rows = np.arange(self.a_r.shape[0])
            t = self._support_rows if self._support_rows is not None else self.t
            h += self._groups.quadratic(t, rows, self._row_group, t, rows, keep_pairs=True)
        return h

    def hat_pairs(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """h_ij = a_i Qxx a_j' for row pairs that share their unknowns' neighbourhood
        (the coordinates of one point in one model or image, or of one control point)."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        h = np.asarray(self._e_rows[i].multiply(self.a_e[j]).sum(axis=1)).ravel()
        if len(self.r):
            same = self._row_group[i] == self._row_group[j]
            if same.any():
                kept = self._groups.kept_pairs(i[same], j[same])
                t = self._support_rows if self._support_rows is not None else self.t
                h[same] += kept if kept is not None else \
                    self._groups.quadratic(t, i[same], self._row_group[i[same]], t, j[same])
            if (~same).any():
                h[~same] += self._quadratic_rows(self.t[i[~same]], self.t[j[~same]])
        return h

    def _quadratic_rows(self, t1: sp.csr_matrix, t2: sp.csr_matrix) -> np.ndarray:
        """sum_jk t1[i,j] Qrr[j,k] t2[i,k] row by row, from the selected inverse."""
        t1 = sp.csr_matrix(t1)
        t2 = sp.csr_matrix(t2)
        out = np.zeros(t1.shape[0])
        # Expand every row into its (j, k) pairs: rows are short (a few dozen entries).
        nnz1 = np.diff(t1.indptr)
        nnz2 = np.diff(t2.indptr)
        counts = nnz1 * nnz2
        if counts.sum() == 0:
            return out
        row_of = np.repeat(np.arange(t1.shape[0]), counts)
        # offsets of each pair inside its row
        start1 = np.repeat(t1.indptr[:-1], counts)
        start2 = np.repeat(t2.indptr[:-1], counts)
        local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        n2 = np.repeat(nnz2, counts)
        a = start1 + local // n2
        b = start2 + local % n2
        q = self._qrr_entries(t1.indices[a], t2.indices[b])
        np.add.at(out, row_of, t1.data[a] * q * t2.data[b])
        return out

    def qxx_pairs(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Entries Qxx[i, j] for unknown pairs in one neighbourhood (the coordinates of a
        point, the parameters of a station, a point and a station that observes it)."""
        i = np.asarray(i, np.int64)
        j = np.asarray(j, np.int64)
        is_e = np.zeros(self.u, bool)
        is_e[self.e] = True
        local = np.empty(self.u, np.int64)
        local[self.e] = np.arange(len(self.e))
        local[self.r] = np.arange(len(self.r))
        out = np.zeros(len(i))
        both_e = is_e[i] & is_e[j]
        if both_e.any():
            out[both_e] = np.asarray(self.n_ee_inv[local[i[both_e]], local[j[both_e]]]).ravel()
        if len(self.r):
            out += self._quadratic_rows(self._reduced_rows(i, is_e, local),
                                        self._reduced_rows(j, is_e, local))
        return out

    def _reduced_rows(self, idx, is_e, local):
        """Rows expressing each unknown in the reduced space: -M for a point unknown,
        a unit row for an orientation unknown."""
        nr = len(self.r)
        unit = sp.csr_matrix((np.ones(len(idx)), (np.arange(len(idx)), local[idx] % max(nr, 1))),
                             shape=(len(idx), nr))
        pick = sp.diags(is_e[idx].astype(float))
        sel = sp.csr_matrix((np.ones(len(idx)), (np.arange(len(idx)), np.where(is_e[idx], local[idx], 0))),
                            shape=(len(idx), len(self.e)))
        return (sp.diags((~is_e[idx]).astype(float)) @ unit - pick @ sel @ self.m).tocsr()

    def qxx_diagonal(self) -> np.ndarray:
        """diag(Qxx) of all unknowns, from the selected inverse (no dense inverse)."""
        d = np.empty(self.u)
        if len(self.r):
            rr = np.arange(len(self.r))
            d[self.r] = self._qrr_entries(rr, rr)
            # Q_ee = N_ee^-1 + M Q_rr M'
            rows = np.arange(len(self.e))
            d[self.e] = self.n_ee_inv.diagonal() + self._groups.quadratic(self.m, rows, self._m_group, self.m, rows)
        else:
            d[self.e] = self.n_ee_inv.diagonal()
        return d


class _Groups:
    """Dense blocks of Qrr on the reduced unknowns of each row group.

    Group g's support R_g is the union of the supports of its rows of T and of the rows
    of M of its point block; Qrr[R_g, R_g] is taken from the selected inverse once, and
    every quadratic form t_i Qrr t_j' of two rows of one group becomes a small dense
    product."""

    def __init__(self, rne: "ReducedNormalEquations", n_groups: int):
        ur = len(rne.r)
        self.ur = ur
        sup = rne.group_support
        grp = np.repeat(np.arange(n_groups, dtype=np.int64), np.diff(sup.indptr))
        cols = sup.indices.astype(np.int64)
        self.keys = grp * ur + cols                       # sorted: by group, then column
        self.start = sup.indptr.astype(np.int64)
        self.size = np.diff(self.start)
        self.cols = cols
        # small reduced systems (a close-range block: a few hundred orientation and camera
        # unknowns) keep the dense Qrr and gather each group's block when it is used;
        # large ones store the blocks, taken from the selected inverse once
        self.dense = rne.factor.dense_inverse()
        self.q_offset = np.zeros(n_groups + 1, np.int64)
        self.q_offset[1:] = np.cumsum(self.size ** 2)
        self.q = None if self.dense is not None else np.empty(int(self.q_offset[-1]))
        # the products of all pairs of rows of one group, kept by the hat diagonal's pass
        self.pair_values = self.pair_base = self.pair_local = self.pair_rows = None
        for s in np.unique(self.size) if self.q is not None else ():
            if s == 0:
                continue
            g = np.flatnonzero(self.size == s)
            idx = self.start[g][:, None] + np.arange(s)[None, :]          # (G, s)
            c = cols[idx]
            pos = (self.q_offset[g][:, None] + np.arange(s * s)[None, :]).reshape(-1)
            ii = np.repeat(c, s, axis=1).reshape(-1)
            jj = np.tile(c, (1, s)).reshape(-1)
            self.q[pos] = rne.factor.inverse_entries(ii, jj)

    def _dense(self, mat: sp.csr_matrix, rows: np.ndarray, groups: np.ndarray, s: int) -> np.ndarray:
        """Rows of ``mat`` in the coordinates of their group's support (len(rows) x s);
        ``mat`` may be the rows of T made from a point pattern (:class:`snoop.schur.SupportRows`)."""
        if isinstance(mat, schur.SupportRows):
            return mat.dense(rows, s)
        sub = mat[rows].tocoo()
        sub.sum_duplicates()
        g = groups[sub.row]
        pos = np.searchsorted(self.keys, g * self.ur + sub.col) - self.start[g]
        out = np.zeros((len(rows), s))
        out[sub.row, pos] = sub.data
        return out

    def kept_pairs(self, i: np.ndarray, j: np.ndarray) -> np.ndarray | None:
        """t_i Qrr t_j' for rows i, j of one group, from the pass of the hat diagonal
        (None before it)."""
        if self.pair_values is None:
            return None
        r = self.pair_rows[i]
        return self.pair_values[self.pair_base[i] + self.pair_local[i] * r + self.pair_local[j]]

    def quadratic(self, mat1, rows1, groups, mat2, rows2, keep_pairs: bool = False) -> np.ndarray:
        """t1_k Qrr t2_k' for row pairs (rows1[k] of mat1, rows2[k] of mat2) that both
        belong to group groups[k]. Rows are sorted by group so that each group's Qrr
        block is gathered once; groups with the same support size and row count are
        evaluated together as batched matrix products (one BLAS thread: the products
        are small, and threads spinning on a busy machine made them 10 times slower)."""
        with _one_blas_thread():
            return self._quadratic(mat1, rows1, groups, mat2, rows2, keep_pairs)

    def _quadratic(self, mat1, rows1, groups, mat2, rows2, keep_pairs: bool = False) -> np.ndarray:
        """``keep_pairs`` (every row of mat1 = mat2, each with its group): keep the products
        of all pairs of rows of one group too (:meth:`kept_pairs`)."""
        rows1 = np.asarray(rows1, np.int64)
        rows2 = np.asarray(rows2, np.int64)
        groups = np.asarray(groups, np.int64)
        out = np.zeros(len(rows1))
        sizes = self.size[groups]
        same = mat1 is mat2 and np.array_equal(rows1, rows2)
        keep = keep_pairs and same and np.array_equal(rows1, np.arange(len(rows1)))
        if keep:
            n_rows = len(rows1)
            base = np.zeros(n_rows, np.int64)
            local = np.zeros(n_rows, np.int64)
            width = np.ones(n_rows, np.int64)
            values, used = [np.zeros(1)], 1      # slot 0: rows without reduced support (0)
        for s in np.unique(sizes):
            if s == 0:
                continue
            k_all = np.flatnonzero(sizes == s)
            k_all = k_all[np.argsort(groups[k_all], kind="stable")]
            g_all = groups[k_all]
            uniq_all, first_all = np.unique(g_all, return_index=True)
            bounds = np.append(first_all, len(k_all))
            # groups in chunks of at most QUADRATIC_CHUNK Qrr entries (the memory of the
            # gathered blocks); every group is evaluated alone, so chunks change no result
            step = max(1, QUADRATIC_CHUNK // int(s * s))
            for c0 in range(0, len(uniq_all), step):
                c1 = min(c0 + step, len(uniq_all))
                k = k_all[bounds[c0]:bounds[c1]]
                g = g_all[bounds[c0]:bounds[c1]]
                uniq = uniq_all[c0:c1]
                first = first_all[c0:c1] - bounds[c0]
                count = np.diff(np.append(first, len(k)))
                d1 = self._dense(mat1, rows1[k], g, s)
                d2 = d1 if same else self._dense(mat2, rows2[k], g, s)

                if self.dense is not None:
                    c = self.cols[self.start[uniq][:, None] + np.arange(s)[None, :]]
                    q = self.dense[c[:, :, None], c[:, None, :]]
                else:
                    q = self.q[self.q_offset[uniq][:, None] + np.arange(s * s)[None, :]].reshape(len(uniq), s, s)
                for r in np.unique(count):
                    sel = np.flatnonzero(count == r)
                    idx = first[sel][:, None] + np.arange(r)[None, :]          # (G_r, r) rows of k
                    a1, a2 = d1[idx], d2[idx]                                   # (G_r, r, s)
                    a1q = np.matmul(a1, q[sel])
                    if keep:                                                    # all pairs of each group
                        full = np.matmul(a1q, a2.transpose(0, 2, 1))            # (G_r, r, r)
                        out[k[idx]] = np.diagonal(full, axis1=1, axis2=2)
                        rows = rows1[k[idx]]
                        base[rows] = used + (np.arange(len(sel)) * r * r)[:, None]
                        local[rows] = np.arange(r)[None, :]
                        width[rows] = r
                        values.append(full.ravel())
                        used += full.size
                    else:
                        out[k[idx]] = np.einsum("grs,grs->gr", a1q, a2)
        if keep:
            self.pair_values = np.concatenate(values)
            self.pair_base, self.pair_local, self.pair_rows = base, local, width
        return out
