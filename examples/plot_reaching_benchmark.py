"""
The reaching benchmark on 200 trials
====================================

Haviland and Corke's reaching experiment ("A purely-reactive
manipulability-maximising motion controller", 2020): the Panda reaches from a
random start to a random goal pose with the 6-D task; a trial *arrives*, *fails*
(a joint reaches its limit) or *misses* (neither within 101 steps). ``rrmc`` is
the pseudo-inverse servo :math:`\\dot q = J^+ \\nu`, ``park`` adds the gradient
of w in the null space (4.8), and ``qp-manipulability`` is this project's
quadratic-program law. The command-line form is
``redundancy benchmark reaching --trials 200``; the guide's benchmark page has
the 2,000-trial run.
"""

import numpy as np
from matplotlib.figure import Figure

from redundancy.reaching import reaching_benchmark

result = reaching_benchmark("panda", trials=200, seed=0)
print(result.table())
print(f"trials in which every controller arrived: {int(result.all_arrived.sum())}")

# %%
# Outcomes and w per controller
# -----------------------------
# Left: the share of trials per outcome. Right: the mean w of each trial in
# which every controller arrived (w is averaged along the trial's steps).

names = list(result.controllers)
fig = Figure(figsize=(9.0, 3.8), layout="constrained")
ax_out, ax_w = fig.subplots(1, 2)
bottom = np.zeros(len(names))
for outcome, color in (("arrived", "tab:green"), ("failed", "tab:red"), ("missed", "0.6")):
    share = np.array([100 * getattr(result.controllers[n], outcome) for n in names])
    ax_out.bar(names, share, bottom=bottom, color=color, label=outcome)
    bottom += share
ax_out.set_ylabel("trials [%]")
ax_out.legend(fontsize=8, loc="lower right")
ax_out.set_title(f"{len(result.all_arrived)} trials, seed {result.seed}", fontsize=10)

mean_w = []
for n in names:
    w, steps = result.w[n], result.steps[n]
    per_trial = [np.nanmean(w[i, : steps[i] + 1]) for i in np.flatnonzero(result.all_arrived)]
    mean_w.append(per_trial)
ax_w.boxplot(mean_w, tick_labels=names)
ax_w.set_ylabel("mean w along the trial")
ax_w.set_title("trials in which every controller arrived", fontsize=10)
