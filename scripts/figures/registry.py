"""The registry: every figure README.md and docs/ show between `<!-- fig:NAME -->` markers,
with the command that produces it, how its values are read from the command's JSON, and how
they are written (scripts/figures/engine.py says what each field means).

Kinds: "exact" figures come from seeded runs and reproduce bit for bit on the same code
(`python -m scripts.figures --verify NAME`); "timing" ones carry the date and the load they
were measured at (the reference numbers are the idle machine's: regenerate them on an idle
machine); "archived" ones are read from an experiment's stored results (hours of runs, made
by their `command`, kept in docs/).
"""

from __future__ import annotations

from scripts.figures.engine import Figure

STAMP = "{_date}, load {_load}"     # what a timing figure says about when it was measured


def _simulate(out: dict) -> dict:
    return {"mean": out["mean"], "ci_low": out["ci_low"], "ci_high": out["ci_high"],
            "plan_ms": out["plan_s_median"] * 1000, "runs": out["runs"]}


def _simulate_figure(planner: str, minutes: float) -> Figure:
    return Figure(
        name=f"simulate-eight-cups-{planner}",
        command=("dishbot", "simulate", "eight-cups", "--planner", planner, "--runs", "100", "--seed", "0", "--json"),
        read=_simulate, kind="exact", data=("planning/worlds/eight-cups.json",), minutes=minutes, varying=("plan_ms",),
        views={"": "{mean:.2f} [{ci_low:.2f}, {ci_high:.2f}]", "mean": "{mean:.2f}",
               "ci": "[{ci_low:.2f}, {ci_high:.2f}]", "plan": "{plan_ms:.1f} ms ({_date}, load {_load})"},
        note=f"`dishbot simulate eight-cups --planner {planner}`: mean total reward over 100 paired runs, "
             "bootstrap 95% CI")


def _perception(out: dict) -> dict:
    return {"frame_ms": out["frame_s_median"] * 1000, "cpu_ms": out["frame_cpu_s_median"] * 1000,
            "frames": out["frames"], "scenarios": out["scenarios"], "worlds": len(out["seeds"]),
            "count_pct": 100 * out["count_exact_fraction"], "relations_pct": 100 * out["relation_recall"],
            "precision_pct": 100 * out["relation_precision"], "dirt_pct": 100 * out["dirt_accuracy"]}


def _planner(out: dict) -> dict:
    by = out["by_workers"]
    return {"step_ms_2": by["2"]["online_step_s_median"] * 1000 if "2" in by else None,
            "step_ms_1": by["1"]["online_step_s_median"] * 1000, "first_plan_s": out["offline_init_s"],
            "heuristic_ms": out["heuristic_step_s_median"] * 1000}


def _optimality(out: dict) -> dict:
    gap = {p["horizon"]: p["mean_gap"] for p in out["per_horizon"]}
    return {"first_pct": 100 * out["first_action_optimal"], "gap2": gap[2], "gap3": gap[3], "gap4": gap[4],
            "plans": len(out["plans"]), "worlds": out["worlds"], "seeds": out["seeds"]}


def _loop(out: dict) -> dict:
    o = out["overall"]
    return {"median_ms": o["median_s"] * 1000, "p95_ms": o["p95_s"] * 1000, "max_ms": o["max_s"] * 1000,
            "decisions": o["n"], "episodes": o["episodes"], "first_ms": o["first"]["median_s"] * 1000,
            "later_ms": o["later"]["median_s"] * 1000, "rebuilt": o["later_rebuilt"], "later": o["later"]["n"]}


def _beliefs(out: dict) -> dict:
    values = {"beliefs": out["beliefs"], "solved": out["solved"], "seeds": out["seeds"],
              "certain": out["certain_beliefs"], "misses": len(out["misses"])}
    for name, p in out["planners"].items():
        key = name.replace("-", "_")
        values[key] = {"optimal_pct": 100 * p["optimal_share"], "mean_regret": p["mean_regret"],
                       "max_regret": p["max_regret"], "certain_max": p["certain_max_regret"],
                       "useless_lifts": p["uninformative_lifts"], "worse": p["worse_than_heuristic"],
                       # the heuristics give no values: "-" (text, so the record compares equal to itself)
                       "value_err": "-" if p["value_error_mean"] is None else f"{p['value_error_mean']:.3f}",
                       "shown_max": "-" if p["shown_error_max"] is None else f"{p['shown_error_max']:.3f}",
                       "ms": 1000 * p["decision_s_median"], "plans": p["plans"]}
    return values


