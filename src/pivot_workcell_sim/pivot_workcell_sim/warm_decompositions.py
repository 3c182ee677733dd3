"""Fill the decomposition cache for a parts library ahead of the first spawn:
``python -m pivot_workcell_sim.warm_decompositions PARTS_DIR``."""

import sys

from .convex_decomposition import warm_cache


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m pivot_workcell_sim.warm_decompositions PARTS_DIR',
              file=sys.stderr)
        return 2
    for summary in warm_cache(argv[0]):
        print(summary)
    return 0


if __name__ == '__main__':
    sys.exit(main())
