"""Our A* vs pyastar2d, skimage MCP, scipy csgraph and networkx (see app/tools/bench.py).

    python benchmarks/bench_astar.py [--sizes 20 100 500 1000] [--repeats 7] [--json out.json]

Same as ``narrowspace bench``. Peers that are not installed are skipped with a note
(``pip install -e .[bench]``).
"""

from __future__ import annotations

import sys

from app.tools.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