_BELIEF_ROW = ("{{{p}[plans]}} | {{{p}[optimal_pct]:.2f}} % | {{{p}[mean_regret]:.4f}} | {{{p}[max_regret]:.3f}} | "
               "{{{p}[certain_max]:.3f}} | {{{p}[useless_lifts]}} | {{{p}[worse]}} | {{{p}[value_err]}} | "
               "{{{p}[shown_max]}} | {{{p}[ms]:.1f}} ms")


def _bench_sim(out: dict) -> dict:
    return {"wash_wall_s": out["wash_wall_s"], "realtime_factor": out["realtime_factor"]}


def _comparison(claims: list, name: str) -> dict:
    return next(c for claim in claims for c in claim["comparisons"] if c["comparison"] == name)


def _experiment_simulated(out: dict) -> dict:
    vs_h = _comparison(out["claims"], "pomdp T=3 - heuristic")
    vs_hh = _comparison(out["claims"], "pomdp T=3 - heuristic-history")
    t3_t2 = _comparison(out["claims"], "pomdp T=3 - pomdp T=2")
    return {"pomdp": vs_h["a"], "heuristic": vs_h["b"], "history": vs_hh["b"], "t3_t2": t3_t2["diff"],
            "runs": out["tasks"], "code": out["code"][0]}


def _robot(out: dict) -> dict:
    paper = out["thetas"]["paper"]["overall"]
    calib = next(c for c in out["theta_comparison"] if c["method"] == "pomdp")
    calib_overall = out["thetas"]["calibration"]["overall"]
    return {"pomdp": paper["pomdp"]["mean"], "simple": paper["simple"]["mean"], "diff": paper["diff"]["mean"],
            "diff_low": paper["diff"]["ci_low"], "diff_high": paper["diff"]["ci_high"],
            "wilcoxon_p": paper["wilcoxon"]["p_value"], "mann_whitney_p": paper["mann_whitney"]["p_value"],
            "paper_p": paper["paper_p_value"], "calibrated_diff": calib["diff"]["mean"],
            "calibrated_low": calib["diff"]["ci_low"], "calibrated_high": calib["diff"]["ci_high"],
            "calibrated_over_simple": calib_overall["diff"]["mean"], "code": out["code"][0]}


def _calibration(out: dict) -> dict:
    c = out["calibration"]
    held = sum(b["successes"] for b in c["grasp"]["bins"])
    tried = sum(b["n"] for b in c["grasp"]["bins"])
    return {"grasp_held": held, "grasp_tried": tried, "dirty_slope": c["dirty"]["theta"][0],
            "paper_slope": c["dirty"]["paper"][0], "clean_seen_dirty": sum(b["n"] - b["successes"] for b in c["clean"]["bins"])}


