"""The exact belief's inner loops compiled with numba (planning/belief_tree.py, planning/pgi_exact.py).

`expand` gives every outcome of an action from each exact belief (at most 2^(1+k) per
belief); `outcome_values` adds, for every outcome, the value of following the policy graph
from EVERY node of the next layer (or the terminal penalty at the last layer) - nearly all of
the exact planner's work; `node_values` is V_t(b, q) for given (belief, node) pairs. The
NumPy functions of planning/belief_tree.py and planning/pgi_exact.py are the readable
reference; these give the same outcomes in the same order and the same values up to the
rounding of sums taken in another order (tests/test_belief_tree.py checks both to 1e-12).

The look-ahead's recursion runs on an explicit stack (numba's cache cannot load recursive
functions, planning/kernel.py); its depth is the graph's horizon.
"""

from __future__ import annotations

import numpy as np

from planning.kernel import numba, tables

if numba is not None:
    from numba import njit

    DIRTY = 1
    CLEAN = 0

    # planning/kernel.py has the same `_slot` for the particle kernels. It is not imported from
    # there on purpose: numba's on-disk cache of these kernels is invalidated only by changes to
    # this file, so a kernel inlining a function of another module could keep a stale copy of it.
    @njit(cache=True, inline="always")
    def _slot(obj, lifted, on, occ, occ_valid, offset, pow2, canon):
        s = offset[obj]
        for j in range(occ.shape[1]):
            if occ_valid[obj, j] and on[occ[obj, j]] and occ[obj, j] != lifted:
                s += pow2[j]
        return canon[s]

    @njit(cache=True, inline="always")
    def _copy_to(r, p, on, ns, nf, mem, done, op, oon, ons, onf, omem, odone):
        for i in range(p.shape[0]):
            op[r, i] = p[i]
            oon[r, i] = on[i]
            ons[r, i] = ns[i]
            onf[r, i] = nf[i]
        for i in range(mem.shape[0]):
            omem[r, i] = mem[i]
        odone[r] = done

    @njit(cache=True)
    def _expand1(p, on, ns, nf, mem, done, a, symbols, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand,
                 slot_prior, slot_pdd, slot_pcc, op, oon, ons, onf, omem, odone, oprob, oobs, orew, start):
        """The outcomes of action a from one belief (1-D arrays), written to rows start.. of the
        output arrays in belief_tree.expand's order (branch = grasp bit + 2 * symbol bits);
        returns how many."""
        n, k = tab_i[0], tab_i[1]
        if not symbols:
            k = 0
        if done:
            _copy_to(start, p, on, ns, nf, mem, done, op, oon, ons, onf, omem, odone)
            oprob[start] = 1.0
            oobs[start] = 0
            orew[start] = 0.0
            return 1
        if a == 0:
            _copy_to(start, p, on, ns, nf, mem, done, op, oon, ons, onf, omem, odone)
            c = 0.0
            for i in range(n):
                if on[i]:
                    c += p[i]
            odone[start] = True
            oprob[start] = 1.0
            oobs[start] = 0
            orew[start] = tab_f[4] * c
            return 1
        wash = a > n
        tgt = a - 1 - n if wash else a - 1
        if not on[tgt]:
            _copy_to(start, p, on, ns, nf, mem, done, op, oon, ons, onf, omem, odone)
            oprob[start] = 1.0
            oobs[start] = 0
            orew[start] = tab_f[3]
            return 1
        slot0 = _slot(tgt, -1, on, occ, occ_valid, offset, pow2, canon)
        pg = (slot_prior[slot0] * tab_f[5] + ns[tgt]) / (tab_f[5] + ns[tgt] + nf[tgt])
        count = 0
        obj_j = np.empty(max(k, 1), dtype=np.int64)
        slot_j = np.empty(max(k, 1), dtype=np.int64)
        for br in range(1 << (1 + k)):
            g = br & 1
            pb = pg if g == 1 else 1.0 - pg
            if not pb > 0.0:
                continue
            removed = g == 1 and wash
            lifted = tgt if (g == 1 and not wash) else -1
            # the k nearest on-table candidates (the target gone if washed)
            m = 0
            for ci in range(cand.shape[1]):
                obj = cand[tgt, ci]
                if obj < 0 or m >= k:
                    break
                if obj == tgt and removed:
                    continue
                if not on[obj]:
                    continue
                obj_j[m] = obj
                m += 1
            prob = pb
            code = g
            p3 = 1
            ok = True
            for j in range(k):
                want_d = (br >> (1 + j)) & 1
                if j >= m:
                    if want_d == 1:
                        ok = False
                        break
                    continue
                obj = obj_j[j]
                # the setting with the target removed (washed) or held up (lifted)
                s = offset[obj]
                for jj in range(occ.shape[1]):
                    o2 = occ[obj, jj]
                    if occ_valid[obj, jj] and on[o2] and o2 != lifted and not (removed and o2 == tgt):
                        s += pow2[jj]
                s = canon[s]
                slot_j[j] = s
                mm = mem[s]
                if mm >= 0:
                    if (mm == DIRTY) != (want_d == 1):
                        ok = False
                        break
                    seen = mm == DIRTY
                else:
                    ps = p[obj] * slot_pdd[s] + (1.0 - p[obj]) * (1.0 - slot_pcc[s])
                    prob *= ps if want_d == 1 else 1.0 - ps
                    seen = want_d == 1
                code += 2 * (2 if seen else 1) * p3
                p3 *= 3
            if not ok or not prob > 0.0:
                continue
            r = start + count
            _copy_to(r, p, on, ns, nf, mem, done, op, oon, ons, onf, omem, odone)
            if g == 1:
                ons[r, tgt] += 1.0
            else:
                onf[r, tgt] += 1.0
            if removed:
                oon[r, tgt] = False
            if wash:
                if g == 1:
                    orew[r] = tab_f[0] * p[tgt] + tab_f[1] * (1.0 - p[tgt])
                else:
                    orew[r] = tab_f[3]
            else:
                orew[r] = tab_f[2]
            for j in range(min(k, m)):
                s = slot_j[j]
                if mem[s] >= 0:
                    continue
                obj = obj_j[j]
                want_d = (br >> (1 + j)) & 1
                pdd = slot_pdd[s]
                ps = p[obj] * pdd + (1.0 - p[obj]) * (1.0 - slot_pcc[s])
                if want_d == 1:
                    post = p[obj] * pdd / ps
                    omem[r, s] = DIRTY
                else:
                    post = p[obj] * (1.0 - pdd) / (1.0 - ps)
                    omem[r, s] = CLEAN
                if np.isfinite(post):
                    op[r, obj] = post
            oprob[r] = prob
            oobs[r] = code
            count += 1
        return count

    @njit(cache=True)
    def _leaf_value(p, on, ns, nf, done, a, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, slot_prior):
        """The expected reward of action a from one belief plus the expected terminal penalty after
        it: the value of a last-layer node, without branching (the posterior P(dirty) of a seen
        object averages to its prior, so the symbols do not change the expected penalty)."""
        if done:
            return 0.0
        n = tab_i[0]
        s = 0.0
        for i in range(n):
            if on[i]:
                s += p[i]
        if a == 0:
            return tab_f[4] * s
        wash = a > n
        tgt = a - 1 - n if wash else a - 1
        if not on[tgt]:
            return tab_f[3] + tab_f[4] * s
        if not wash:
            return tab_f[2] + tab_f[4] * s
        slot0 = _slot(tgt, -1, on, occ, occ_valid, offset, pow2, canon)
        pg = (slot_prior[slot0] * tab_f[5] + ns[tgt]) / (tab_f[5] + ns[tgt] + nf[tgt])
        return (pg * (tab_f[0] * p[tgt] + tab_f[1] * (1.0 - p[tgt])) + (1.0 - pg) * tab_f[3]
                + tab_f[4] * (s - pg * p[tgt]))

    @njit(cache=True)
    def leaf_values(P, ON, NS, NF, DONE, acts, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd,
                    slot_pcc, out):
        for r in range(P.shape[0]):
            out[r] = _leaf_value(P[r], ON[r], NS[r], NF[r], DONE[r], acts[r], tab_i, tab_f, occ, occ_valid, offset,
                                 pow2, canon, slot_prior)

    @njit(cache=True)
    def expand_rows(P, ON, NS, NF, MEM, DONE, acts, symbols, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand,
                    slot_prior, slot_pdd, slot_pcc, op, oon, ons, onf, omem, odone, oprob, oobs, orew, orow):
        """Every outcome of acts[r] from belief row r; returns the number of outcome rows."""
        c = 0
        for r in range(P.shape[0]):
            cnt = _expand1(P[r], ON[r], NS[r], NF[r], MEM[r], DONE[r], acts[r], symbols, tab_i, tab_f, occ,
                           occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc,
                           op, oon, ons, onf, omem, odone, oprob, oobs, orew, c)
            for j in range(c, c + cnt):
                orow[j] = r
            c += cnt
        return c

    @njit(cache=True)
    def _value_from(p, on, ns, nf, mem, done, q, t, g_actions, g_next, tab_i, tab_f, occ, occ_valid, offset,
                    pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, sp, son, sns, snf, smem, sdone, sprob, sobs, srew,
                    cnt, pos, acc, nodes):
        """V_t(b, q) on an explicit stack: level d holds the outcomes of layer t + d (scratch
        arrays [depth, 8, ...])."""
        T = g_actions.shape[0]
        if t == T - 1:
            return _leaf_value(p, on, ns, nf, done, g_actions[t, q], tab_i, tab_f, occ, occ_valid, offset, pow2, canon,
                               slot_prior)
        cnt[0] = _expand1(p, on, ns, nf, mem, done, g_actions[t, q], t < T - 1, tab_i, tab_f, occ, occ_valid,
                          offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, sp[0], son[0], sns[0], snf[0],
                          smem[0], sdone[0], sprob[0], sobs[0], srew[0], 0)
        pos[0] = 0
        acc[0] = 0.0
        nodes[0] = q
        d = 0
        while True:
            if pos[d] == cnt[d]:
                v = acc[d]
                if d == 0:
                    return v
                d -= 1
                j = pos[d]
                acc[d] += sprob[d, j] * (srew[d, j] + v)
                pos[d] += 1
                continue
            j = pos[d]
            layer = t + d
            nq = g_next[layer, nodes[d], sobs[d, j]]
            if layer + 1 == T - 1:  # the child's node is in the last layer: its value without branching
                v = _leaf_value(sp[d, j], son[d, j], sns[d, j], snf[d, j], sdone[d, j], g_actions[layer + 1, nq],
                                tab_i, tab_f, occ, occ_valid, offset, pow2, canon, slot_prior)
                acc[d] += sprob[d, j] * (srew[d, j] + v)
                pos[d] += 1
                continue
            nodes[d + 1] = nq
            cnt[d + 1] = _expand1(sp[d, j], son[d, j], sns[d, j], snf[d, j], smem[d, j], sdone[d, j],
                                  g_actions[layer + 1, nq], layer + 1 < T - 1, tab_i, tab_f, occ, occ_valid,
                                  offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, sp[d + 1], son[d + 1],
                                  sns[d + 1], snf[d + 1], smem[d + 1], sdone[d + 1], sprob[d + 1], sobs[d + 1],
                                  srew[d + 1], 0)
            pos[d + 1] = 0
            acc[d + 1] = 0.0
            d += 1

    @njit(cache=True)
    def _stack(D, B, N, M):
        """The explicit stack of `_value_from`: D levels of at most B outcomes (beliefs of N
        objects with M memory slots), and per level its count, position, sum and node."""
        return (np.empty((D, B, N)), np.empty((D, B, N), dtype=np.bool_), np.empty((D, B, N)),
                np.empty((D, B, N)), np.empty((D, B, M), dtype=np.int8), np.empty((D, B), dtype=np.bool_),
                np.empty((D, B)), np.empty((D, B), dtype=np.int64), np.empty((D, B)),
                np.empty(D, dtype=np.int64), np.empty(D, dtype=np.int64), np.empty(D), np.empty(D, dtype=np.int64))

    @njit(cache=True)
    def values_at(P, ON, NS, NF, MEM, DONE, nodes, t, g_actions, g_next, tab_i, tab_f, occ, occ_valid, offset,
                  pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, out):
        """out[r] = V_t(belief r, nodes[r])."""
        T = g_actions.shape[0]
        D = T - t
        N = P.shape[1]
        M = MEM.shape[1]
        B = 1 << (1 + tab_i[1])
        sp, son, sns, snf, smem, sdone, sprob, sobs, srew, cnt, pos, acc, nds = _stack(D, B, N, M)
        for r in range(P.shape[0]):
            out[r] = _value_from(P[r], ON[r], NS[r], NF[r], MEM[r], DONE[r], nodes[r], t, g_actions, g_next,
                                 tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc,
                                 sp, son, sns, snf, smem, sdone, sprob, sobs, srew, cnt, pos, acc, nds)

    @njit(cache=True)
    def outcome_values(P, ON, NS, NF, MEM, DONE, acts, t, g_actions, g_next, tab_i, tab_f, occ, occ_valid,
                       offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, oprob, oobs, orew, orow, oval):
        """For every outcome of acts[r] from belief r at layer t: its probability, observation,
        reward, row, and oval[j, c] = the value of the outcome's belief at node c of layer t + 1
        (W columns). At the last layer, one outcome per row: probability 1, observation 0, the
        expected reward plus the expected terminal penalty after it, oval 0. Returns the number of
        outcomes."""
        T = g_actions.shape[0]
        W = oval.shape[1]
        last = t == T - 1
        N = P.shape[1]
        M = MEM.shape[1]
        B = 1 << (1 + tab_i[1])
        op = np.empty((B, N))
        oon = np.empty((B, N), dtype=np.bool_)
        ons = np.empty((B, N))
        onf = np.empty((B, N))
        omem = np.empty((B, M), dtype=np.int8)
        odone = np.empty(B, dtype=np.bool_)
        D = max(T - t - 1, 1)
        sp, son, sns, snf, smem, sdone, sprob, sobs, srew, cnt, pos, acc, nds = _stack(D, B, N, M)
        c = 0
        for r in range(P.shape[0]):
            if last:  # one pseudo-outcome: the expected reward and penalty after it, no branching
                oprob[c] = 1.0
                oobs[c] = 0
                orew[c] = _leaf_value(P[r], ON[r], NS[r], NF[r], DONE[r], acts[r], tab_i, tab_f, occ, occ_valid,
                                      offset, pow2, canon, slot_prior)
                orow[c] = r
                oval[c, 0] = 0.0
                c += 1
                continue
            m = _expand1(P[r], ON[r], NS[r], NF[r], MEM[r], DONE[r], acts[r], True, tab_i, tab_f, occ,
                         occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, op, oon, ons, onf, omem,
                         odone, oprob[c:], oobs[c:], orew[c:], 0)
            for j in range(m):
                orow[c + j] = r
                for q in range(W):
                    oval[c + j, q] = _value_from(op[j], oon[j], ons[j], onf[j], omem[j], odone[j], q, t + 1,
                                                 g_actions, g_next, tab_i, tab_f, occ, occ_valid, offset, pow2, canon,
                                                 cand, slot_prior, slot_pdd, slot_pcc, sp, son, sns, snf, smem,
                                                 sdone, sprob, sobs, srew, cnt, pos, acc, nds)
            c += m
        return c


