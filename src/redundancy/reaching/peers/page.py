"""The docs page of the peer benchmark, written from committed ``--json`` results.

``python -m redundancy.reaching.peers.page RESULT.json ... > docs/guide/peers.md``
(each RESULT the output of ``redundancy benchmark reaching --peers ... --json``); the
test suite checks that the committed page is this function of the committed results.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["render"]

HEAD = """# Against mink, pink and PlaCo

mink, pink and PlaCo are the differential-IK libraries users pick. None publishes a
reaching benchmark or a time per step, so `redundancy benchmark reaching --peers` runs
them on the protocol's own trials ([the reaching benchmark](reaching.md)) beside the
project's laws, each set up as its own example does. Install them with the `peers`
extra. PlaCo pins `pin==3.8.0`, which conflicts with the Pinocchio of the `test` extra,
so give the peers an environment of their own:

```bash
python -m venv peers-env && peers-env/bin/pip install "redundancy[peers]"
peers-env/bin/redundancy benchmark reaching --controllers qp-manipulability,qp-lookahead \\
    --peers mink,pink,placo --json > panda.json
```

A peer that is not installed is skipped with a one-line note; an unknown name lists the
known ones. The other arms run the same way, e.g. `--robot ur5` and `--robot iiwa14`
below. Each peer is set up as its own example of that arm where it has one (mink's
`arm_ur5e.py` and `arm_iiwa.py`, pink's `arm_ur5.py`), else as its Panda example; the
setups are listed per robot at the end of the page.

## How a peer runs the protocol

- **Same model.** Before any trial, the peer's FK of its end frame must equal the
  project's tool pose at 10 random q to 1e-9, or the run stops with one
  `redundancy: error:` line naming the frame and the difference. mink runs the project's
  own MJCF of the same model (`redundancy.physics.model.mujoco_xml`) with a site at the
  tool frame. pink and PlaCo run example-robot-data's URDF where it has the arm: the
  Panda with the fingers locked (frame `panda_hand`, the flange turned −π/4 about z, the
  protocol's end frame) and the UR5 (`ur5_robot.urdf`, frame `tool0`, read in the file's
  `base` frame: UR's base coordinates, in which the catalog's DH model is written).
  example-robot-data has no iiwa, so for the `iiwa14` they run the project's own model
  written as URDF (`redundancy.reaching.peers.arms.urdf_text`), as mink runs its MJCF.
  Every peer runs the project's joint limits (the UR5 file limits its elbow to ±π where
  the catalog's UR5 has ±2π; the Panda file's limits are the project's).
- **Same servo.** Each step sets the peer's frame-task target so that, with task gain 1,
  it commands the protocol's ν: T_e·exp(dt·V) with V the body twist [Rᵀv; Rᵀω] for mink
  and pink (their errors are in the frame's own frame), and [p_e + dt·v, exp(dt·ω)·R_e]
  for PlaCo (its errors are in the world). With only its frame task, a peer's step is
  then rrmc's J⁺ν up to the peer's own regularization, which `tests/test_peers.py`
  checks (1e-3 relative).
- **Same rules.** The peer returns q̇ and `redundancy.control.reach.reach` steps it as it
  steps every law: Euler, clamp, arrival, failure (a peer that raises or finds no
  solution fails the trial) and `--limit-check`.
- **Its time** is its own whole step: its FK (configuration update), the target and its
  solve, timed in the same process as the laws. The laws' time is their whole step in
  the compiled loop. The "planning" column of a peer is setting its posture target from
  the trial's start.

Under each table, one line per project's law in that run (the best first: the fewest
failures, then the most arrivals, then the highest mean w) says whether it leads every
peer on the issue's four counts (arrivals, no joint-limit failures, mean w on the trials
all arrived in, a step 20× faster than mink and pink); a **no** is a count it does not
lead, and the table shows by how much.

## The two-hand protocol on TIAGo dual

