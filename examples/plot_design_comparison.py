"""
Comparing arm designs by their workspace-averaged w
===================================================

Which link lengths give a planar 3R arm the best manipulability over its
workspace? :func:`~redundancy.analysis.design.compare_designs` builds a map of
the best w for each variant on one common grid and ranks the variants by its
average. w of a planar position task has units of m², so longer arms score
higher; the table's w / L² compares shapes. The command-line form is
``redundancy design --grid "l0=0.7;l1=0.4:0.8:3;l2=0.6:1.0:3;l3=0.2"``.
"""

from redundancy.analysis.design import compare_designs, parse_grid
from redundancy.plotting.maps import plot_designs

designs = compare_designs(parse_grid("l0=0.7;l1=0.4:0.8:3;l2=0.6:1.0:3;l3=0.2"), resolution=30)
print(designs.table())
fig = plot_designs(designs)
