"""The formulas of the dirty-cups model, each written once (docs: ../shared/notes/model.md).

Every function here works on NumPy arrays as well as on scalars, so the vectorised
generative model (`planning.pomdp`), the exact solver, the heuristics, perception and
the console all call the same code.

Reading of the paper (model.md): the printed signs of the probability formulas are
wrong; the project uses p = exp(theta_1 * r + theta_2) with the published (negative)
theta_1, clipped to [0, 1], and the clean-cup formula gives P(seen CLEAN | clean).
"""

from __future__ import annotations

import functools

import numpy as np

from planning.actions import Action, FINISH
from planning.world import ModelParams, WorldModel


# ---- occlusion ------------------------------------------------------------------------


def occlusion_ratio(tot, tou):
    """Occlusion ratio from the mask perimeter TOT and the touching edge TOU (section 3.4).

    0 when TOU == 0; 1 when TOT - TOU < TOU (almost fully occluded); else TOU / (TOT - TOU).
    """
    tot = np.asarray(tot, dtype=float)
    tou = np.asarray(tou, dtype=float)
    free = tot - tou
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(tou <= 0, 0.0, np.where(free < tou, 1.0, tou / np.where(free > 0, free, 1.0)))
    return float(r) if r.ndim == 0 else r


def setting_table(obj, inheritance: bool):
    """An object's occlusion settings as tables: (members, direct[m], inherited[m, m]) with
    `members` = `obj.setting_members(inheritance)`, direct[j] the TOU of member j when it is
    present (0 for a member that is only an inherited occluder) and inherited[j, c] the TOU
    member c adds when it is present and member j is gone (all 0 without inheritance)."""
    members = obj.setting_members(inheritance)
    pos = {a: j for j, a in enumerate(members)}
    m = len(members)
    direct = np.zeros(m)
    inherited = np.zeros((m, m))
    for a, t in obj.occluders.items():
        direct[pos[a]] = t
    if inheritance:
        for a, by in obj.inherited.items():
            for c, t in by.items():
                inherited[pos[a], pos[c]] = t
    return members, direct, inherited


def setting_tou(direct, inherited, masks):
    """TOU of an object in the occlusion settings `masks` (bit j: member j present, on the
    table and not lifted), the one implementation of the setting's touching edge: the TOU of
    its occluders present, plus, with occlusion inheritance, for every occluder A that is gone
    the TOU inherited by the objects present that hid A (`setting_table`). Without inheritance
    (inherited all 0) this is the paper's sum over the occluders present."""
    masks = np.asarray(masks, dtype=np.int64)
    m = len(direct)
    bits = ((masks[..., None] >> np.arange(m)) & 1).astype(float)
    tou = (bits * direct).sum(-1)
    if m and np.any(inherited):
        tou = tou + (((1.0 - bits) @ inherited) * bits).sum(-1)
    return tou


def _setting_mask(members, setting) -> int:
    return sum(1 << j for j, a in enumerate(members) if a in setting)


def _exp_prob(theta: tuple[float, float], r):
    p = np.clip(np.exp(theta[0] * np.asarray(r, dtype=float) + theta[1]), 0.0, 1.0)
    return float(p) if p.ndim == 0 else p


def grasp_prior(r, params: ModelParams):
    """p_succ_prior(r) = exp(theta_G1 r + theta_G2): 0.917 at r = 0, 0.371 at r = 1."""
    return _exp_prob(params.theta_grasp, r)


def p_seen_dirty_given_dirty(r, params: ModelParams):
    """P(o = DIRTY | dirty, r) = exp(theta_D1 r + theta_D2): 0.917 at r = 0, 0.375 at r = 1."""
    return _exp_prob(params.theta_dirty, r)


def p_seen_clean_given_clean(r, params: ModelParams):
    """P(o = CLEAN | clean, r) = exp(theta_C1 r + theta_C2): 1.0 at r = 0, 0.824 at r = 1."""
    return _exp_prob(params.theta_clean, r)


def p_seen_dirty(dirty, r, params: ModelParams):
    """P(o = DIRTY | dirtiness, r) for either truth (dirty: bool or bool array)."""
    dirty = np.asarray(dirty, dtype=bool)
    p = np.where(dirty, p_seen_dirty_given_dirty(r, params), 1.0 - p_seen_clean_given_clean(r, params))
    return float(p) if p.ndim == 0 else p


def grasp_success_prob(prior, n_succ, n_fail, n_prior: float):
    """Mean of Beta(prior n_prior + n_succ, (1 - prior) n_prior + n_fail) (eq. grasp_success_prob)."""
    prior = np.asarray(prior, dtype=float)
    n_succ = np.asarray(n_succ, dtype=float)
    n_fail = np.asarray(n_fail, dtype=float)
    p = (prior * n_prior + n_succ) / (n_prior + n_succ + n_fail)
    return float(p) if p.ndim == 0 else p


# ---- queries on a world model -----------------------------------------------------------


def ratio_of(world: WorldModel, object_id: str, setting=None) -> float:
    """Occlusion ratio of an object in an occlusion setting (default: its setting now)."""
    obj = world.object(object_id)
    if setting is None:
        setting = world.present_occluders(object_id)
    members, direct, inherited = setting_table(obj, world.params.occlusion_inheritance)
    tou = float(setting_tou(direct, inherited, _setting_mask(members, setting)))
    return occlusion_ratio(obj.perimeter, tou)


def grasp_probability(world: WorldModel, object_id: str, history: bool = True) -> float:
    """P(grasp succeeds) for an object now; `history=False` ignores its grasp counts."""
    obj = world.object(object_id)
    prior = grasp_prior(ratio_of(world, object_id), world.params)
    ns, nf = (obj.grasp_success, obj.grasp_failure) if history else (0, 0)
    return grasp_success_prob(prior, ns, nf, world.params.n_prior)