def _belief_args(b):
    return (np.ascontiguousarray(b.p), np.ascontiguousarray(b.on), np.ascontiguousarray(b.ns),
            np.ascontiguousarray(b.nf), np.ascontiguousarray(b.mem), np.ascontiguousarray(b.done))


def _graph_args(model, graph):
    g_next = graph.next if graph.horizon > 1 else np.zeros((1, graph.width, model.n_obs), dtype=np.int64)
    return np.ascontiguousarray(graph.actions), np.ascontiguousarray(g_next)


def expand(model, b, actions, symbols: bool = True):
    """belief_tree.expand, compiled: the same Outcomes."""
    from planning.belief_tree import Beliefs, Outcomes

    R = len(b)
    acts = np.ascontiguousarray(np.broadcast_to(np.asarray(actions, dtype=np.int64), (R,)))
    B = 1 << (1 + model.k)
    cap = max(1, R * B)
    N, M = b.p.shape[1], b.mem.shape[1]
    op, oon = np.empty((cap, N)), np.empty((cap, N), dtype=bool)
    ons, onf = np.empty((cap, N)), np.empty((cap, N))
    omem, odone = np.empty((cap, M), dtype=np.int8), np.empty(cap, dtype=bool)
    oprob, oobs, orew, orow = np.empty(cap), np.empty(cap, dtype=np.int64), np.empty(cap), np.empty(cap, dtype=np.int64)
    n = expand_rows(*_belief_args(b), acts, bool(symbols), *tables(model).args, op, oon, ons, onf, omem, odone,
                    oprob, oobs, orew, orow)
    return Outcomes(orow[:n], oprob[:n], oobs[:n], orew[:n],
                    Beliefs(op[:n], oon[:n], ons[:n], onf[:n], omem[:n], odone[:n]))


def node_values(model, graph, b, nodes, t: int) -> np.ndarray:
    """pgi_exact.node_values, compiled."""
    out = np.empty(len(b))
    if len(b):
        values_at(*_belief_args(b), np.ascontiguousarray(nodes, dtype=np.int64), int(t), *_graph_args(model, graph),
                  *tables(model).args, out)
    return out


def outcomes_with_values(model, graph, b, actions, t: int):
    """(row, prob, obs, reward, val [O, W or 1]) of every outcome of actions[r] from belief r at
    layer t (see `outcome_values`)."""
    R = len(b)
    acts = np.ascontiguousarray(np.asarray(actions, dtype=np.int64))
    B = 1 << (1 + model.k)
    cap = max(1, R * B)
    W = 1 if t == graph.horizon - 1 else graph.width
    oprob, oobs, orew = np.empty(cap), np.empty(cap, dtype=np.int64), np.empty(cap)
    orow, oval = np.empty(cap, dtype=np.int64), np.empty((cap, W))
    n = outcome_values(*_belief_args(b), acts, int(t), *_graph_args(model, graph), *tables(model).args,
                       oprob, oobs, orew, orow, oval) if R else 0
    return orow[:n], oprob[:n], oobs[:n], orew[:n], oval[:n]
