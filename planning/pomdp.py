"""The dirty-cups POMDP as a vectorised generative model over particles.

States are a struct of arrays over particles x objects (`States`), never Python objects
per particle. `CupsPOMDP.step(states, actions, u)` maps a batch of states and one action
per particle to next states, observation codes and rewards; the uniform random numbers
`u` (particles x (1 + k)) are passed in so that callers can use common random numbers.
The same transition, run with a forced observation, gives the observation likelihood
for belief updates and the exact outcome distribution for the exact solver: one
implementation of the dynamics.

Actions are integers: 0 = FINISH, 1 + i = LIFT(i), 1 + N + i = WASH(i).
Observations are integers: bit 0 = grasp success, then for observed slot j a base-3 digit
(0 none, 1 CLEAN, 2 DIRTY) weighted 2 * 3^j. FINISH yields observation 0.

Choices where the paper is silent (documented here, used everywhere):
- Grasps made by LIFT count in the grasp history, like WASH grasps.
- An action on an object that is no longer on the table (possible inside a policy graph
  for some particles) is a failed grasp with the failed-grasp reward and no symbols.
- Symbols are observed after failed grasps too; the setting is then unchanged, so the
  memory usually returns what was already seen (no new information).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.actions import Action, Observation, NONE_SYMBOL
from planning import model as M
from planning.world import WorldModel

UNKNOWN, CLEAN, DIRTY = -1, 0, 1


@dataclass
class States:
    dirty: np.ndarray  # bool [P, N]   hidden
    on_table: np.ndarray  # bool [P, N]
    n_succ: np.ndarray  # float [P, N]
    n_fail: np.ndarray  # float [P, N]
    memory: np.ndarray  # int8 [P, M]   per (object, occlusion setting) slot: -1, 0 clean, 1 dirty
    done: np.ndarray  # bool [P]      FINISH executed

    def __len__(self) -> int:
        return self.dirty.shape[0]

    def take(self, idx) -> "States":
        return States(*(a[idx] for a in self._arrays()))

    def copy(self) -> "States":
        return States(*(a.copy() for a in self._arrays()))

    def _arrays(self):
        return (self.dirty, self.on_table, self.n_succ, self.n_fail, self.memory, self.done)

    @staticmethod
    def concat(parts: list["States"]) -> "States":
        return States(*(np.concatenate(cols) for cols in zip(*(p._arrays() for p in parts))))


class CupsPOMDP:
    """The generative model compiled from a world model's geometry and parameters."""

    def __init__(self, world: WorldModel):
        self.world = world
        self.params = world.params
        self.rewards = world.rewards
        self.ids = world.ids
        n = self.n_objects = len(world.objects)
        self.k = world.params.k
        self.n_actions = 2 * n + 1
        self.n_obs = 2 * 3**self.k
        idx = {oid: i for i, oid in enumerate(self.ids)}

        m = np.array([len(o.occluders) for o in world.objects], dtype=np.int64)
        mo = max(1, int(m.max(initial=0)))
        self.occ = np.full((n, mo), -1, dtype=np.int64)
        tou = np.zeros((n, mo))
        for i, o in enumerate(world.objects):
            for j, (a, t) in enumerate(o.occluders.items()):
                self.occ[i, j] = idx[a]
                tou[i, j] = t
        self.pow2 = (1 << np.arange(mo)).astype(np.int64)
        self.offset = np.concatenate([[0], np.cumsum(1 << m)[:-1]]).astype(np.int64)
        self.n_slots = int((1 << m).sum())
        # per slot: the occlusion ratio of its object in that setting and the probabilities
        slot_obj = np.repeat(np.arange(n), 1 << m)
        slot_mask = np.arange(self.n_slots) - self.offset[slot_obj]
        bits = (slot_mask[:, None] >> np.arange(mo)[None, :]) & 1
        slot_tou = (bits * tou[slot_obj]).sum(1)
        tot = np.array([o.perimeter for o in world.objects], dtype=float)
        self.slot_object = slot_obj
        self.slot_ratio = np.asarray(M.occlusion_ratio(tot[slot_obj], slot_tou), dtype=float).reshape(-1)
        self.slot_grasp_prior = np.asarray(M.grasp_prior(self.slot_ratio, self.params)).reshape(-1)
        self.slot_p_dd = np.asarray(M.p_seen_dirty_given_dirty(self.slot_ratio, self.params)).reshape(-1)
        self.slot_p_cc = np.asarray(M.p_seen_clean_given_clean(self.slot_ratio, self.params)).reshape(-1)

        # candidates observed after acting on a: objects a occludes, nearest first
        cent = np.array([o.centroid for o in world.objects], dtype=float).reshape(n, 3)
        cands = []
        for a in range(n):
            c = [i for i in range(n) if a in self.occ[i]]
            c.sort(key=lambda i: (float(np.linalg.norm(cent[i] - cent[a])), self.ids[i]))
            cands.append(c)
        mc = max(1, max((len(c) for c in cands), default=0))
        self.cand = np.full((n, mc), -1, dtype=np.int64)
        for a, c in enumerate(cands):
            self.cand[a, : len(c)] = c
        self._pow3 = 3 ** np.arange(self.k)

    # ---- actions and observations as the user sees them ---------------------------------
    def action_index(self, action: Action) -> int:
        if action.kind == "FINISH":
            return 0
        i = self.ids.index(action.target)
        return 1 + i if action.kind == "LIFT" else 1 + self.n_objects + i

    def action(self, index: int) -> Action:
        index = int(index)
        if index == 0:
            return Action("FINISH")
        kind = "LIFT" if index <= self.n_objects else "WASH"
        return Action(kind, self.ids[(index - 1) % self.n_objects])

    def obs_code(self, observation: Observation) -> int:
        code = int(observation.grasp)
        for j, s in enumerate(observation.symbols[: self.k]):
            code += 2 * {NONE_SYMBOL: 0, "C": 1, "D": 2}[s] * 3**j
        return code

    def observation(self, code: int) -> Observation:
        code = int(code)
        syms = []
        rest = code // 2
        for _ in range(self.k):
            syms.append((NONE_SYMBOL, "C", "D")[rest % 3])
            rest //= 3
        return Observation(bool(code & 1), tuple(syms))

    def legal_mask(self, on_table_row: np.ndarray) -> np.ndarray:
        """Legal actions for one state's on-table vector: FINISH + LIFT/WASH of objects on the table."""
        return np.concatenate([[True], on_table_row, on_table_row])

    # ---- states ---------------------------------------------------------------------------
    def setting_slot(self, on_table: np.ndarray, obj: np.ndarray, lifted: np.ndarray) -> np.ndarray:
        """Memory slot of object `obj` (per row) in the setting given by the rows' on-table flags,
        with object `lifted` (per row, -1 for none) held up."""
        occ = self.occ[obj]  # [B, mo]
        rows = np.arange(len(obj))[:, None]
        present = (occ >= 0) & on_table[rows, np.clip(occ, 0, None)] & (occ != lifted[:, None])
        return self.offset[obj] + (present * self.pow2[None, :]).sum(1)

    def states_from_world(self, world: WorldModel, n: int, rng: np.random.Generator,
                          dirty_p: np.ndarray | None = None) -> States:
        """n particles from the current belief: dirtiness sampled from the attribute
        probability (or `dirty_p`), everything else as observed."""
        nobj = self.n_objects
        p = M.dirty_probability(world) if dirty_p is None else dirty_p
        dirty = rng.random((n, nobj)) < p[None, :]
        on_table = np.tile(np.array([o.on_table for o in world.objects], dtype=bool), (n, 1))
        ns = np.tile(np.array([o.grasp_success for o in world.objects], dtype=float), (n, 1))
        nf = np.tile(np.array([o.grasp_failure for o in world.objects], dtype=float), (n, 1))
        mem = np.full(self.n_slots, UNKNOWN, dtype=np.int8)
        for i, o in enumerate(world.objects):
            order = {a: j for j, a in enumerate(o.occluders)}
            for e in o.memory:
                mask = sum(1 << order[a] for a in e.occluders)
                mem[self.offset[i] + mask] = DIRTY if e.observed == "dirty" else CLEAN
        memory = np.tile(mem, (n, 1))
        return States(dirty, on_table, ns, nf, memory, np.zeros(n, dtype=bool))

    def random_numbers(self, rng: np.random.Generator, n: int) -> np.ndarray:
        return rng.random((n, 1 + self.k))

    # ---- dynamics ------------------------------------------------------------------------------
    def step(self, states: States, actions, u: np.ndarray, *, inplace: bool = False):
        """Sample a transition for every particle: returns (next_states, obs[P], reward[P]).
        `inplace=True` reuses `states`' arrays for the next states (for temporaries: it saves a
        copy of every array in the planner's inner loops)."""
        nxt, obs, rew, _ = self._transition(states, actions, u, None, inplace)
        return nxt, obs, rew

    def likelihood(self, states: States, actions, obs) -> tuple[States, np.ndarray, np.ndarray]:
        """Transition forced to produce observation `obs` (scalar or per particle):
        returns (next_states, P(obs | state, action) per particle, reward)."""
        nxt, _, rew, lik = self._transition(states, actions, None, obs)
        return nxt, lik, rew

    def terminal_value(self, states: States) -> np.ndarray:
        """The penalty charged at the end of an episode or of the look-ahead:
        dirty_left per dirty object still on the table (0 once FINISH was executed)."""
        left = (states.dirty & states.on_table).sum(1)
        return np.where(states.done, 0.0, self.rewards.dirty_left * left)

    def grasp_prob(self, states: States, rows: np.ndarray, target: np.ndarray) -> np.ndarray:
        slot = self.setting_slot(states.on_table[rows], target, np.full(len(rows), -1))
        return M.grasp_success_prob(self.slot_grasp_prior[slot], states.n_succ[rows, target],
                                    states.n_fail[rows, target], self.params.n_prior)

    def _transition(self, states: States, actions, u, forced, inplace: bool = False):
        P = len(states)
        a = np.broadcast_to(np.asarray(actions, dtype=np.int64), (P,))
        s = states if inplace else states.copy()
        reward = np.zeros(P)
        obs = np.zeros(P, dtype=np.int64)
        lik = np.ones(P)
        forced_arr = None if forced is None else np.broadcast_to(np.asarray(forced, dtype=np.int64), (P,))
        rw = self.rewards
        active = ~s.done
        fin = active & (a == 0)
        if fin.any():
            reward[fin] = rw.dirty_left * (s.dirty[fin] & s.on_table[fin]).sum(1)
            s.done[fin] = True
            if forced_arr is not None:
                lik[fin] = (forced_arr[fin] == 0).astype(float)
        if forced_arr is not None:
            lik[s.done & ~fin & (forced_arr != 0)] = 0.0  # finished particles emit observation 0
        rows = np.nonzero(active & (a > 0))[0]
        if rows.size == 0:
            return s, obs, reward, lik
        aa = a[rows]
        n = self.n_objects
        wash = aa > n
        tgt = np.where(wash, aa - 1 - n, aa - 1)
        valid = s.on_table[rows, tgt]
        pg = self.grasp_prob(s, rows, tgt)
        if forced_arr is None:
            succ = valid & (u[rows, 0] < pg)
        else:
            fo = forced_arr[rows]
            succ = valid & ((fo & 1) == 1)
            lik[rows] *= np.where(valid, np.where(succ, pg, 1.0 - pg), (fo == 0).astype(float))
        fail = valid & ~succ
        s.n_succ[rows[succ], tgt[succ]] += 1.0
        s.n_fail[rows[fail], tgt[fail]] += 1.0
        dirty_t = s.dirty[rows, tgt]
        r = np.where(wash, np.where(succ, np.where(dirty_t, rw.wash_dirty, rw.wash_clean), rw.failed_grasp), rw.lift)
        r = np.where(valid, r, rw.failed_grasp)
        reward[rows] = r
        ws = succ & wash
        s.on_table[rows[ws], tgt[ws]] = False
        code = succ.astype(np.int64)

        # the k nearest on-table objects that the target occludes
        vr, vt = rows[valid], tgt[valid]
        lifted = np.where(succ & ~wash, tgt, -1)[valid]
        if vr.size:
            cand = self.cand[vt]  # [B, C]
            cand_on = (cand >= 0) & s.on_table[vr[:, None], np.clip(cand, 0, None)]
            rank = np.cumsum(cand_on, axis=1)
            vcode = np.zeros(vr.size, dtype=np.int64)
            fsym = None if forced_arr is None else (forced_arr[vr] // 2)
            for j in range(self.k):
                pick = cand_on & (rank == j + 1)
                has = pick.any(1)
                if forced_arr is not None:
                    want = (fsym // 3**j) % 3  # 0 none, 1 clean, 2 dirty
                    lik[vr[has & (want == 0)]] = 0.0
                    lik[vr[~has & (want != 0)]] = 0.0
                if not has.any():
                    continue
                b = np.nonzero(has)[0]
                obj = cand[b, pick[b].argmax(1)]
                prow = vr[b]
                slot = self.setting_slot(s.on_table[prow], obj, lifted[b])
                mem = s.memory[prow, slot]
                known = mem >= 0
                p_dirty_seen = np.where(s.dirty[prow, obj], self.slot_p_dd[slot], 1.0 - self.slot_p_cc[slot])
                if forced_arr is None:
                    seen_dirty = np.where(known, mem == DIRTY, u[prow, 1 + j] < p_dirty_seen)
                else:
                    w = want[b]
                    seen_dirty = w == 2
                    ok = w != 0
                    l = np.where(known, (mem == DIRTY) == seen_dirty, np.where(seen_dirty, p_dirty_seen, 1.0 - p_dirty_seen))
                    lik[prow] *= np.where(ok, l, 1.0)
                new = ~known
                s.memory[prow[new], slot[new]] = np.where(seen_dirty[new], DIRTY, CLEAN)
                vcode[b] += 2 * (1 + seen_dirty.astype(np.int64)) * self._pow3[j]
            code[valid] += vcode
        obs[rows] = code
        return s, obs, reward, lik

    def outcomes(self, state: States, action: int):
        """Exact outcome distribution of one action from ONE state (len(state) == 1):
        a list of (probability, next_state, obs_code, reward) with probability > 0."""
        assert len(state) == 1
        out = []
        codes = [0] if (action == 0 or state.done[0]) else range(self.n_obs)
        for code in codes:
            nxt, lik, rew = self.likelihood(state, action, code)
            if lik[0] > 0:
                out.append((float(lik[0]), nxt, int(code), float(rew[0])))
        return out


def effective_sample_size(weights: np.ndarray) -> float:
    w = weights / weights.sum()
    return float(1.0 / np.sum(w * w))


def systematic_resample(weights: np.ndarray, rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Indices of a systematic resample (low variance, deterministic given rng)."""
    n = len(weights) if n is None else n
    c = np.cumsum(weights / weights.sum())
    c[-1] = 1.0
    return np.searchsorted(c, (rng.random() + np.arange(n)) / n)


class ParticleBelief:
    """A weighted particle set with the SIR update of section 3.2 (resample when the effective
    sample size falls below `ess_threshold` x the particle count; 0.1 in the paper)."""

    def __init__(self, model: CupsPOMDP, states: States, weights: np.ndarray | None = None,
                 ess_threshold: float = 0.1):
        self.model = model
        self.states = states
        self.weights = np.full(len(states), 1.0 / len(states)) if weights is None else weights / weights.sum()
        self.ess_threshold = ess_threshold

    def update(self, action: int, obs: int, rng: np.random.Generator) -> bool:
        """Condition on (action, observation). Returns False (and leaves the belief unchanged)
        when no particle explains the observation."""
        nxt, lik, _ = self.model.likelihood(self.states, action, obs)
        w = self.weights * lik
        if w.sum() <= 0:
            return False
        w /= w.sum()
        self.states = nxt
        self.weights = w
        if effective_sample_size(w) < self.ess_threshold * len(w):
            idx = systematic_resample(w, rng)
            self.states = nxt.take(idx)
            self.weights = np.full(len(idx), 1.0 / len(idx))
        return True

    def dirty_probability(self) -> np.ndarray:
        return self.weights @ self.states.dirty

    def on_table_probability(self) -> np.ndarray:
        return self.weights @ self.states.on_table