`redundancy benchmark reaching --robot tiago_dual` runs the protocol on both hands of
TIAGo dual at once (`redundancy.reaching.two_hands`; the model is the catalog's
`tiago_dual`, example-robot-data's `tiago_dual.urdf`: the torso lift and both 7-joint
arms, 15 joints, one tree). Each trial draws a start and a goal configuration as above
over all 15 joints (the torso included; the mobile base is not a joint of the model);
the goal poses of both hands (`arm_left_tool_link`, `arm_right_tool_link`) are the FK of
the goal configuration; each hand gets the single-arm servo's command ν_h; the trial
arrives when both hands are within the threshold and fails when any joint reaches its
limit. w is sqrt(det(J Jᵀ)) of both hands' stacked 12 × 15 Jacobian. The project's laws
are compositions of the tasks package, one `IKSolver` QP per step:

- `tasks-two-hands`: a `FrameTask` per hand (full pose, weight 1, gain 1) whose target
  [p_h + dt·v_h, exp(dt·ω_h)·R_h] commands the hand's ν_h (its error is in world axes),
  a `DampingTask(1e-3)`, `JointPositionLimit` velocity dampers and the model's
  `VelocityLimit`;
- `tasks-two-hands-manipulability`: the same with a `ManipulabilityTask` of both hands'
  stack (log w, weight 1e-3), which climbs w with what the frame tasks leave free.

