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


class WorkCounter:
    """Rows passed through the dynamics, process-wide: `dishbot bench planner` reports the
    planner's work per step with it (a count that, unlike wall time, does not depend on the
    machine's load)."""

    rows = 0


WORK = WorkCounter()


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

    # ---- cell access: the dynamics read and write states only through these (RowStates
    # implements the same), `rows` and `objs` / `slots` broadcast together ----------------------
    def dirty_at(self, rows, objs) -> np.ndarray:
        return self.dirty[rows, objs]

    def on_table_at(self, rows, objs) -> np.ndarray:
        return self.on_table[rows, objs]

    def counts_at(self, rows, objs) -> tuple[np.ndarray, np.ndarray]:
        return self.n_succ[rows, objs], self.n_fail[rows, objs]

    def memory_at(self, rows, slots) -> np.ndarray:
        return self.memory[rows, slots]

    def dirty_left(self, rows=slice(None)) -> np.ndarray:
        """Dirty objects still on the table, per row."""
        return (self.dirty[rows] & self.on_table[rows]).sum(1)

    def add_grasps(self, rows, objs, success) -> None:
        """Count one grasp of objs[i] in row rows[i] (rows distinct), successful where `success`."""
        self.n_succ[rows[success], objs[success]] += 1.0
        self.n_fail[rows[~success], objs[~success]] += 1.0

    def remove(self, rows, objs) -> None:
        """objs[i] leaves the table in row rows[i] (rows distinct)."""
        self.on_table[rows, objs] = False

    def remember(self, rows, slots, values) -> None:
        """Store a symbol (CLEAN / DIRTY) in memory slot slots[i] of row rows[i] (rows distinct)."""
        self.memory[rows, slots] = values


