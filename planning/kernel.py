"""The policy-graph planner's inner loop compiled with numba, on every core.

`improve_nodes` (planning/pgi.py) values every (particle, candidate action) row of a layer:
one model step with the particle's common random numbers U[t, j], then, from the next state,
the return of following the graph from EVERY next-layer node to the end of the look-ahead.
That is nearly all of the planner's work (about 160 000 single-particle steps per online step
on eight-cups). `row_values` does it row by row in compiled code, rows in parallel threads
(`numba.prange`), each row with its own scratch copy of its particle (O(objects) per row).

It is a second implementation of the dynamics of `planning.pomdp.CupsPOMDP._transition`,
written to give BITWISE the same next states, observations, rewards and returns (the same
floating-point operations in the same order; `tests/test_kernel.py` checks that the planner
makes bitwise the same graphs, decisions and values with `kernel="numba"` and `kernel="numpy"`
through short episodes on the tiny test worlds). The NumPy model stays the reference and
is what everything else uses (beliefs, the exact solver, POMCP, the simulated dynamics).

Determinism: every row writes only its own outputs and reads only its own random numbers,
so the results do not depend on the number of threads (`set_workers`); the reductions over
rows are done afterwards, serially, by the caller.

Besides `row_values`, the planner's bookkeeping around it is compiled here too (issue 16): the
candidate rows and decisions of `improve_nodes` (`candidate_rows`, `decide`, with NumPy's
pairwise summation reproduced by `np_sum`), the forward pass (`project_layers`), the re-seeding
paths' observation support (`observation_probs`) and belief updates (`belief_weights`), and
`annotate`'s grasp probabilities (`grasp_probs`); each is bitwise its NumPy counterpart in
planning/pgi.py (tests/test_kernel.py, tests/test_planner_reference.py).

Set-up cost: the first call in a fresh checkout compiles the kernel; the machine code is then
cached next to this file (`cache=True`, numba's `__pycache__`). Measured on this 2-core machine
(a fresh copy of planning/ without the cache, load average 4-7): the first compile took 63 s of
CPU (66 s wall), loading the cache in a fresh process 1.7 s (`planning.pomdp_planner.warm()`);
`dishbot bench planner` reports the load time (`kernel_load_s`). No function here may be
recursive: numba's cache loaded a recursive one into a crashing process.
"""

from __future__ import annotations

import os

import numpy as np

from planning.pomdp import WORK

TOL = 1e-12  # planning.pgi.TOL (ties keep the current action and edge)

try:  # numba is a dependency (pyproject.toml); the NumPy path is the reference implementation
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover - only without the dependency installed
    numba = None

DIRTY = 1
CLEAN = 0