@functools.lru_cache(maxsize=4096)
def _memory_factors(perimeter, tou, seen_dirty: bool, params: ModelParams):
    """(log P(symbol | dirty), log P(symbol | clean)) of one remembered symbol (cached: the
    planner's belief recomputes them every step for the same memories)."""
    return _ratio_factors(occlusion_ratio(perimeter, tou), seen_dirty, params)


@functools.lru_cache(maxsize=4096)
def _ratio_factors(r: float, seen_dirty: bool, params: ModelParams):
    """(log P(symbol | dirty), log P(symbol | clean)) of a symbol seen at occlusion ratio r."""
    pd = p_seen_dirty(True, r, params)
    pc = p_seen_dirty(False, r, params)
    return (np.log(max(pd if seen_dirty else 1.0 - pd, 1e-300)),
            np.log(max(pc if seen_dirty else 1.0 - pc, 1e-300)))


def dirty_probability(world: WorldModel) -> np.ndarray:
    """The current belief over dirtiness from the real history (eq. attribute_probability).

    Uniform prior; each remembered occlusion setting contributes one likelihood factor, at
    the ratio of that setting now, and so does each `evidence` entry (a setting that moved
    away), at the ratio it was seen at; an object that cannot be dirty (a toy,
    `ObjectModel.can_be_dirty`) has P(dirty) 0. Returns P(dirty) per object, in world order.
    """
    out = np.empty(len(world.objects))
    for i, obj in enumerate(world.objects):
        if not obj.can_be_dirty:
            out[i] = 0.0
            continue
        log_d = log_c = 0.0
        if obj.memory:
            members, direct, inherited = setting_table(obj, world.params.occlusion_inheritance)
        for entry in obj.memory:
            tou = float(setting_tou(direct, inherited, _setting_mask(members, entry.occluders)))
            f_d, f_c = _memory_factors(obj.perimeter, tou, entry.observed == "dirty", world.params)
            log_d += f_d
            log_c += f_c
        for ev in obj.evidence:
            f_d, f_c = _ratio_factors(ev.ratio, ev.observed == "dirty", world.params)
            log_d += f_d
            log_c += f_c
        m = max(log_d, log_c)
        out[i] = np.exp(log_d - m) / (np.exp(log_d - m) + np.exp(log_c - m))
    return out


def observed_objects(world: WorldModel, target: str) -> list[str]:
    """The k objects observed after an action on `target`: the nearest (by centroid) among the
    objects that `target` occludes and that are on the table, nearest first. Equal distances
    go to the object listed first in the world model (model.md), never to id spelling, so
    renaming objects cannot change the model (`CupsPOMDP` applies the same rule)."""
    t = np.asarray(world.object(target).centroid)
    cands = [(i, o) for i, o in enumerate(world.objects) if target in o.occluders and o.on_table and o.id != target]
    cands.sort(key=lambda io: (float(np.linalg.norm(np.asarray(io[1].centroid) - t)), io[0]))
    return [o.id for _, o in cands[: world.params.k]]


def legal_actions(world: WorldModel) -> list[Action]:
    """FINISH, then LIFT and WASH of every object on the table that is not known infeasible
    (`ObjectModel.infeasible`), in world order."""
    acts = [FINISH]
    for o in world.objects:
        if o.actionable:
            acts += [Action("LIFT", o.id), Action("WASH", o.id)]
    return acts


def current_observation(world: WorldModel, object_id: str) -> str | None:
    """What the robot last saw of an object, taking observations as accurate (the heuristics'
    view): the symbol remembered for its occlusion setting now; if that setting was never
    observed, the symbol of its least occluded remembered setting; None if never observed."""
    obj = world.object(object_id)
    now = obj.remembered(world.present_occluders(object_id))
    if now is not None:
        return now
    if not obj.memory:
        return None
    # equal ratios: the setting whose occluders come first in the world model (not by spelling)
    best = min(obj.memory, key=lambda e: (ratio_of(world, object_id, e.occluders),
                                          sorted(world.index(a) for a in e.occluders)))
    return best.observed


def observe(world: WorldModel, action: Action, observation) -> WorldModel:
    """The world model after a real (action, observation) in the model's terms: the target's
    location and grasp counts, and the observed symbols stored in the memory of the setting
    they were seen in (the target held up after a successful LIFT, gone after a WASH).
    Used by the simulated environment; the Drake loop gets its world model from perception."""
    from dataclasses import replace

    objs = {o.id: o for o in world.objects}
    if action.kind == "FINISH":
        return world.with_objects(world.objects, step=world.step + 1)
    t = objs[action.target]
    observed = observed_objects(world, action.target) if t.on_table else []
    ok = bool(observation.grasp) and t.on_table
    loc = "dishwasher" if (ok and action.kind == "WASH") else t.location
    objs[t.id] = replace(
        t, location=loc,
        grasp_success=t.grasp_success + (1 if ok else 0),
        grasp_failure=t.grasp_failure + (0 if ok or not t.on_table else 1),
    )
    after = world.with_objects(objs.values())
    lifted = action.target if (ok and action.kind == "LIFT") else None
    from planning.world import MemoryEntry

    for oid, sym in zip(observed, observation.symbols):
        if sym not in ("D", "C"):
            continue
        o = objs[oid]
        setting = after.present_occluders(oid, lifted=lifted)
        if o.remembered(setting) is None:
            entry = MemoryEntry(setting, "dirty" if sym == "D" else "clean")
            objs[oid] = replace(o, memory=o.memory + (entry,))
    return world.with_objects([objs[i] for i in world.ids], step=world.step + 1)
