"""Which reading of the paper reproduces its Table 1 and Figure 8?

The paper (section 4.2) reports "number of steps" of A* for three entering costs G
(uniform, empirical, its formula) but states neither its heuristic, nor how it breaks
ties, nor what a "step" is. This module runs Table 1 and Figure 8 under a small, named
set of :class:`Reading` s, each an exact, documented variant of the search or of what is
counted, and says for each whether the paper's two claims hold:

- Table 1's order: the formula takes fewer steps than uniform G, which takes fewer than
  the empirical G (76 < 106 < 191 in the paper);
- Figure 8's crossover: the formula takes more steps than the empirical G at 10 x 10 and
  12 x 12 and fewer from 14 x 14 on.

It then repeats both verdicts on seeded, jittered variants of the product box (wall
thickness, gap height, start and goal cells) to say how robust each one is.

Build, then solve: :func:`method_fields` builds the three cost fields of a scene at one
size, :func:`search` runs one reading on one field, :func:`run_study` puts them
together, and :func:`write_study` writes the tables and figures.

The search (:func:`search`) is its own implementation, not ``app.planning.search.astar``: it
carries every variant as a plain argument. Its ``exact`` reading reproduces
``app.planning.search.astar`` (expansions, path, cost) exactly; the tests hold it to that.

Rooms: :mod:`.readings` (the catalogue), :mod:`.search` (the variant A*), :mod:`.fields`
(cost fields), :mod:`.boxes` (jittered boxes), :mod:`.study` and :mod:`.report`.
"""

from app.paper.readings.boxes import (
    JITTER_RANGES,
    SHIPPED_LAYOUT,
    _endpoint_ranges,
    box_scene,
    jittered_scenes,
)
from app.paper.readings.fields import method_fields, obstacle_masks
from app.paper.readings.readings import _TIES, EXACT, READINGS, Reading, reading_by_name
from app.paper.readings.report import sweep_summary, write_study
from app.paper.readings.search import _min_cost, _prepare, _run, heuristic_params, search
from app.paper.readings.study import (
    combinations,
    figure8_agreement,
    run_study,
    table1_factor,
    table1_order,
)

__all__ = [
    "EXACT",
    "JITTER_RANGES",
    "READINGS",
    "Reading",
    "SHIPPED_LAYOUT",
    "_TIES",
    "_endpoint_ranges",
    "_min_cost",
    "_prepare",
    "_run",
    "box_scene",
    "combinations",
    "figure8_agreement",
    "heuristic_params",
    "jittered_scenes",
    "method_fields",
    "obstacle_masks",
    "reading_by_name",
    "run_study",
    "search",
    "sweep_summary",
    "table1_factor",
    "table1_order",
    "write_study",
]
