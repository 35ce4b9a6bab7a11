"""An ELAN document read by pympi (pympi-ling, an independent EAF reader), printed as one JSON object:
the linked media (each descriptor's attributes as ELAN stores them) and every tier's annotations as
[begin ms, end ms, value]. The tests compare the program's EAF export with what this reader sees.

    python3 tools/eaf_read.py FILE.eaf
"""

import json
import sys

import pympi


def main(path):
    eaf = pympi.Elan.Eaf(path)
    tiers = {}
    for name in eaf.get_tier_names():
        tiers[name] = [list(a[:3]) for a in eaf.get_annotation_data_for_tier(name)]
    print(
        json.dumps(
            {
                "media": eaf.get_linked_files(),
                "tiers": tiers,
                "header": eaf.header,
            }
        )
    )


if __name__ == "__main__":
    main(sys.argv[1])