class RowStates:
    """Rows that are small edits of the particles of a base `States`.

    The policy-graph planner steps (particle x candidate action x next node) rows, with 2 n + 1
    candidate actions per node; with `States`, copying a row costs O(n) and a round O(n^2).
    Here row r is base particle `src[r]` with the few cells its steps changed:

    - its own object `own[r]` (the target of its first action, -1 for none): on_table, n_succ,
      n_fail in the 1-D arrays `own_on / own_succ / own_fail`;
    - shared objects `shared` (objects that later steps act on, e.g. the graph's actions; added
      on first write, initialised from the base for every row): `sh_on / sh_succ / sh_fail`
      [R, K], `col_of[obj]` its column or -1; own takes precedence over shared;
    - memory: the slots written, a list per row `mslot / mval` [R, Dm] with `mcount` used.

    Copying or taking rows costs O(K + Dm) per row, independent of n (K is at most the number
    of distinct objects the later actions target, Dm at most k per step). The base is shared
    and must not change while rows refer to it; `dirty` never changes, and `left` (dirty objects
    on the table) is kept per row for the terminal penalty. The dynamics give bitwise the same
    results on RowStates as on the equivalent States (`materialize`).
    """

    def __init__(self, base: States, col_of, shared, arrays):
        self.base, self.col_of, self.shared = base, col_of, shared
        (self.src, self.own, self.own_on, self.own_succ, self.own_fail, self.sh_on, self.sh_succ,
         self.sh_fail, self.mslot, self.mval, self.mcount, self.done, self.left) = arrays

    @classmethod
    def of(cls, base: States, src: np.ndarray, own: np.ndarray, memory_room: int = 2,
           base_left: np.ndarray | None = None) -> "RowStates":
        """Rows base[src] with own objects `own` (-1: none); no copy of the base's rows.
        `base_left` = base.dirty_left() if the caller has it (it is O(base) to compute)."""
        src = np.asarray(src, dtype=np.int64)
        own = np.asarray(own, dtype=np.int64)
        R = len(src)
        b, o = src, np.maximum(own, 0)
        left = (base.dirty_left() if base_left is None else base_left)[src]
        n = base.dirty.shape[1]
        room = max(1, memory_room)
        return cls(base, np.full(n, -1, dtype=np.int64), [], (
            src, own, base.on_table[b, o], base.n_succ[b, o], base.n_fail[b, o],
            np.zeros((R, 0), dtype=bool), np.zeros((R, 0)), np.zeros((R, 0)),
            np.zeros((R, room), dtype=np.int64), np.zeros((R, room), dtype=np.int8),
            np.zeros(R, dtype=np.int64), base.done[src], left))

    def _arrays(self):
        return (self.src, self.own, self.own_on, self.own_succ, self.own_fail, self.sh_on, self.sh_succ,
                self.sh_fail, self.mslot, self.mval, self.mcount, self.done, self.left)

    def __len__(self) -> int:
        return len(self.src)

    def take(self, idx) -> "RowStates":
        return RowStates(self.base, self.col_of.copy(), list(self.shared), tuple(a[idx] for a in self._arrays()))

    def copy(self) -> "RowStates":
        return RowStates(self.base, self.col_of.copy(), list(self.shared), tuple(a.copy() for a in self._arrays()))

    def materialize(self) -> States:
        """The equivalent States (for tests and inspection)."""
        s = self.base.take(self.src)
        for c, obj in enumerate(self.shared):
            s.on_table[:, obj], s.n_succ[:, obj], s.n_fail[:, obj] = self.sh_on[:, c], self.sh_succ[:, c], self.sh_fail[:, c]
        r = np.nonzero(self.own >= 0)[0]
        o = self.own[r]
        s.on_table[r, o], s.n_succ[r, o], s.n_fail[r, o] = self.own_on[r], self.own_succ[r], self.own_fail[r]
        r, c = np.nonzero(np.arange(self.mslot.shape[1])[None, :] < self.mcount[:, None])
        s.memory[r, self.mslot[r, c]] = self.mval[r, c]
        s.done = self.done.copy()
        return s

    # ---- reads ------------------------------------------------------------------------------
    def _locate(self, rows, objs):
        """Where cells (rows, objs) (broadcast) live: base rows, shared column (or None), own."""
        sc = None
        if self.shared:
            c = self.col_of[objs]
            if (c >= 0).any():
                sc = c
        return self.src[rows], sc, self.own[rows] == objs

    def _get(self, base_arr, own_arr, sh_arr, rows, objs, where):
        b, sc, mine = where
        v = base_arr[b, objs]
        if sc is not None:
            v = np.where(sc >= 0, sh_arr[rows, np.maximum(sc, 0)], v)
        return np.where(mine, own_arr[rows], v)

    def dirty_at(self, rows, objs) -> np.ndarray:
        return self.base.dirty[self.src[rows], objs]

    def on_table_at(self, rows, objs) -> np.ndarray:
        return self._get(self.base.on_table, self.own_on, self.sh_on, rows, objs, self._locate(rows, objs))

    def counts_at(self, rows, objs) -> tuple[np.ndarray, np.ndarray]:
        where = self._locate(rows, objs)
        return (self._get(self.base.n_succ, self.own_succ, self.sh_succ, rows, objs, where),
                self._get(self.base.n_fail, self.own_fail, self.sh_fail, rows, objs, where))

    def memory_at(self, rows, slots) -> np.ndarray:
        v = self.base.memory[self.src[rows], slots]
        used = self.mcount[rows]
        for c in range(int(used.max(initial=0))):
            m = (c < used) & (self.mslot[rows, c] == slots)
            v = np.where(m, self.mval[rows, c], v)
        return v

    def dirty_left(self, rows=slice(None)) -> np.ndarray:
        return self.left[rows].copy()

    # ---- writes (rows distinct within a call) --------------------------------------------------
    def _split(self, rows, objs):
        """(own part, shared part with columns): the shared objects are added as needed."""
        mine = self.own[rows] == objs
        r, o = rows[~mine], objs[~mine]
        if r.size:
            for obj in np.unique(o[self.col_of[o] < 0]):
                self._add_shared(int(obj))
        return rows[mine], r, self.col_of[o]

    def _add_shared(self, obj: int) -> None:
        self.col_of[obj] = len(self.shared)
        self.shared.append(obj)
        b = self.src
        self.sh_on = np.concatenate([self.sh_on, self.base.on_table[b, obj][:, None]], axis=1)
        self.sh_succ = np.concatenate([self.sh_succ, self.base.n_succ[b, obj][:, None]], axis=1)
        self.sh_fail = np.concatenate([self.sh_fail, self.base.n_fail[b, obj][:, None]], axis=1)

    def add_grasps(self, rows, objs, success) -> None:
        ro, rs, cs = self._split(rows, objs)
        so = success[self.own[rows] == objs]
        ss = success[self.own[rows] != objs]
        self.own_succ[ro[so]] += 1.0
        self.own_fail[ro[~so]] += 1.0
        self.sh_succ[rs[ss], cs[ss]] += 1.0
        self.sh_fail[rs[~ss], cs[~ss]] += 1.0

    def remove(self, rows, objs) -> None:
        self.left[rows] -= (self.on_table_at(rows, objs) & self.dirty_at(rows, objs))
        ro, rs, cs = self._split(rows, objs)
        self.own_on[ro] = False
        self.sh_on[rs, cs] = False

    def remember(self, rows, slots, values) -> None:
        if rows.size == 0:
            return
        c = self.mcount[rows]
        if c.max() >= self.mslot.shape[1]:
            R = len(self.src)
            self.mslot = np.concatenate([self.mslot, np.zeros((R, 2), dtype=np.int64)], axis=1)
            self.mval = np.concatenate([self.mval, np.zeros((R, 2), dtype=np.int8)], axis=1)
        self.mslot[rows, c] = slots
        self.mval[rows, c] = values
        self.mcount[rows] += 1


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
        # objects whose LIFT/WASH is not known infeasible (contract 1: not legal otherwise)
        self.feasible = np.array([o.infeasible is None for o in world.objects], dtype=bool)
        # objects that can be dirty (cups: a toy's P(dirty) is 0, `ObjectModel.can_be_dirty`)
        self.can_be_dirty = np.array([o.can_be_dirty for o in world.objects], dtype=bool)
        self.n_obs = 2 * 3**self.k
        idx = {oid: i for i, oid in enumerate(self.ids)}

        # the members of each object's occlusion setting (its occluders; with occlusion
        # inheritance also its inherited occluders): slot = offset + mask of members present
        inh = world.params.occlusion_inheritance
        tables = [M.setting_table(o, inh) for o in world.objects]
        m = np.array([len(t[0]) for t in tables], dtype=np.int64)
        mo = max(1, int(m.max(initial=0)))
        self.occ = np.full((n, mo), -1, dtype=np.int64)
        for i, (members, _, _) in enumerate(tables):
            for j, a in enumerate(members):
                self.occ[i, j] = idx[a]
        self.pow2 = (1 << np.arange(mo)).astype(np.int64)
        self.offset = np.concatenate([[0], np.cumsum(1 << m)[:-1]]).astype(np.int64)
        self.n_slots = int((1 << m).sum())
        # per slot: the occlusion ratio of its object in that setting and the probabilities
        slot_obj = np.repeat(np.arange(n), 1 << m)
        slot_tou = np.concatenate([M.setting_tou(d, t, np.arange(1 << len(d))) for _, d, t in tables]) \
            if n else np.zeros(0)
        tot = np.array([o.perimeter for o in world.objects], dtype=float)
        # slot -> the slot of the same setting as the camera sees it (ObjectModel.canonical: an
        # inherited occluder's bit counts only while an occluder it inherits from is absent);
        # the memory is read and written through it. Without inheritance: every slot itself.
        self.slot_canon = np.arange(self.n_slots, dtype=np.int64)
        if inh:
            for i, (o, (members, _, _)) in enumerate(zip(world.objects, tables)):
                if not o.inherited:
                    continue
                pos = {a: j for j, a in enumerate(members)}
                for mask in range(1 << len(members)):
                    key = o.canonical({a for j, a in enumerate(members) if mask >> j & 1}, True)
                    self.slot_canon[self.offset[i] + mask] = self.offset[i] + sum(1 << pos[a] for a in key)
        self.slot_object = slot_obj
        self.slot_ratio = np.asarray(M.occlusion_ratio(tot[slot_obj], slot_tou), dtype=float).reshape(-1)
        self.slot_grasp_prior = np.asarray(M.grasp_prior(self.slot_ratio, self.params)).reshape(-1)
        self.slot_p_dd = np.asarray(M.p_seen_dirty_given_dirty(self.slot_ratio, self.params)).reshape(-1)
        self.slot_p_cc = np.asarray(M.p_seen_clean_given_clean(self.slot_ratio, self.params)).reshape(-1)

        # candidates observed after acting on a: objects a occludes, nearest first; equal
        # distances in world-model order (model.md: never by id spelling)
        cent = np.array([o.centroid for o in world.objects], dtype=float).reshape(n, 3)
        cands = []
        for a in range(n):
            c = [i for i in range(n) if self.ids[a] in world.objects[i].occluders]
            c.sort(key=lambda i: (float(np.linalg.norm(cent[i] - cent[a])), i))
            cands.append(c)
        mc = max(1, max((len(c) for c in cands), default=0))
        self.cand = np.full((n, mc), -1, dtype=np.int64)
        for a, c in enumerate(cands):
            self.cand[a, : len(c)] = c
        self._pow3 = 3 ** np.arange(self.k)
        # the -1 padded tables split for indexing: which entries are valid, indices clipped to >= 0
        self.occ_valid, self.occ_idx = self.occ >= 0, np.maximum(self.occ, 0)
        self.cand_valid, self.cand_idx = self.cand >= 0, np.maximum(self.cand, 0)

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
        """Legal actions for one state's on-table vector: FINISH + LIFT/WASH of objects on the
        table that are not known infeasible (the world model's `infeasible`, taken as fixed
        over the look-ahead: the environment re-checks it every step)."""
        ok = np.asarray(on_table_row, dtype=bool) & self.feasible
        return np.concatenate([[True], ok, ok])

    # ---- states ---------------------------------------------------------------------------
    def setting_slot(self, states, rows: np.ndarray, obj: np.ndarray, lifted: np.ndarray) -> np.ndarray:
        """Memory slot of object `obj[i]` in row `rows[i]`'s current setting (which of its
        occluders are on the table), with object `lifted[i]` (-1 for none) held up."""
        occ = self.occ[obj]  # [B, mo]
        present = self.occ_valid[obj] & states.on_table_at(rows[:, None], self.occ_idx[obj]) & (occ != lifted[:, None])
        return self.slot_canon[self.offset[obj] + (present * self.pow2[None, :]).sum(1)]

    def states_from_world(self, world: WorldModel, n: int, rng: np.random.Generator,
                          dirty_p: np.ndarray | None = None, uniforms: np.ndarray | None = None) -> States:
        """n particles from the current belief: dirtiness sampled from the attribute
        probability (or `dirty_p`), everything else as observed. `uniforms` [n, objects]
        (default: drawn from rng) are the uniforms the dirtiness is drawn with (u < p)."""
        nobj = self.n_objects
        p = M.dirty_probability(world) if dirty_p is None else dirty_p
        u = rng.random((n, nobj)) if uniforms is None else uniforms
        dirty = u < p[None, :]
        on_table = np.tile(np.array([o.on_table for o in world.objects], dtype=bool), (n, 1))
        ns = np.tile(np.array([o.grasp_success for o in world.objects], dtype=float), (n, 1))
        nf = np.tile(np.array([o.grasp_failure for o in world.objects], dtype=float), (n, 1))
        mem = np.full(self.n_slots, UNKNOWN, dtype=np.int8)
        for i, o in enumerate(world.objects):
            order = {a: j for j, a in enumerate(o.setting_members(world.params.occlusion_inheritance))}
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
        return np.where(states.done, 0.0, self.rewards.dirty_left * states.dirty_left())

    def grasp_prob(self, states, rows: np.ndarray, target: np.ndarray) -> np.ndarray:
        slot = self.setting_slot(states, rows, target, np.full(len(rows), -1))
        n_succ, n_fail = states.counts_at(rows, target)
        return M.grasp_success_prob(self.slot_grasp_prior[slot], n_succ, n_fail, self.params.n_prior)

    def _transition(self, states: States, actions, u, forced, inplace: bool = False):
        P = len(states)
        WORK.rows += P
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
            reward[fin] = rw.dirty_left * s.dirty_left(fin)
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
        valid = s.on_table_at(rows, tgt)
        pg = self.grasp_prob(s, rows, tgt)
        if forced_arr is None:
            succ = valid & (u[rows, 0] < pg)
        else:
            fo = forced_arr[rows]
            succ = valid & ((fo & 1) == 1)
            lik[rows] *= np.where(valid, np.where(succ, pg, 1.0 - pg), (fo == 0).astype(float))
        s.add_grasps(rows[valid], tgt[valid], succ[valid])
        dirty_t = s.dirty_at(rows, tgt)
        r = np.where(wash, np.where(succ, np.where(dirty_t, rw.wash_dirty, rw.wash_clean), rw.failed_grasp), rw.lift)
        r = np.where(valid, r, rw.failed_grasp)
        reward[rows] = r
        ws = succ & wash
        s.remove(rows[ws], tgt[ws])
        code = succ.astype(np.int64)

        # the k nearest on-table objects that the target occludes
        vr, vt = rows[valid], tgt[valid]
        lifted = np.where(succ & ~wash, tgt, -1)[valid]
        if vr.size:
            cand = self.cand[vt]  # [B, C]
            cand_on = self.cand_valid[vt] & s.on_table_at(vr[:, None], self.cand_idx[vt])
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
                slot = self.setting_slot(s, prow, obj, lifted[b])
                mem = s.memory_at(prow, slot)
                known = mem >= 0
                p_dirty_seen = np.where(s.dirty_at(prow, obj), self.slot_p_dd[slot], 1.0 - self.slot_p_cc[slot])
                if forced_arr is None:
                    seen_dirty = np.where(known, mem == DIRTY, u[prow, 1 + j] < p_dirty_seen)
                else:
                    w = want[b]
                    seen_dirty = w == 2
                    ok = w != 0
                    l = np.where(known, (mem == DIRTY) == seen_dirty, np.where(seen_dirty, p_dirty_seen, 1.0 - p_dirty_seen))
                    lik[prow] *= np.where(ok, l, 1.0)
                new = ~known
                s.remember(prow[new], slot[new], np.where(seen_dirty[new], DIRTY, CLEAN))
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