FIGURES: list[Figure] = [
    _simulate_figure("pomdp", 4),
    _simulate_figure("heuristic", 0.2),
    _simulate_figure("heuristic-history", 0.2),
    Figure(
        name="perception-bench",
        command=("dishbot", "bench", "perception", "--noise", "kinect", "--seeds", "5", "--json"),
        read=_perception, kind="timing", data=("scene/scenarios/*.yaml",), minutes=8,
        views={"": "{frame_ms:.0f} ms per frame ({cpu_ms:.0f} ms of CPU; " + STAMP + ")",
               "short": "{frame_ms:.0f} ms (" + STAMP + ")",
               "scope": "{scenarios} built-in scenes in {worlds} randomised worlds each",
               "accuracy": "counts the objects right in {count_pct:.1f} % of the frames, finds {relations_pct:.1f} % "
                           "of the occluder relations and reads {dirt_pct:.1f} % of the dirt patches in view"},
        note="`dishbot bench perception`: perception's accuracy and its time per frame under the Kinect model"),
    Figure(
        name="planner-bench",
        command=("dishbot", "bench", "planner", "--json"),
        read=_planner, kind="timing", minutes=3,
        views={"": "{step_ms_2:.0f} ms with two cores, {step_ms_1:.0f} ms with one (paper: 2.6 s), the first plan "
                   "{first_plan_s:.1f} s, a heuristic step {heuristic_ms:.1f} ms (" + STAMP + ")",
               "two": "{step_ms_2:.0f} ms with two cores (" + STAMP + "; target 25 ms)"},
        note="`dishbot bench planner`: the pomdp planner's online step on eight cups, T = 3, W = 3, 200 particles"),
    Figure(
        name="bench-loop",
        command=("dishbot", "bench", "loop", "--json"),
        read=_loop, kind="timing", data=("scene/scenarios/robot-*.yaml",), minutes=3,
        views={"": "median {median_ms:.0f} ms, 95th percentile {p95_ms:.0f} ms, at most {max_ms:.0f} ms over "
                   "{decisions} decisions of {episodes} Drake episodes (" + STAMP + ")",
               "short": "{median_ms:.0f} ms median, {p95_ms:.0f} ms p95 (" + STAMP + ")",
               "split": "the first plan of an episode {first_ms:.0f} ms, a later decision {later_ms:.0f} ms (the "
                        "graph shifted and improved; rebuilt {rebuilt} times in {later})"},
        note="`dishbot bench loop`: the pomdp planner's decision time in `dishbot run robot-1..4 --auto` (3 seeds each)"),
    Figure(
        name="bench-sim",
        command=("dishbot", "bench", "sim", "--json"),
        read=_bench_sim, kind="timing", minutes=2,
        views={"": "{wash_wall_s:.1f} s wall at {realtime_factor:.1f}x real time (" + STAMP + ")"},
        note="`dishbot bench sim`: a WASH of isolated-cup in the Drake world"),
    Figure(
        name="optimality",
        command=("dishbot", "bench", "optimality", "--json"),
        read=_optimality, kind="exact", minutes=6,
        views={"": "the planner's first action is optimal in {first_pct:.1f} % of plans, its graph's exact value on "
                   "average {gap2:.3f} / {gap3:.3f} / {gap4:.3f} below the optimum at T = 2 / 3 / 4"},
        note="`dishbot bench optimality`: the gap to the exact optimum on generated tiny worlds"),
    Figure(
        name="suite-time",
        command=("measure", "suite-time"),
        read=lambda out: {"minutes": out["minutes"], "tests": out["tests"]}, kind="timing",
        data=("test.sh", "scripts/bootstrap.sh", "pyproject.toml", "tests/conftest.py"), minutes=15,
        views={"": "{minutes:.1f} min for {tests} tests on this {_cores}-core machine from a fresh clone, set-up and "
                   "the first numba compile included (" + STAMP + ")"},
        note="a fresh clone's ./test.sh, from nothing (how the suite is run: its set-up and runner files)"),
    Figure(
        name="session-size",
        command=("measure", "session-size"),
        read=lambda out: {k: out[k] for k in ("mib", "chunks", "steps", "simulated_s", "camera_mb", "frames",
                                              "robot_log_mb", "samples", "kb_per_sample")},
        kind="timing", data=("scene/scenarios/robot-3.yaml",), minutes=1.5,
        views={"": "{steps} steps, {simulated_s} s simulated, POMDP: {mib} MiB in {chunks} chunks, of which the "
                   "camera images are {camera_mb} MB ({frames} annotated PNGs) and the robot log {robot_log_mb} MB "
                   "({samples} samples of `/tf` and `/joint_states`, about {kb_per_sample} KB per sample, "
                   "uncompressed; " + STAMP + ")"},
        note="what a recorded Drake session holds: `dishbot run robot-3 --auto --record FILE`"),
    Figure(
        name="bench-beliefs",
        command=("dishbot", "bench", "beliefs", "--planners", "pomdp,pomdp-paper,heuristic,heuristic-history",
                 "--json", "--brief"),
        source="docs/planner-beliefs.json", read=_beliefs, kind="archived", minutes=40,
        views={"": "the first action is optimal in {pomdp[optimal_pct]:.2f} % of {pomdp[plans]} plans (mean regret "
                   "{pomdp[mean_regret]:.4f}; the paper's algorithm {pomdp_paper[optimal_pct]:.1f} %, mean regret "
                   "{pomdp_paper[mean_regret]:.3f}; the heuristic {heuristic[optimal_pct]:.1f} %) on {beliefs} beliefs "
                   "the robot met in Drake episodes, each solved exactly",
               "scope": "{beliefs} beliefs ({solved} solved exactly, {certain} certain), {seeds} planner seeds",
               **{f"row-{n}": _BELIEF_ROW.format(p=n.replace("-", "_"))
                  for n in ("pomdp", "pomdp-paper", "heuristic", "heuristic-history")}},
        note="`dishbot bench beliefs`: the planners on the shipped corpus of beliefs the robot met, against the exact "
             "T = 3 optimum (its stored results: docs/planner-beliefs.json)"),
    Figure(
        name="experiment-simulated",
        command=("dishbot", "experiment", "simulated", "--configs", "all", "--runs", "100", "--horizons", "2,3,4,5",
                 "--reward-scenarios", "--history-study", "--workers", "2", "--out", "docs/experiments-simulated"),
        source="docs/experiments-simulated/results.json", read=_experiment_simulated, kind="archived", minutes=65,
        views={"": "POMDP T = 3 {pomdp[0]:.2f} [{pomdp[1]:.2f}, {pomdp[2]:.2f}] against {heuristic[0]:.2f} "
                   "[{heuristic[1]:.2f}, {heuristic[2]:.2f}] (heuristic) and {history[0]:.2f} [{history[1]:.2f}, "
                   "{history[2]:.2f}] (with grasp history)",
               "t3-t2": "{t3_t2[0]:+.2f} [{t3_t2[1]:.2f}, {t3_t2[2]:.2f}]",
               "runs": "{runs:,} runs"},
        note="section 4.1, the full default experiment (its stored results: docs/experiments-simulated/)"),
    Figure(
        name="experiment-robot",
        command=("dishbot", "experiment", "robot", "--runs", "20", "--params", "paper", "--params",
                 "docs/calibration/params.json", "--workers", "2", "--out", "docs/robot-experiment"),
        source="docs/robot-experiment/results.json", read=_robot, kind="archived", minutes=35,
        views={"": "POMDP {pomdp:.2f} against Simple {simple:.2f} with the paper's θ, paired difference "
                   "{diff:+.2f} [{diff_low:.2f}, {diff_high:.2f}] (Wilcoxon signed-rank p = {wilcoxon_p:.2g}; the "
                   "paper's unpaired Mann-Whitney p = {mann_whitney_p:.2f} here, {paper_p:.5f} in the paper)",
               "calibrated": "{calibrated_diff:+.2f} [{calibrated_low:.2f}, {calibrated_high:.2f}] against the "
                             "paper's θ on the same runs ({calibrated_over_simple:+.2f} over Simple)"},
        note="section 4.2 in the Drake world (its stored results: docs/robot-experiment/)"),
    Figure(
        name="calibration",
        command=("dishbot", "calibrate", "--trials", "200", "--workers", "2", "--out", "docs/calibration"),
        source="docs/calibration/results.json", read=_calibration, kind="archived", minutes=90,
        views={"": "grasp success does not depend on occlusion ({grasp_held} of {grasp_tried} held), seeing dirt "
                   "does (θ_D slope {dirty_slope:.2f} against the paper's {paper_slope}), a clean cup was seen dirty "
                   "{clean_seen_dirty} times"},
        note="section 4.2's parameter estimation (its stored results: docs/calibration/)"),
]
