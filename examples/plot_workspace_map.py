"""
A map of manipulability over the workspace
==========================================

For the planar 3R arm of the paper's section 5 the map holds, at each point of
a grid, the best w over the self-motion of that point (every end angle, both
elbow branches, by closed-form inverse kinematics). Where the map is bright
the arm can move its end point well in every direction with some posture.
"""

import redundancy as rd
from redundancy.analysis.workspace import workspace_map
from redundancy.plotting.maps import plot_workspace

arm = rd.get_model("yoshikawa-fig3")
m = workspace_map(arm, resolution=60)
print(
    f"reachable fraction of the grid: {m.reachable_fraction:.3f}, average best w: {m.average:.4f}"
)
fig = plot_workspace(m)
