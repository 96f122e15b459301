"""Exact beliefs of the dirty-cups POMDP, factored: the planner's exact expectations.

Given the real history, an object's dirtiness is independent of every other object's
(model.md: the attribute probability of each object is its own product over its memory), its
location, grasp counts and observation memory are observed, and the dynamics never make two
objects' dirtiness dependent: an observation symbol depends on one object's dirtiness, a WASH's
reward on its target's. So the exact belief after any action-observation history is a product
of Bernoullis, P(dirty_i) = p_i, beside the observed part of the state. `Beliefs` holds a batch
of such beliefs as arrays (rows), and `expand` gives every outcome of an action from each row
exactly: its probability, observation code, expected reward and the posterior belief (Bayes on
the p_i of the objects whose dirt was seen). An outcome is at most 2^(1+k) = 8 branches (grasp
success, and a seen symbol for each of the k observed objects whose setting is new), whatever
the number of objects, so the belief tree of a T-step look-ahead has at most 8^(T-1) leaves.

This is the same model as `planning.pomdp.CupsPOMDP` (its slot tables, observed-object
candidates and rewards; the formulas of planning/model.py), in expectation instead of sampled:
`CupsPOMDP._transition` on a sampled dirtiness vector, averaged over the product belief, gives
the same outcome probabilities and rewards. tests/test_belief_tree.py checks that against the
enumerating exact solver (planning/exact.py, which runs `CupsPOMDP.likelihood` on all 2^N
dirtiness vectors).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.model import dirty_probability
from planning.pomdp import CLEAN, DIRTY, UNKNOWN, CupsPOMDP
from planning.world import WorldModel


@dataclass
class Beliefs:
    """B exact beliefs (rows): P(dirty) per object and the observed state."""

    p: np.ndarray  # float [B, N]  P(dirty_i)
    on: np.ndarray  # bool [B, N]   on the table
    ns: np.ndarray  # float [B, N]  grasp successes
    nf: np.ndarray  # float [B, N]  grasp failures
    mem: np.ndarray  # int8 [B, M]   observation memory per (object, setting) slot: -1, 0 clean, 1 dirty
    done: np.ndarray  # bool [B]      FINISH executed

    def __len__(self) -> int:
        return self.p.shape[0]

    def _arrays(self):
        return (self.p, self.on, self.ns, self.nf, self.mem, self.done)

    def take(self, idx) -> "Beliefs":
        return Beliefs(*(a[idx] for a in self._arrays()))

    @staticmethod
    def concat(parts: list["Beliefs"]) -> "Beliefs":
        return Beliefs(*(np.concatenate(cols) for cols in zip(*(b._arrays() for b in parts))))

    # the cell access through which CupsPOMDP's setting_slot and grasp_prob read a state
    def on_table_at(self, rows, objs) -> np.ndarray:
        return self.on[rows, objs]

    def counts_at(self, rows, objs) -> tuple[np.ndarray, np.ndarray]:
        return self.ns[rows, objs], self.nf[rows, objs]

    def memory_at(self, rows, slots) -> np.ndarray:
        return self.mem[rows, slots]

    def keys(self) -> list[bytes]:
        """One byte string per row: equal keys, equal beliefs (p rounded to 1e-12)."""
        p = np.round(self.p, 12)
        parts = [np.ascontiguousarray(a).view(np.uint8).reshape(len(self), -1)
                 for a in (p, self.on, self.ns, self.nf, self.mem, self.done[:, None])]
        rows = np.concatenate(parts, axis=1)
        return [r.tobytes() for r in rows]


def root_belief(model: CupsPOMDP, world: WorldModel) -> Beliefs:
    """The exact current belief of a world model (one row): P(dirty) from the real history."""
    s = model.states_from_world(world, 1, np.random.default_rng(0), dirty_p=np.zeros(model.n_objects))
    p = np.asarray(dirty_probability(world), dtype=float)[None, :]
    return Beliefs(p, s.on_table.copy(), s.n_succ.copy(), s.n_fail.copy(), s.memory.copy(), s.done.copy())


def terminal(model: CupsPOMDP, b: Beliefs) -> np.ndarray:
    """[B] the expected penalty at the end of the look-ahead (0 once FINISH was executed)."""
    return np.where(b.done, 0.0, model.rewards.dirty_left * (b.p * b.on).sum(1))


class _Locations:
    """The cell-access view of an on-table array that `CupsPOMDP.setting_slot` reads."""

    def __init__(self, on: np.ndarray):
        self.on = on

    def on_table_at(self, rows, objs):
        return self.on[rows, objs]


@dataclass
class Outcomes:
    """The outcomes of one action from each of R beliefs: O rows in all, `row[o]` says which."""

    row: np.ndarray  # [O] the input row
    prob: np.ndarray  # [O] P(outcome | belief, action) > 0
    obs: np.ndarray  # [O] observation code (CupsPOMDP's coding)
    reward: np.ndarray  # [O] expected reward of the step given the outcome
    beliefs: Beliefs  # [O] the posterior beliefs


def expand(model: CupsPOMDP, b: Beliefs, actions, symbols: bool = True) -> Outcomes:
    """Every outcome of action actions[r] (0 FINISH, 1 + i LIFT i, 1 + N + i WASH i) from belief
    row r, exactly (outcomes of probability 0 are left out; rows of one input row are
    consecutive). The dynamics are CupsPOMDP's: a finished belief emits observation 0 and
    earns nothing; FINISH earns dirty_left per expected dirty object on the table; an action on
    an object not on the table is a failed grasp with no symbols; otherwise the grasp succeeds
    with the Beta mean of the object's setting and counts, LIFT and failed grasps cost, a WASH
    that succeeds earns wash_dirty or wash_clean by the target's P(dirty) and removes it, and
    the k nearest on-table objects that the target occludes are seen in their setting (the
    target held up after a successful LIFT): remembered symbols come back unchanged, a new
    setting's symbol is DIRTY with p pdd + (1 - p)(1 - pcc) and is remembered.

    `symbols=False` leaves the seen symbols out (at most 2 outcomes, the grasp's; observation
    codes then carry the grasp bit only, posteriors are the prior): enough where only the
    expected reward and terminal penalty after the step matter (the last step of a
    look-ahead), since the posterior P(dirty) averages to the prior."""
    R, N, k = len(b), model.n_objects, model.k
    a = np.broadcast_to(np.asarray(actions, dtype=np.int64), (R,))
    rw = model.rewards
    if not symbols:
        k = 0
    B = 1 << (1 + k)  # branches per row: grasp bit, then one bit per observed slot
    br = np.arange(B)
    g_bit = (br & 1).astype(bool)  # [B] grasp success in this branch
    prob = np.zeros((R, B))
    obs = np.zeros((R, B), dtype=np.int64)
    rew = np.zeros((R, B))
    rows = np.repeat(np.arange(R), B)
    out = b.take(rows)  # [R*B] the posterior beliefs, edited below
    op, oon, ons, onf, omem = (x.reshape(R, B, -1) for x in (out.p, out.on, out.ns, out.nf, out.mem))
    odone = out.done.reshape(R, B)

    active = ~b.done
    # finished beliefs: one outcome, observation 0, no reward
    prob[b.done, 0] = 1.0
    fin = active & (a == 0)
    if fin.any():
        prob[fin, 0] = 1.0
        rew[fin, 0] = rw.dirty_left * (b.p[fin] * b.on[fin]).sum(1)
        odone[fin, 0] = True
    act = np.nonzero(active & (a > 0))[0]
    if act.size:
        aa = a[act]
        wash = aa > N
        tgt = np.where(wash, aa - 1 - N, aa - 1)
        valid = b.on[act, tgt]
        inv = act[~valid]  # not on the table: a failed grasp, no symbols
        prob[inv, 0] = 1.0
        rew[inv, 0] = rw.failed_grasp
        v, wv, tv = act[valid], wash[valid], tgt[valid]
        if v.size:
            pg = model.grasp_prob(b, v, tv)
            for g in (0, 1):
                pb = pg if g else 1.0 - pg
                sel = br[g_bit == bool(g)]  # the branches with this grasp bit
                # counts, reward, removal
                cnt = ons if g else onf
                cnt[v[:, None], sel[None, :], tv[:, None]] += 1.0
                if g:
                    r = np.where(wv, rw.wash_dirty * b.p[v, tv] + rw.wash_clean * (1.0 - b.p[v, tv]), rw.lift)
                    wr = v[wv]
                    oon[wr[:, None], sel[None, :], tv[wv][:, None]] = False
                else:
                    r = np.full(v.size, rw.failed_grasp)
                rew[v[:, None], sel[None, :]] = r[:, None]
                on_after = b.on[v].copy()
                if g:
                    on_after[np.nonzero(wv)[0], tv[wv]] = False
                lifted = np.where(~wv, tv, -1) if g else np.full(v.size, -1)  # a successful LIFT holds it up
                where = _Locations(on_after)
                # the k nearest on-table candidates the target occludes
                cand = model.cand[tv]
                cand_on = model.cand_valid[tv] & np.take_along_axis(on_after, model.cand_idx[tv], axis=1)
                rank = np.cumsum(cand_on, axis=1)
                pbr = np.repeat(pb[:, None], len(sel), axis=1)  # [V, B/2] branch probabilities
                code = np.full((v.size, len(sel)), g, dtype=np.int64)
                bits = sel >> 1  # the symbol bits of each branch
                for j in range(k):
                    pick = cand_on & (rank == j + 1)
                    has = pick.any(1)
                    obj = cand[np.arange(v.size), pick.argmax(1)]
                    slot = model.setting_slot(where, np.arange(v.size), obj, lifted)
                    mem = b.mem[v, slot]
                    known = mem >= 0
                    p_o = b.p[v, obj]
                    p_seen = p_o * model.slot_p_dd[slot] + (1.0 - p_o) * (1.0 - model.slot_p_cc[slot])
                    want_d = ((bits >> j) & 1).astype(bool)  # [B/2] this branch sees DIRTY at rank j
                    # probability of the branch's symbol: none (no candidate): only the D=0 branch;
                    # remembered: only the remembered symbol; new: p_seen / 1 - p_seen
                    lik = np.where(~has[:, None], (~want_d)[None, :].astype(float),
                                   np.where(known[:, None],
                                            (want_d[None, :] == (mem == DIRTY)[:, None]).astype(float),
                                            np.where(want_d[None, :], p_seen[:, None], 1.0 - p_seen[:, None])))
                    pbr = pbr * lik
                    seen_d = np.where(known[:, None], (mem == DIRTY)[:, None], want_d[None, :])
                    code = code + np.where(has[:, None], 2 * (1 + seen_d.astype(np.int64)) * 3**j, 0)
                    # posterior of the seen object and the memory, where the symbol is new
                    new = has & ~known
                    if new.any():
                        nv = np.nonzero(new)[0]
                        pdd, pcc = model.slot_p_dd[slot[nv]], model.slot_p_cc[slot[nv]]
                        with np.errstate(invalid="ignore", divide="ignore"):
                            post_d = p_o[nv] * pdd / p_seen[nv]
                            post_c = p_o[nv] * (1.0 - pdd) / (1.0 - p_seen[nv])
                        post = np.where(want_d[None, :], post_d[:, None], post_c[:, None])
                        ok = np.isfinite(post)
                        cur = op[v[nv][:, None], sel[None, :], obj[nv][:, None]]
                        op[v[nv][:, None], sel[None, :], obj[nv][:, None]] = np.where(ok, post, cur)
                        omem[v[nv][:, None], sel[None, :], slot[nv][:, None]] = np.where(
                            want_d[None, :], DIRTY, CLEAN).astype(np.int8)
                prob[v[:, None], sel[None, :]] = pbr
                obs[v[:, None], sel[None, :]] = code
    keep = np.nonzero(prob.reshape(-1) > 0)[0]
    return Outcomes(rows[keep], prob.reshape(-1)[keep], obs.reshape(-1)[keep], rew.reshape(-1)[keep],
                    out.take(keep))
