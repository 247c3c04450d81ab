"""The reduced normal equations of a block whose images see each other irregularly,
built point by point with block products (structure from motion, close range).

With diagonal weights and every observation row on at most one point block (the
coordinates of one point, b unknowns each), the Schur complement of the points is

    S = A_r' P A_r - sum_g W_g' V_g^-1 W_g,   V_g = A_eg' P A_eg (b x b),
                                              W_g = A_eg' P A_rg (b x |support of g|)

(seed 001, eq. 12a and 15). The reduced unknowns fall into *column blocks* (the
unknowns of one owner: an image's pose, a camera's intrinsics); a point's W_g is a row
of small (b x width) links, one per column block its rows touch. S is accumulated
dense, block pair by block pair: the (link, link) pairs of every point are summed per
target block with ``np.bincount`` (no generic sparse product, no n x n index arrays).
The pattern (which rows, links and pairs there are) is computed once
(:class:`PointSchurPattern`) and reused by every iteration and refactorisation.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

FLAT_CACHE = 40_000_000     # the points' products' S indices are kept (int32) up to this many entries
SCHUR_CHUNK = 8_000_000     # entries of the points' products summed into S per pass (their memory)


def _small(index: np.ndarray) -> np.ndarray:
    """An index array as int32 when its values allow (the pattern is kept for a whole screening)."""
    return index.astype(np.int32) if not len(index) or index.max() < 2 ** 31 else index


class PointSchurPattern:
    """The symbolic part: for a Jacobian pattern, the split into point and reduced
    entries, the row groups, the links and the link pairs of every point.

    ``point_of`` (u,): the point block of every unknown (-1: reduced); ``owner`` (u,):
    the column block of every reduced unknown (any hashable ids; consecutive reduced
    unknowns with the same owner form one block). ``usable`` is False when the pattern
    does not have the structure (a row on two point blocks, blocks of different sizes)."""

    def __init__(self, a: sp.csr_matrix, point_blocks: list, owner=None):
        n, u = a.shape
        self.shape = (n, u)
        self.nnz = a.nnz
        self.indices_probe = a.indices[:: max(1, a.nnz // 4096)].copy()
        sizes = {len(b) for b in point_blocks}
        self.usable = len(sizes) == 1
        if not self.usable:
            return
        self.b = b = sizes.pop()
        blocks = np.asarray(point_blocks, np.int64).reshape(-1, b)
        self.n_groups = len(blocks)
        point_of = np.full(u, -1, np.int64)
        point_of[blocks.ravel()] = np.repeat(np.arange(len(blocks)), b)
        slot = np.zeros(u, np.int64)
        slot[blocks.ravel()] = np.tile(np.arange(b), len(blocks))
        is_e = point_of >= 0
        self.e = np.flatnonzero(is_e)
        self.r = np.flatnonzero(~is_e)
        local = np.empty(u, np.int64)
        local[self.e] = np.arange(len(self.e))
        local[self.r] = np.arange(len(self.r))
        if not np.array_equal(local[blocks.ravel()], np.arange(len(self.e))) or not a.has_sorted_indices:
            self.usable = False                 # the points' unknowns in block order, sorted rows
            return
        row_of = np.repeat(np.arange(n, dtype=np.int64), np.diff(a.indptr))
        entry_e = is_e[a.indices]
        self.entry_e = entry_e
        # point entries: each row's group and the slot of each entry
        grp_entry = point_of[a.indices[entry_e]]
        rows_e = row_of[entry_e]
        group = np.full(n, -1, np.int64)
        group[rows_e] = grp_entry
        if np.any(group[rows_e] != grp_entry):            # a row on two point blocks
            self.usable = False
            return
        self.row_group = group
        self.rows_e, self.slot_e = rows_e.astype(np.int32), slot[a.indices[entry_e]].astype(np.int8)
        counts_e = np.bincount(rows_e, minlength=n)
        self.a_e_indptr = np.concatenate([[0], np.cumsum(counts_e)]).astype(np.int64)
        self.a_e_indices = local[a.indices[entry_e]].astype(np.int32)
        counts_r = np.diff(a.indptr) - counts_e
        self.a_r_indptr = np.concatenate([[0], np.cumsum(counts_r)]).astype(np.int64)
        self.a_r_indices = local[a.indices[~entry_e]].astype(np.int32)
        # column blocks of the reduced unknowns: runs of equal owners
        nr = len(self.r)
        if owner is None or nr == 0:
            cb = np.arange(nr, dtype=np.int64)
        else:
            own = np.asarray(owner, dtype=object)[self.r]
            change = np.ones(nr, bool)
            change[1:] = own[1:] != own[:-1]
            cb = np.cumsum(change) - 1
        self.n_cb = int(cb.max()) + 1 if nr else 0
        self.cb_start = np.searchsorted(cb, np.arange(self.n_cb)).astype(np.int64)
        self.cb_width = np.diff(np.append(self.cb_start, nr)).astype(np.int64)
        self.cb_of = cb
        self.wmax = int(self.cb_width.max()) if nr else 0
        # links: (group, column block) of the reduced entries of grouped rows
        rows_r = row_of[~entry_e]
        cols_r = self.a_r_indices
        grouped = group[rows_r] >= 0
        self.entry_grouped = grouped
        key = group[rows_r[grouped]] * max(self.n_cb, 1) + cb[cols_r[grouped]]
        # a row's entries of one block are consecutive (sorted columns): unique over the runs only
        run = np.ones(len(key), bool)
        run[1:] = key[1:] != key[:-1]
        keys, link_of_run = np.unique(key[run], return_inverse=True)
        link_of_entry = link_of_run.ravel()[np.cumsum(run) - 1]
        entry_pos = cols_r[grouped] - self.cb_start[cb[cols_r[grouped]]]
        self.entry_rows = rows_r[grouped].astype(np.int32)
        # where every grouped reduced entry lands in the links' array W (links, b, wmax), per slot
        self.w_flat = _small(link_of_entry * max(self.wmax, 1) + entry_pos)
        self.link_group = keys // max(self.n_cb, 1)
        self.link_cb = keys % max(self.n_cb, 1)
        self.n_links = len(keys)
        # n_er / M as CSR over (point unknown, reduced unknown): row (g, k) holds the links
        # of g in block order, each with its width (the columns then increase)
        lw = self.cb_width[self.link_cb]                                    # width of every link
        links_rep = np.repeat(np.arange(self.n_links, dtype=np.int64), lw)  # (link, position) in order
        pos_rep = np.arange(len(links_rep), dtype=np.int64) - np.repeat(np.cumsum(lw) - lw, lw)
        per_group = np.bincount(self.link_group, weights=lw, minlength=self.n_groups).astype(np.int64)
        run_start = np.concatenate([[0], np.cumsum(per_group)[:-1]]).astype(np.int64)
        row_len = np.repeat(per_group, b)
        self.er_indptr = np.concatenate([[0], np.cumsum(row_len)]).astype(np.int64)
        row_id = np.repeat(np.arange(self.n_groups * b, dtype=np.int64), row_len)
        within = np.arange(int(row_len.sum()), dtype=np.int64) - np.repeat(self.er_indptr[:-1], row_len)
        idx = run_start[row_id // b] + within
        er_link, er_pos = links_rep[idx], pos_rep[idx]
        self.er_flat = _small((er_link * b + row_id % b) * max(self.wmax, 1) + er_pos)     # into W.ravel()
        self.er_indices = (self.cb_start[self.link_cb[er_link]] + er_pos).astype(np.int32)
        del er_link, er_pos, links_rep, pos_rep, row_id, within, idx
        self.support_sizes = per_group
        self.size_classes = [(int(k), np.flatnonzero(per_group == k)) for k in np.unique(per_group) if k > 0]
        # the flat S index of every entry of the points' products, kept when it is small
        self.cache_flat = float(np.sum(per_group.astype(float) ** 2)) <= FLAT_CACHE
        self.flat_cache = {}
        # every reduced entry's position in its row's group support (links in block order);
        # a row on no point block is a group of its own, its support its own columns
        link_offset = (np.cumsum(lw) - lw) - run_start[self.link_group]
        support_pos = np.arange(len(rows_r), dtype=np.int64) - np.repeat(self.a_r_indptr[:-1], counts_r)
        support_pos[grouped] = link_offset[link_of_entry] + entry_pos
        self.entry_support_pos = support_pos.astype(np.int32)
        self.ee_cols = (np.repeat(np.arange(self.n_groups, dtype=np.int64) * b, b * b)
                        + np.tile(np.arange(b), self.n_groups * b))

    def covers(self, a: sp.csr_matrix) -> bool:
        """True when ``a`` has this pattern (shape, entries; a sampled check of the indices)."""
        return (a.shape == self.shape and a.nnz == self.nnz
                and np.array_equal(a.indices[:: max(1, a.nnz // 4096)], self.indices_probe))


def build(pattern: PointSchurPattern, a: sp.csr_matrix, p: np.ndarray, invert_blocks) -> dict:
    """The numeric part: A_e, A_r, N_ee^-1, N_er, M = N_ee^-1 N_er (sparse) and the dense
    Schur complement S, for the Jacobian ``a`` (the pattern's) and weights ``p``.
    ``invert_blocks(V (G, b, b)) -> V^-1`` inverts the points' normal blocks (and names a
    point that is not determined)."""
    pt = pattern
    n, _ = a.shape
    b = pt.b
    ne, nr = len(pt.e), len(pt.r)
    data_e = a.data[pt.entry_e]
    data_r = a.data[~pt.entry_e]
    a_e = sp.csr_matrix((data_e, pt.a_e_indices, pt.a_e_indptr), shape=(n, ne))
    a_r = sp.csr_matrix((data_r, pt.a_r_indices, pt.a_r_indptr), shape=(n, nr))
    # E: the point part of every row, dense (n, b)
    e_rows = np.zeros((n, b))
    e_rows[pt.rows_e, pt.slot_e] = data_e
    grouped = pt.row_group >= 0
    gr = pt.row_group[grouped]
    pe = e_rows[grouped] * p[grouped, None]
    ee = e_rows[grouped]
    v = np.empty((pt.n_groups, b, b))
    for i in range(b):
        for j in range(i, b):
            v[:, i, j] = v[:, j, i] = np.bincount(gr, weights=pe[:, i] * ee[:, j], minlength=pt.n_groups)
    v_inv = invert_blocks(v)
    n_ee_inv = sp.csr_matrix((v_inv.reshape(-1), pt.ee_cols, np.arange(0, ne * b + 1, b)), shape=(ne, ne))
    # W: (links, b, wmax); Y = V^-1 W
    w = np.zeros((pt.n_links, b, max(pt.wmax, 1)))
    vals = data_r[pt.entry_grouped] * p[pt.entry_rows]
    for k in range(b):
        w[:, k, :] = np.bincount(pt.w_flat, weights=vals * e_rows[pt.entry_rows, k],
                                 minlength=pt.n_links * max(pt.wmax, 1)).reshape(pt.n_links, -1)
    vl = v_inv[pt.link_group]
    y = np.matmul(vl, w)
    del vl
    n_er = sp.csr_matrix((w.ravel()[pt.er_flat], pt.er_indices, pt.er_indptr), shape=(ne, nr))
    m = sp.csr_matrix((y.ravel()[pt.er_flat], pt.er_indices, pt.er_indptr), shape=(ne, nr))
    # S = A_r' P A_r - sum over the points' link pairs
    n_rr = (sp.csr_matrix((data_r * np.repeat(p, np.diff(pt.a_r_indptr)), pt.a_r_indices, pt.a_r_indptr),
                          shape=(n, nr)).T @ a_r).tocoo()
    s = np.zeros((nr, nr))
    np.add.at(s, (n_rr.row, n_rr.col), n_rr.data)
    # each point's W_g' V_g^-1 W_g on its support (one small product per point, points of
    # one support size together), summed into S by the flat index of its entries
    flat_s = s.reshape(-1)
    for size, groups in pt.size_classes:
        step = max(1, SCHUR_CHUNK // (size * size))
        for c0 in range(0, len(groups), step):
            g = groups[c0:c0 + step]
            first = pt.er_indptr[g * b]                                        # row (g, 0) of N_er / M
            seg = first[:, None, None] + (np.arange(b) * size)[None, :, None] + np.arange(size)[None, None, :]
            wg, yg = n_er.data[seg], m.data[seg]                                # (G, b, s)
            block = np.matmul(wg.transpose(0, 2, 1), yg)                       # (G, s, s)
            key = (size, c0)
            flat = pt.flat_cache.get(key)
            if flat is None:
                cols = n_er.indices[first[:, None] + np.arange(size)[None, :]].astype(np.int64)
                flat = (cols[:, :, None] * nr + cols[:, None, :]).reshape(-1)
                if pt.cache_flat and nr * nr < 2 ** 31:      # kept for the next factorisations
                    pt.flat_cache[key] = flat = flat.astype(np.int32)
            if nr * nr <= 2 * len(flat):       # a small S: bincount's n_r^2 temporary costs nothing
                flat_s -= np.bincount(flat, weights=block.reshape(-1), minlength=nr * nr)
            else:                              # a large one: no n_r^2 temporary per pass
                np.subtract.at(flat_s, flat, block.reshape(-1))
    return {"a_e": a_e, "a_r": a_r, "n_ee_inv": n_ee_inv, "n_er": n_er, "m": m, "schur": s}


class SupportRows:
    """The rows of T = A_r - A_e M in the coordinates of their group's support (the
    quadratic forms of the hat values, :class:`snoop.solver._Groups`), made from the
    links block by block instead of the sparse product A_e M."""

    def __init__(self, pattern: PointSchurPattern, a_r: sp.csr_matrix, a_e: sp.csr_matrix, m: sp.csr_matrix):
        self.pattern, self.a_r, self.m = pattern, a_r, m
        self.e_rows = np.zeros((a_r.shape[0], pattern.b))
        self.e_rows[pattern.rows_e, pattern.slot_e] = a_e.data

    def dense(self, rows: np.ndarray, s: int) -> np.ndarray:
        """(len(rows), s): rows of T whose group support has ``s`` columns."""
        pt, m, a_r = self.pattern, self.m, self.a_r
        rows = np.asarray(rows, np.int64)
        out = np.zeros((len(rows), s))
        g = pt.row_group[rows]
        grouped = np.flatnonzero(g >= 0)
        if len(grouped):
            cols = np.arange(s)[None, :]
            for k in range(pt.b):
                start = m.indptr[g[grouped] * pt.b + k]
                out[grouped] -= self.e_rows[rows[grouped], k][:, None] * m.data[start[:, None] + cols]
        counts = a_r.indptr[rows + 1] - a_r.indptr[rows]
        local = np.repeat(np.arange(len(rows)), counts)
        entry = np.repeat(a_r.indptr[rows], counts) + (np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts))
        out[local, pt.entry_support_pos[entry]] += a_r.data[entry]
        return out

    def support(self) -> sp.csr_matrix:
        """The (groups x reduced unknowns) pattern of the supports, sorted, as
        ``ReducedNormalEquations.group_support``: the point blocks, then one group per row."""
        pt, m = self.pattern, self.m
        n = self.a_r.shape[0]
        starts = m.indptr[np.arange(pt.n_groups) * pt.b]
        sizes = pt.support_sizes
        idx = np.repeat(starts, sizes) + (np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes))
        own = np.diff(self.a_r.indptr) * (pt.row_group < 0)
        row_entries = np.flatnonzero(np.repeat(pt.row_group < 0, np.diff(self.a_r.indptr)))
        indices = np.concatenate([m.indices[idx], self.a_r.indices[row_entries]])
        indptr = np.concatenate([[0], np.cumsum(np.concatenate([sizes, own]))]).astype(np.int64)
        return sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(pt.n_groups + n, self.a_r.shape[1]))