if numba is not None:

    @njit(cache=True, inline="always")
    def _slot(obj, lifted, on, occ, occ_valid, offset, pow2, canon):
        s = offset[obj]
        for j in range(occ.shape[1]):
            if occ_valid[obj, j] and on[occ[obj, j]] and occ[obj, j] != lifted:
                s += pow2[j]
        return canon[s]

    @njit(cache=True, inline="always")
    def _terminal(dirty, jd, on, done, dirty_left_reward):
        if done[0]:
            return 0.0
        c = 0
        for i in range(dirty.shape[1]):
            if dirty[jd, i] and on[i]:
                c += 1
        return dirty_left_reward * c

    @njit(cache=True, inline="always")
    def _load(j, on, ns, nf, mem, done, on1, ns1, nf1, m1, dn1):
        """Copy particle j of the state arrays into the 1-D scratch arrays that _step and
        _likelihood change in place."""
        for i in range(on1.shape[0]):
            on1[i] = on[j, i]
            ns1[i] = ns[j, i]
            nf1[i] = nf[j, i]
        for i in range(m1.shape[0]):
            m1[i] = mem[j, i]
        dn1[0] = done[j]

    @njit(cache=True, inline="always")
    def _step(a, U, t, p, dirty, jd, on, ns, nf, mem, done, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand,
              slot_prior, slot_pdd, slot_pcc):
        """One transition of one particle (dirtiness dirty[jd], the rest in the 1-D arrays, changed
        in place) with the uniforms U[t, p]; returns (observation code, reward).
        tab_i = (n, k); tab_f = (wash_dirty, wash_clean, lift, failed_grasp, dirty_left, n_prior)."""
        n, k = tab_i[0], tab_i[1]
        if done[0]:
            return 0, 0.0
        if a == 0:
            c = 0
            for i in range(n):
                if dirty[jd, i] and on[i]:
                    c += 1
            done[0] = True
            return 0, tab_f[4] * c
        wash = a > n
        tgt = a - 1 - n if wash else a - 1
        valid = on[tgt]
        slot = _slot(tgt, -1, on, occ, occ_valid, offset, pow2, canon)
        pg = (slot_prior[slot] * tab_f[5] + ns[tgt]) / (tab_f[5] + ns[tgt] + nf[tgt])
        succ = valid and U[t, p, 0] < pg
        if valid:
            if succ:
                ns[tgt] += 1.0
            else:
                nf[tgt] += 1.0
        if not valid:
            r = tab_f[3]
        elif wash:
            if succ:
                r = tab_f[0] if dirty[jd, tgt] else tab_f[1]
            else:
                r = tab_f[3]
        else:
            r = tab_f[2]
        if succ and wash:
            on[tgt] = False
        code = 1 if succ else 0
        if valid:
            lifted = tgt if (succ and not wash) else -1
            rank = 0
            p3 = 1
            for ci in range(cand.shape[1]):
                obj = cand[tgt, ci]
                if obj < 0:
                    break
                if not on[obj]:
                    continue
                if rank >= k:
                    break
                s2 = _slot(obj, lifted, on, occ, occ_valid, offset, pow2, canon)
                m = mem[s2]
                if m >= 0:
                    seen = m == DIRTY
                else:
                    if dirty[jd, obj]:
                        pds = slot_pdd[s2]
                    else:
                        pds = 1.0 - slot_pcc[s2]
                    seen = U[t, p, 1 + rank] < pds
                    mem[s2] = DIRTY if seen else CLEAN
                code += 2 * (2 if seen else 1) * p3
                p3 *= 3
                rank += 1
        return code, r

    @njit(cache=True, parallel=True)
    def row_values(dirty, on, ns, nf, mem, done, src, acts, pid, t, U, g_actions, g_next,
                   tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc,
                   out_obs, out_rew, out_val, out_steps):
        """For every row r: particle src[r] takes action acts[r] at layer t with U[t, pid[r]]
        (out_obs[r], out_rew[r]); then out_val[r, c] is the return from node c of layer t + 1
        following the graph to the end (terminal penalty included), or, at the last layer
        (out_val.shape[1] == 1), the terminal penalty after the step."""
        R = src.shape[0]
        T = g_actions.shape[0]
        W = out_val.shape[1]
        N = dirty.shape[1]
        M = mem.shape[1]
        block = 64
        nblocks = (R + block - 1) // block
        for bi in prange(nblocks):
            on1 = np.empty(N, dtype=np.bool_)
            ns1 = np.empty(N)
            nf1 = np.empty(N)
            m1 = np.empty(M, dtype=np.int8)
            dn1 = np.empty(1, dtype=np.bool_)
            on2 = np.empty(N, dtype=np.bool_)
            ns2 = np.empty(N)
            nf2 = np.empty(N)
            m2 = np.empty(M, dtype=np.int8)
            dn2 = np.empty(1, dtype=np.bool_)
            for r in range(bi * block, min(R, (bi + 1) * block)):
                j = src[r]
                p = pid[r]
                _load(j, on, ns, nf, mem, done, on1, ns1, nf1, m1, dn1)
                o, rw = _step(acts[r], U, t, p, dirty, j, on1, ns1, nf1, m1, dn1, tab_i, tab_f, occ, occ_valid,
                              offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
                out_obs[r] = o
                out_rew[r] = rw
                steps = 1
                if t == T - 1:
                    out_steps[r] = steps
                    out_val[r, 0] = _terminal(dirty, j, on1, dn1, tab_f[4])
                    continue
                for c in range(W):
                    for i in range(N):
                        on2[i] = on1[i]
                        ns2[i] = ns1[i]
                        nf2[i] = nf1[i]
                    for i in range(M):
                        m2[i] = m1[i]
                    dn2[0] = dn1[0]
                    total = 0.0
                    node = c
                    for tt in range(t + 1, T):
                        if dn2[0]:
                            break
                        steps += 1
                        o2, r2 = _step(g_actions[tt, node], U, tt, p, dirty, j, on2, ns2, nf2, m2, dn2, tab_i, tab_f,
                                       occ, occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
                        total += r2
                        if tt < T - 1:
                            node = g_next[tt, node, o2]
                    total += _terminal(dirty, j, on2, dn2, tab_f[4])
                    out_val[r, c] = total
                out_steps[r] = steps

    @njit(cache=True, inline="always")
    def _likelihood(a, fo, dirty, jd, on, ns, nf, mem, done, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand,
                    slot_prior, slot_pdd, slot_pcc):
        """The transition of one particle forced to produce observation `fo` (in place):
        returns P(fo | state, action) (`CupsPOMDP.likelihood`, the same operations)."""
        n, k = tab_i[0], tab_i[1]
        if done[0]:
            return 1.0 if fo == 0 else 0.0
        if a == 0:
            done[0] = True
            return 1.0 if fo == 0 else 0.0
        lik = 1.0
        wash = a > n
        tgt = a - 1 - n if wash else a - 1
        valid = on[tgt]
        slot = _slot(tgt, -1, on, occ, occ_valid, offset, pow2, canon)
        pg = (slot_prior[slot] * tab_f[5] + ns[tgt]) / (tab_f[5] + ns[tgt] + nf[tgt])
        succ = valid and (fo & 1) == 1
        if valid:
            lik *= pg if succ else 1.0 - pg
            if succ:
                ns[tgt] += 1.0
            else:
                nf[tgt] += 1.0
        else:
            lik *= 1.0 if fo == 0 else 0.0
            return lik
        if succ and wash:
            on[tgt] = False
        lifted = tgt if (succ and not wash) else -1
        fsym = fo // 2
        rank = 0
        ci = 0
        p3 = 1
        for j in range(k):
            want = (fsym // p3) % 3
            p3 *= 3
            obj = -1
            while ci < cand.shape[1]:
                c = cand[tgt, ci]
                ci += 1
                if c < 0:
                    ci = cand.shape[1]
                    break
                if on[c]:
                    obj = c
                    break
            if obj < 0:
                if want != 0:
                    lik = 0.0
                continue
            if want == 0:
                lik = 0.0
            s2 = _slot(obj, lifted, on, occ, occ_valid, offset, pow2, canon)
            m = mem[s2]
            seen = want == 2
            if dirty[jd, obj]:
                pds = slot_pdd[s2]
            else:
                pds = 1.0 - slot_pcc[s2]
            if want != 0:
                if m >= 0:
                    lik *= 1.0 if (m == DIRTY) == seen else 0.0
                else:
                    lik *= pds if seen else 1.0 - pds
            if m < 0:
                mem[s2] = DIRTY if seen else CLEAN
            rank += 1
        return lik

    @njit(cache=True)
    def step_rows(dirty, on, ns, nf, mem, done, acts, U, t, out_obs, out_rew, tab_i, tab_f, occ, occ_valid,
                  offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc):
        """Every particle j (the arrays, in place) takes action acts[j] with the uniforms U[t, j]."""
        for j in range(dirty.shape[0]):
            o, r = _step(acts[j], U, t, j, dirty, j, on[j], ns[j], nf[j], mem[j], done[j:j + 1], tab_i, tab_f, occ,
                         occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
            out_obs[j] = o
            out_rew[j] = r

    @njit(cache=True)
    def belief_step(dirty, on, ns, nf, mem, done, a, fo, tab_i, tab_f, occ, occ_valid, offset, pow2, canon, cand,
                    slot_prior, slot_pdd, slot_pcc, lik):
        """Every particle (the arrays, in place) takes action a forced to observation fo; lik[j]
        receives P(fo | particle j, a)."""
        for j in range(dirty.shape[0]):
            lik[j] = _likelihood(a, fo, dirty, j, on[j], ns[j], nf[j], mem[j], done[j:j + 1], tab_i, tab_f, occ,
                                 occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)

    @njit(cache=True)
    def observation_probs(dirty, on, ns, nf, mem, done, w, idx, a, n_obs, tab_i, tab_f, occ, occ_valid, offset,
                          pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, out):
        """out[o] = sum_j w[j] P(o | particle j, a) for every observation code o, over the
        particles j in idx (in its order).

        Bitwise `_likelihood` summed over every code, but only the codes it can give a
        non-zero likelihood are visited: per particle and grasp outcome the ranked objects'
        factors are found once, then each code's likelihood is their product in `_likelihood`'s
        order (grasp factor, then rank 0, 1, ...); the codes skipped have likelihood 0 and would
        add w * 0.0 = 0.0. Memory slots of different objects are distinct, so the factors of one
        rank do not depend on the symbols of the others."""
        n, k = tab_i[0], tab_i[1]
        fac = np.empty((max(k, 1), 3))
        out[:] = 0.0
        wash = a > n
        tgt = a - 1 - n if wash else a - 1
        for jj in range(idx.shape[0]):
            j = idx[jj]
            if done[j] or a == 0 or not on[j, tgt]:
                out[0] += w[j] * 1.0
                continue
            slot = _slot(tgt, -1, on[j], occ, occ_valid, offset, pow2, canon)
            pg = (slot_prior[slot] * tab_f[5] + ns[j, tgt]) / (tab_f[5] + ns[j, tgt] + nf[j, tgt])
            for sc in range(2):
                succ = sc == 1
                g = pg if succ else 1.0 - pg
                lifted = tgt if succ else -1  # a successful WASH removes tgt, a LIFT lifts it: not an occluder
                nr = 0
                for ci in range(cand.shape[1]):
                    obj = cand[tgt, ci]
                    if obj < 0 or nr >= k:
                        break
                    if not on[j, obj] or (succ and wash and obj == tgt):
                        continue
                    s2 = _slot(obj, lifted, on[j], occ, occ_valid, offset, pow2, canon)
                    m = mem[j, s2]
                    if m >= 0:
                        fac[nr, 1] = 0.0 if m == DIRTY else 1.0
                        fac[nr, 2] = 1.0 if m == DIRTY else 0.0
                    else:
                        pds = slot_pdd[s2] if dirty[j, obj] else 1.0 - slot_pcc[s2]
                        fac[nr, 1] = 1.0 - pds
                        fac[nr, 2] = pds
                    nr += 1
                for combo in range(1 << nr):
                    lik = 1.0
                    lik *= g
                    code = sc
                    p3 = 2
                    for r in range(nr):
                        want = 2 if (combo >> r) & 1 else 1
                        lik *= fac[r, want]
                        code += want * p3
                        p3 *= 3
                    out[code] += w[j] * lik

    @njit(cache=True)
    def accumulate(rkey, gkey, w, r, vals, R, G):
        """The sums of `improve_nodes`, serially in row order (so bitwise those of np.bincount):
        R[rkey] += w r and G[gkey, c] += w vals[:, c]."""
        R[:] = 0.0
        G[:] = 0.0
        W = vals.shape[1]
        for i in range(rkey.shape[0]):
            R[rkey[i]] += w[i] * r[i]
            k = gkey[i]
            for c in range(W):
                G[k, c] += w[i] * vals[i, c]

    @njit(cache=True)
    def candidate_rows(node, weight, mask, on_table, feasible, old, t, pin, nA):
        """`improve_nodes`'s candidates and rows (its NumPy lines, the same order): cand [W, nA]
        and the rows (particle j, action aa), particles in order, actions ascending."""
        P, N = on_table.shape
        W = mask.shape[0]
        on_any = np.zeros((W, N), dtype=np.bool_)
        for p in range(P):
            q = node[p]
            if mask[q] and weight[p] > 0:
                for i in range(N):
                    if on_table[p, i]:
                        on_any[q, i] = True
        cand = np.zeros((W, nA), dtype=np.bool_)
        for q in range(W):
            cand[q, 0] = True
            for i in range(N):
                v = on_any[q, i] and feasible[i]
                cand[q, 1 + i] = v
                cand[q, 1 + N + i] = v
            if t > 0:
                cand[q, old[q]] = True
        if t == 0 and pin >= 0:
            cand[0, :] = False
            cand[0, pin] = True
        for q in range(W):
            if not mask[q]:
                cand[q, :] = False
        ncand = np.zeros(W, dtype=np.int64)
        for q in range(W):
            for a in range(nA):
                if cand[q, a]:
                    ncand[q] += 1
        R = 0
        for p in range(P):
            if mask[node[p]] and weight[p] > 0:
                R += ncand[node[p]]
        j = np.empty(R, dtype=np.int64)
        aa = np.empty(R, dtype=np.int64)
        r = 0
        for p in range(P):
            q = node[p]
            if mask[q] and weight[p] > 0:
                for a in range(nA):
                    if cand[q, a]:
                        j[r] = p
                        aa[r] = a
                        r += 1
        return cand, j, aa

    @njit(cache=True, inline="always")
    def _pairwise_block(a, lo, n):
        """NumPy's pairwise_sum (numpy/_core/src/umath/loops_utils.h) for n <= 128."""
        if n < 8:
            res = 0.0
            for i in range(n):
                res += a[lo + i]
            return res
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[lo + i]
            r1 += a[lo + i + 1]
            r2 += a[lo + i + 2]
            r3 += a[lo + i + 3]
            r4 += a[lo + i + 4]
            r5 += a[lo + i + 5]
            r6 += a[lo + i + 6]
            r7 += a[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res

    @njit(cache=True)
    def np_sum(a):
        """np.sum of a 1-D float64 array, bitwise: the identity 0.0 plus NumPy's pairwise sum
        (blocks of at most 128 summed as above, longer runs halved at a multiple of 8 and the
        halves' sums added), for `decide`'s sums over observations (tests/test_kernel.py checks
        it against np.sum). The halving runs on an explicit stack: numba's cache does not load
        recursive functions safely (a cached recursive version crashed the process)."""
        n = a.shape[0]
        if n <= 128:
            return 0.0 + _pairwise_block(a, 0, n)
        los = np.empty(64, dtype=np.int64)
        ns = np.empty(64, dtype=np.int64)
        left = np.empty(64)
        waiting_right = np.zeros(64, dtype=np.bool_)
        sp = 0
        los[0], ns[0] = 0, n
        while True:  # post-order walk of the halving tree
            if ns[sp] > 128 and not waiting_right[sp]:
                h = ns[sp] // 2
                h -= h % 8
                los[sp + 1], ns[sp + 1] = los[sp], h
                waiting_right[sp + 1] = False
                sp += 1
                continue
            v = _pairwise_block(a, los[sp], ns[sp])
            sp -= 1
            while True:  # hand v up: a left half starts its right sibling, a right half adds
                if sp < 0:
                    return 0.0 + v
                if not waiting_right[sp]:
                    left[sp] = v
                    waiting_right[sp] = True
                    h = ns[sp] // 2
                    h -= h % 8
                    los[sp + 1], ns[sp + 1] = los[sp] + h, ns[sp] - h
                    waiting_right[sp + 1] = False
                    sp += 1
                    break
                v = left[sp] + v
                sp -= 1

    @njit(cache=True)
    def decide(j, aa, o, r, vals, node, weight, cand, mask, last, old_next, actions_t, next_t, tol,
               Q, choice, changed):
        """The rest of `improve_nodes` (without cross-fitting), the same floating-point operations
        as its NumPy lines: the sums per (node, action[, observation]) serially in row order (as
        np.bincount), the best edge per observation (the current one on ties within tol), the
        values Q [W, nA] (-inf for non-candidates), and the monotonic acceptance per node of
        `mask`, which writes actions_t [W] and next_t [W, nO] in place; changed [W] is set."""
        W, nA = cand.shape
        nO = choice.shape[2]
        Rs = np.zeros((W, nA))
        Wv = vals.shape[1]
        G = np.zeros((W, nA, nO if not last else 1, Wv))
        for i in range(j.shape[0]):
            q, a = node[j[i]], aa[i]
            w = weight[j[i]]
            Rs[q, a] += w * r[i]
            ob = 0 if last else o[i]
            for c in range(Wv):
                G[q, a, ob, c] += w * vals[i, c]
        Q_old = np.empty((W, nA))
        new_s = np.empty(nO)
        old_s = np.empty(nO)
        for q in range(W):
            for a in range(nA):
                if last:
                    v = Rs[q, a] + G[q, a, 0, 0]
                    Q_old[q, a] = v
                else:
                    for ob in range(nO):
                        go = G[q, a, ob, old_next[q, ob]]
                        best = 0
                        for c in range(1, Wv):
                            if G[q, a, ob, c] > G[q, a, ob, best]:
                                best = c
                        gb = G[q, a, ob, best]
                        keep = go >= gb - tol
                        choice[q, a, ob] = old_next[q, ob] if keep else best
                        new_s[ob] = go if keep else gb
                        old_s[ob] = go
                    v = Rs[q, a] + np_sum(new_s)
                    Q_old[q, a] = Rs[q, a] + np_sum(old_s)
                Q[q, a] = v if cand[q, a] else -np.inf
        for qq in range(W):
            if not mask[qq]:
                continue
            a_old = actions_t[qq]
            v_old = Q_old[qq, a_old] if cand[qq, a_old] else -np.inf
            a_new = 0
            for a in range(1, nA):
                if Q[qq, a] > Q[qq, a_new]:
                    a_new = a
            if cand[qq, a_old] and Q[qq, a_old] >= Q[qq, a_new] - tol:
                a_new = a_old
            if a_new != a_old and not Q[qq, a_new] >= v_old:
                a_new = a_old
                if not cand[qq, a_old]:
                    continue
            if not Q[qq, a_new] >= v_old:
                continue
            diff = a_new != a_old
            if not last:
                for ob in range(nO):
                    if choice[qq, a_new, ob] != next_t[qq, ob]:
                        diff = True
                    next_t[qq, ob] = choice[qq, a_new, ob]
            if diff:
                changed[qq] = True
            actions_t[qq] = a_new

    @njit(cache=True)
    def project_layers(dirty, on, ns, nf, mem, done, U, g_actions, g_next, tab_i, tab_f, occ, occ_valid, offset,
                       pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, L_on, L_ns, L_nf, L_mem, L_done, node, reward,
                       obs):
        """The forward pass (`planning.pgi.project`): layer t + 1 of the L_* arrays [T + 1, P, ...]
        is layer t stepped (layer 0: a copy of the particles), particle j with action
        g_actions[t, node[t, j]] and U[t, j]; node [T, P], reward and obs are filled."""
        P = dirty.shape[0]
        T = g_actions.shape[0]
        L_on[0] = on
        L_ns[0] = ns
        L_nf[0] = nf
        L_mem[0] = mem
        L_done[0] = done
        node[0, :] = 0
        for t in range(T):
            L_on[t + 1] = L_on[t]
            L_ns[t + 1] = L_ns[t]
            L_nf[t + 1] = L_nf[t]
            L_mem[t + 1] = L_mem[t]
            L_done[t + 1] = L_done[t]
            for j in range(P):
                o, r = _step(g_actions[t, node[t, j]], U, t, j, dirty, j, L_on[t + 1, j], L_ns[t + 1, j],
                             L_nf[t + 1, j], L_mem[t + 1, j], L_done[t + 1, j:j + 1], tab_i, tab_f, occ, occ_valid,
                             offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
                obs[t, j] = o
                reward[t, j] = r
                if t < T - 1:
                    node[t + 1, j] = g_next[t, node[t, j], o]

    @njit(cache=True)
    def grasp_probs(on, ns, nf, occ, occ_valid, offset, pow2, canon, slot_prior, n_prior, out):
        """out[j, i] = P(grasp of object i succeeds | particle j) x on_table[j, i]
        (`CupsPOMDP.grasp_prob` times the on-table mask, the same operations)."""
        P, N = on.shape
        for j in range(P):
            for i in range(N):
                slot = _slot(i, -1, on[j], occ, occ_valid, offset, pow2, canon)
                pg = (slot_prior[slot] * n_prior + ns[j, i]) / (n_prior + ns[j, i] + nf[j, i])
                out[j, i] = pg * (1.0 if on[j, i] else 0.0)

    @njit(cache=True)
    def belief_weights(dirty, on, ns, nf, mem, done, weights, a, fo, tab_i, tab_f, occ, occ_valid, offset, pow2, canon,
                       cand, slot_prior, slot_pdd, slot_pcc, lik):
        """`planning.pgi.belief_update`'s arithmetic after the likelihoods, bitwise its NumPy
        lines: the particles (in place) take action a forced to fo, lik[j] = P(fo | j, a);
        returns (w = weights lik / sum, its effective sample size), or (w, -1.0) when the sum
        is not positive."""
        P = dirty.shape[0]
        for j in range(P):
            lik[j] = _likelihood(a, fo, dirty, j, on[j], ns[j], nf[j], mem[j], done[j:j + 1], tab_i, tab_f, occ,
                                 occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
        w = weights * lik
        if np_sum(w) <= 0:
            return w, -1.0
        w /= np_sum(w)
        wn = w / np_sum(w)
        return w, 1.0 / np_sum(wn * wn)

    @njit(cache=True, parallel=True)
    def forward_returns(dirty, on, ns, nf, mem, done, U, g_actions, g_next, tab_i, tab_f, occ, occ_valid,
                        offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc, out):
        """out[j]: the return of particle j following the graph from the root with U[:, j]
        (the forward pass's value per particle, terminal penalty included)."""
        P, N, M = dirty.shape[0], dirty.shape[1], mem.shape[1]
        T = g_actions.shape[0]
        block = 64
        for bi in prange((P + block - 1) // block):
            on1 = np.empty(N, dtype=np.bool_)
            ns1 = np.empty(N)
            nf1 = np.empty(N)
            m1 = np.empty(M, dtype=np.int8)
            dn1 = np.empty(1, dtype=np.bool_)
            for j in range(bi * block, min(P, (bi + 1) * block)):
                _load(j, on, ns, nf, mem, done, on1, ns1, nf1, m1, dn1)
                total = 0.0
                node = 0
                for t in range(T):
                    if dn1[0]:
                        break
                    o, r = _step(g_actions[t, node], U, t, j, dirty, j, on1, ns1, nf1, m1, dn1, tab_i, tab_f,
                                 occ, occ_valid, offset, pow2, canon, cand, slot_prior, slot_pdd, slot_pcc)
                    total += r
                    if t < T - 1:
                        node = g_next[t, node, o]
                total += _terminal(dirty, j, on1, dn1, tab_f[4])
                out[j] = total


def available() -> bool:
    return numba is not None


def set_workers(n: int | None) -> int:
    """Threads for the kernel (default: the machine's cores); returns the number set."""
    if numba is None:
        return 1
    n = (os.cpu_count() or 1) if n is None else int(n)
    n = max(1, min(n, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    return n


def tables(model) -> "Tables":
    """The model's tables for the kernel (built once per model)."""
    tab = getattr(model, "_kernel_tables", None)
    if tab is None:
        tab = model._kernel_tables = Tables(model)
    return tab


class Tables:
    """A CupsPOMDP's lookup tables in the kernel's argument form."""

    def __init__(self, model):
        r = model.rewards
        self.args = (
            np.array([model.n_objects, model.k], dtype=np.int64),
            np.array([r.wash_dirty, r.wash_clean, r.lift, r.failed_grasp, r.dirty_left, model.params.n_prior],
                     dtype=np.float64),
            model.occ_idx, model.occ_valid, model.offset, model.pow2, model.slot_canon, model.cand,
            model.slot_grasp_prior, model.slot_p_dd, model.slot_p_cc,
        )


def values(model, states, src, acts, pid, t, U, graph):
    """(obs[R], reward[R], val[R, W or 1]) for the rows (see `row_values`)."""
    R = len(src)
    W = 1 if t == graph.horizon - 1 else graph.width
    obs = np.empty(R, dtype=np.int64)
    rew = np.empty(R)
    val = np.empty((R, W))
    steps = np.empty(R, dtype=np.int64)
    if R:
        g_next = graph.next if graph.horizon > 1 else np.zeros((1, graph.width, model.n_obs), dtype=np.int64)
        row_values(states.dirty, states.on_table, states.n_succ, states.n_fail, states.memory, states.done,
                   np.ascontiguousarray(src, dtype=np.int64), np.ascontiguousarray(acts, dtype=np.int64),
                   np.ascontiguousarray(pid, dtype=np.int64), int(t), U, graph.actions, g_next,
                   *tables(model).args, obs, rew, val, steps)
        WORK.rows += int(steps.sum())
    return obs, rew, val


def returns(model, states, U, graph) -> np.ndarray:
    """[P] the return of every particle following the graph from the root (U[:, j])."""
    out = np.empty(len(states))
    WORK.rows += len(states) * graph.horizon
    g_next = graph.next if graph.horizon > 1 else np.zeros((1, graph.width, model.n_obs), dtype=np.int64)
    forward_returns(states.dirty, states.on_table, states.n_succ, states.n_fail, states.memory, states.done,
                    U, graph.actions, g_next, *tables(model).args, out)
    return out


def project(model, graph, states, U):
    """(layers [States] * (T + 1), node [T, P], reward [T, P], obs [T, P]): the forward pass in
    one compiled call (bitwise `planning.pgi.project` stepping layer by layer). The layers share
    the particles' `dirty` (no step changes it)."""
    T, P = graph.horizon, len(states)
    N, M = states.dirty.shape[1], states.memory.shape[1]
    WORK.rows += P * T
    L_on = np.empty((T + 1, P, N), dtype=bool)
    L_ns = np.empty((T + 1, P, N))
    L_nf = np.empty((T + 1, P, N))
    L_mem = np.empty((T + 1, P, M), dtype=np.int8)
    L_done = np.empty((T + 1, P), dtype=bool)
    node = np.empty((T, P), dtype=np.int64)
    reward = np.empty((T, P))
    obs = np.empty((T, P), dtype=np.int64)
    g_next = graph.next if T > 1 else np.zeros((1, graph.width, model.n_obs), dtype=np.int64)
    project_layers(states.dirty, states.on_table, states.n_succ, states.n_fail, states.memory, states.done,
                   np.ascontiguousarray(U, dtype=np.float64), graph.actions, g_next, *tables(model).args,
                   L_on, L_ns, L_nf, L_mem, L_done, node, reward, obs)
    layers = [type(states)(states.dirty, L_on[t], L_ns[t], L_nf[t], L_mem[t], L_done[t]) for t in range(T + 1)]
    return layers, node, reward, obs


def grasp_probabilities(model, states) -> np.ndarray:
    """[P, N] each object's grasp success probability per particle, 0 where it is off the table."""
    out = np.empty(states.on_table.shape)
    grasp_probs(states.on_table, states.n_succ, states.n_fail, model.occ_idx, model.occ_valid, model.offset,
                model.pow2, model.slot_canon, model.slot_grasp_prior, float(model.params.n_prior), out)
    return out


def belief_weights_update(model, states, weights, action: int, obs: int):
    """(next States, normalised weights, their effective sample size or -1 when no particle
    explains obs): `planning.pgi.belief_update` before its resampling, compiled."""
    nxt = states.copy()
    lik = np.empty(len(states))
    WORK.rows += len(states)
    w, ess = belief_weights(nxt.dirty, nxt.on_table, nxt.n_succ, nxt.n_fail, nxt.memory, nxt.done,
                            np.ascontiguousarray(weights, dtype=np.float64), int(action), int(obs),
                            *tables(model).args, lik)
    return nxt, w, ess


def likelihood(model, states, action: int, obs: int):
    """(next States, P(obs | state, action) per particle): `CupsPOMDP.likelihood` for one
    action and one observation, compiled."""
    nxt = states.copy()
    lik = np.empty(len(states))
    WORK.rows += len(states)
    belief_step(nxt.dirty, nxt.on_table, nxt.n_succ, nxt.n_fail, nxt.memory, nxt.done, int(action), int(obs),
                *tables(model).args, lik)
    return nxt, lik


def observation_distribution(model, states, weights, action: int, idx: np.ndarray) -> np.ndarray:
    """[n_obs] sum over j in idx of weights[j] P(o | particle j, action)."""
    out = np.empty(model.n_obs)
    observation_probs(states.dirty, states.on_table, states.n_succ, states.n_fail, states.memory, states.done,
                      np.ascontiguousarray(weights, dtype=np.float64), idx, int(action), model.n_obs,
                      *tables(model).args, out)
    return out


def step(model, states, actions, u: np.ndarray):
    """`CupsPOMDP.step` compiled: (next States, obs, reward) with uniforms u [P, 1 + k]."""
    nxt = states.copy()
    P = len(states)
    WORK.rows += P
    obs = np.empty(P, dtype=np.int64)
    rew = np.empty(P)
    acts = np.ascontiguousarray(np.broadcast_to(np.asarray(actions, dtype=np.int64), (P,)))
    step_rows(nxt.dirty, nxt.on_table, nxt.n_succ, nxt.n_fail, nxt.memory, nxt.done, acts,
              np.ascontiguousarray(u, dtype=np.float64)[None], 0, obs, rew, *tables(model).args)
    return nxt, obs, rew


def improve_nodes(model, graph, t, states, node, weight, pid, U, mask, table=None, pin=None):
    """`planning.pgi.improve_nodes` without cross-fitting, compiled: three calls (the rows,
    `row_values`, `decide`) instead of its NumPy bookkeeping; bitwise the same graph changes
    and values (tests/test_kernel.py)."""
    nA, nO = model.n_actions, model.n_obs
    W = graph.width
    changed = np.zeros(W, dtype=bool)
    old = graph.actions[t]
    cand, j, aa = candidate_rows(node, weight, mask, states.on_table, model.feasible, old, int(t),
                                 -1 if pin is None else int(pin), nA)
    if len(j) == 0:
        return changed
    o, r, vals = values(model, states, j, aa, pid[j], t, U, graph)
    last = t == graph.horizon - 1
    Q = np.empty((W, nA))
    choice = np.empty((W, nA, nO), dtype=np.int64)
    if last:
        old_next = next_t = np.zeros((W, nO), dtype=np.int64)
    else:
        next_t = graph.next[t]
        old_next = next_t.copy()
    decide(j, aa, o, r, vals, node, weight, cand, mask, last, old_next, old, next_t, TOL, Q, choice, changed)
    if table is not None:
        table["Q"] = table["Q_in_sample"] = Q
        table["edges"] = None if last else choice
    return changed


def sums(rkey, gkey, w, r, vals, n_r: int, n_g: int):
    """(R [n_r], G [n_g, vals.shape[1]]): see `accumulate`."""
    R = np.empty(n_r)
    G = np.empty((n_g, vals.shape[1]))
    accumulate(rkey, gkey, w, r, vals, R, G)
    return R, G