mink and pink run their Panda examples' setups with a frame task per hand (neither has
a TIAGo example of differential IK), their targets T_h·exp(dt·V_h); the FK of both hands
is checked equal to the project's at 10 random q (1e-9) before any trial. mink's MuJoCo
model is the project's tree written as kinematic MJCF (`mujoco_xml(robot,
sites=hands, kinematic=True)`, the writer `benchmarks/tasks_step.py` uses too); pink's
is example-robot-data's URDF with the joints the model does not move locked. PlaCo runs
its arm example's setup with a frame task per hand (its velocity limits off, as in the
example) on example-robot-data's URDF with the project's limits and the other joints
masked. It pins its own Pinocchio (`pin==3.8.0`), under which pink's outcomes move a
little (seed 0: 97.40% arrived against 97.45%), so the tables below are the `test`
environment's runs of mink and pink, and PlaCo's runs in its own environment (the same
command with `--peers mink,pink,placo`, 2,000 trials of seeds 0 and 1, kept in
`data/placo-tiago_dual-seed0.json` and `-seed1.json`) are summed up here. PlaCo arrived
in 62.15% and 63.5% and failed in 37.85% and 36.5% (with its velocity limits off its
steps are large: the first of seed 0's first trial drives the torso lift at 0.73 m/s,
ten times its limit). But on the trials all arrived in (1195 and 1230) its
mean w was higher than tasks-two-hands' (0.0085 against 0.0081 and 0.0080; paired over
the trials both arrived in, tasks-two-hands' is lower by 0.00043 and 0.00047, standard
error 0.00004): against PlaCo that law does not lead on mean w. PlaCo's step
took 25-29 µs there (wall clock, under the load described below: 3.8-5.1× the laws').
tasks-two-hands-manipulability does lead it: on the
same trials its mean w was 0.0117 (both seeds), and paired with PlaCo over the trials
both arrived in (1242 and 1270; its own run with `--controllers
tasks-two-hands-manipulability --peers placo` in PlaCo's environment, kept in
`data/placo-manipulability-tiago_dual-seed0.json` and `-seed1.json`) its mean w is
higher by 0.0032 on both seeds (+0.00319 and +0.00321, standard errors 0.00007 and
0.00006), where it arrived in 98.25% and 97.6% with no joint-limit failure.

Every law's time per step here is its own step: for the project's laws one compiled
call that sets both hands' targets, checks them and solves the QP
(`IKSolver.solve_twists`); for the peers their whole step (their FK, the targets and
their solve). The timer is the same wall clock around `law.step` for both.

The committed runs below were measured on a shared two-core machine, two runs at a time
beside other work (a load average of about 3-4). In them the wall clock gives
tasks-two-hands' step 29-45× mink's and 25-32× pink's, and tasks-two-hands-manipulability's
24-48× mink's and 26× pink's; mink's wall-clock step swung from 161 to 327 µs between the
seeds. The wall clock charges a long Python step for the time it waited for a core far
more often than a 5 µs compiled one, so these ratios flatter the project. `python -m
benchmarks.two_hands_step` times the same steps on the same states in thread CPU time,
which a busy machine inflates much less, and is the speed claim (the `two_hands_vs_mink`,
`two_hands_vs_pink`, `two_hands_manipulability_vs_mink` and `_vs_pink` ratios of `python -m
benchmarks`). The outcomes and w do not depend on the load.

Two changes made the steps faster than in the last committed runs, and neither changed an
outcome or a step count on any trial of either seed (mean w agrees to 1e-13):

- **The QP starts where the last step ended.** The compiled step's box QP starts from the
  active sets of the law's previous step, and is solved on its final sets (the same answer
  as from a cold start whenever it ends on the same sets); `IKSolver.solve_twists` passes
  fewer arrays and binds the tasks' target views only after a target was set.
- **The gradient of log w of both hands' 12 × 15 stack is O(n m):**
  `redundancy.kinematics.tree_kernels.stack_w_gradient_woodbury` (its docstring has the
  derivation).
  - The two arms share only the torso lift, so G = J Jᵀ = D + V Vᵀ, with D two 6 × 6
    blocks and V the torso's column.
  - Each block is factored as L diag(e) Lᵀ, with its solve held in registers; det G and
    G⁻¹ J follow from Woodbury's identity.
  - d log w/dq_i = Σ_f (ω_i · S^f_i + Jv^f_i · P^f_i), where S and P are one suffix sum and
    one prefix sum along each hand's path.
  - Alone (`python -m benchmarks.stack_gradient`, over the 266 states of
    `benchmarks/two_hands_step.py`, at a load average near 2) it takes 0.76 µs, against
    the branched kernel's 1.24 µs that it replaced, one 12 × 12 factor's 1.75 µs and the
    dense kernel's 1.84 µs.

With both, in thread time (`python -m benchmarks.two_hands_step`, three runs on a quiet
machine, load average 0.4): tasks-two-hands 3.8 µs, 32.8-33.7× mink's step (124-128 µs)
and 37.4-38.1× pink's (142-143 µs); tasks-two-hands-manipulability 4.7-4.9 µs,
26.1-26.2× mink's and 29.0-30.0× pink's. (Three runs under a load of 0.3-1.4 gave
22.4-28.4× and 22.0-32.9× for the manipulability law; before these changes, at a quiet
moment, it measured 6.66 µs, 16.9× mink and 18.4× pink.)

So on TIAGo dual one law, tasks-two-hands-manipulability, leads every peer on all four
counts on both seeds: it arrives in more trials than each (98.25% and 97.6%), has no
joint-limit failure, has a higher mean w on the trials all arrived in (against PlaCo
paired, above), and its step is over 20× faster than mink's and pink's.
"""


def _pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _us(x: float) -> str:
    return "—" if not math.isfinite(x) else f"{1e6 * x:.0f} µs"


def _table(res: dict[str, Any]) -> list[str]:
    ctrl = res["controllers"]
    peers = set(res.get("peers") or {})
    best = res["best"]
    ref = ctrl[best]["step_time"] if best in ctrl else math.nan
    lines = [
        "| | arrived | failed (joint limit) | missed | mean w | time per step | × best law's |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in ctrl.items():
        ratio = s["step_time"] / ref if math.isfinite(ref) and ref > 0 else math.nan
        label = f"{name} (peer)" if name in peers else name
        lines.append(f"| {label} | {_pct(s['arrived'])} | {_pct(s['failed'])} | "
                     f"{_pct(s['missed'])} | {s['mean_w']:.4f} | {_us(s['step_time'])} | "
                     f"{ratio:.0f}× |")  # fmt: skip
    return lines


ORDER = ("panda", "ur5", "iiwa14", "tiago_dual")  # the robots' sections in this order, then others


def _order(res: dict[str, Any]) -> tuple[int, str, int]:
    r = str(res["robot"])
    return (ORDER.index(r) if r in ORDER else len(ORDER), r, int(res["seed"]))


def _claims(res: dict[str, Any]) -> str:
    """The issue's four counts of each of the project's laws in the run against the peers,
    each held or not: one line per law, the best law (``res["best"]``) first."""
    ctrl, peers, best = res["controllers"], list(res.get("peers") or {}), res["best"]
    if best not in ctrl or not peers:
        return ""
    slow = [p for p in peers if p in ("mink", "pink")]
    ours = [best, *(n for n in ctrl if n not in peers and n != best)]

    def mark(ok: bool) -> str:
        return "yes" if ok else "**no**"

    lines = []
    for name in ours:
        b = ctrl[name]
        arr = mark(all(b["arrived"] > ctrl[p]["arrived"] for p in peers))
        fail = mark(b["failed"] == 0.0)
        w = mark(all(b["mean_w"] > ctrl[p]["mean_w"] for p in peers))
        fast = mark(all(ctrl[p]["step_time"] >= 20 * b["step_time"] for p in slow))
        who = f"The best law ({name})" if name == best else f"{name}"
        lines.append(f"- {who} against the peers: arrives in more trials than every peer: "
                     f"{arr}; no joint-limit failures: {fail}; higher mean w than every peer: "
                     f"{w}; a step at least 20× faster than "
                     f"{' and '.join(slow) or 'mink and pink'}: {fast}.")  # fmt: skip
    return "\n".join(lines)


def render(results: Sequence[dict[str, Any]]) -> str:
    """The page (Markdown) from benchmark results (the ``--json`` objects), the robots in
    the order of :data:`ORDER`, each robot's seeds in order."""
    results = sorted(results, key=_order)
    out = [HEAD]
    for res in results:
        peers = res.get("peers") or {}
        out += [
            f"## {res['robot']}: {res['trials']} trials of seed {res['seed']}",
            "",
            f"Limit check `{res['limit_check']}`; mean w over the {res['all_arrived_trials']} "
            "trials in which every controller arrived. Made by:",
            "",
            "```bash",
            f"redundancy benchmark reaching --robot {res['robot']} --trials {res['trials']} "
            f"--seed {res['seed']} --controllers "
            + ",".join(n for n in res["controllers"] if n not in peers)
            + " --peers " + ",".join(peers) + " --json",
            "```",
            "",
            *_table(res),
            "",
        ]  # fmt: skip
        claims = _claims(res)
        if claims:
            out.append(claims)
        for p in (res.get("paired_peers") or {}).values():
            out.append(f"- {p['best']} against {p['reference']}, paired over the "
                       f"{p['trials_both_arrived']} trials both arrived in: mean w "
                       f"{p['mean_w_difference']:+.4f} (standard error {p['standard_error']:.4f}); "
                       f"only {p['best']} arrived in {p['only_best_arrived']}, only "
                       f"{p['reference']} in {p['only_reference_arrived']}.")  # fmt: skip
        out.append("")
    if results:
        out += ["## The peers' setups", ""]
    seen: set[str] = set()
    for res in results:  # each robot's setups once, from its first seed
        if res["robot"] in seen:
            continue
        seen.add(res["robot"])
        for name, d in (res.get("peers") or {}).items():
            out += [f"### {res['robot']}: {name} {d['version']}", "",
                    f"- **From:** {d['source']}", f"- **Frame:** `{d['frame']}`",
                    f"- **Setup:** {d['setup']}",
                    f"- **Where it departs from the example, and why:** {d['departures']}",
                    ""]  # fmt: skip
    return "\n".join(out).rstrip() + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    paths = list(sys.argv[1:] if argv is None else argv)
    results = [json.loads(Path(p).read_text()) for p in paths]
    sys.stdout.write(render(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
