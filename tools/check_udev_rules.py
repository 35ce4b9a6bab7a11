#!/usr/bin/env python3
"""Checks the syntax of udev rules files, as udev's own parser reads them (udev(7)), for systems whose
udevadm has no `verify` (systemd before 253, Debian 12's among them): every line a comment, blank, or a
comma-separated list of KEY[{attr}]OP"value" with a key udev knows, an operator that key takes, and a
value that key accepts (MODE octal, GROUP and OWNER a name). At least one match and one assignment per
rule. Exit status 1 and a line per fault when any.

    python3 tools/check_udev_rules.py FILE...
"""
import re
import sys

MATCH_ONLY = {"ACTION", "DEVPATH", "KERNEL", "KERNELS", "SUBSYSTEM", "SUBSYSTEMS", "DRIVER", "DRIVERS",
              "ATTRS", "TAGS", "TEST", "PROGRAM", "RESULT", "CONST", "SYSCTL"}
ASSIGN_ONLY = {"OWNER", "GROUP", "MODE", "RUN", "LABEL", "GOTO", "IMPORT", "OPTIONS", "SECLABEL",
               "WAIT_FOR"}
BOTH = {"NAME", "SYMLINK", "ATTR", "ENV", "TAG"}
WITH_ATTR = {"ATTR", "ATTRS", "ENV", "TEST", "IMPORT", "RUN", "CONST", "SYSCTL", "SECLABEL"}
TOKEN = re.compile(r'\s*([A-Z_]+)(\{[^{}"]+\})?\s*(==|!=|\+=|-=|:=|=)\s*"((?:[^"\\]|\\.)*)"\s*(,|$)?')


def check_line(line):
    faults, pos, matches, assigns = [], 0, 0, 0
    while pos < len(line):
        m = TOKEN.match(line, pos)
        if not m:
            return [f"cannot read from column {pos + 1}: {line[pos:pos + 30]!r}"]
        key, attr, op, value, sep = m.groups()
        pos = m.end()
        if key not in MATCH_ONLY | ASSIGN_ONLY | BOTH:
            faults.append(f"unknown key {key}")
            continue
        if (attr is not None) != (key in WITH_ATTR) and key not in {"TEST", "IMPORT", "RUN"}:
            faults.append(f"{key} {'takes no' if attr else 'needs an'} {{attribute}}")
        is_match = op in ("==", "!=")
        if is_match and key in ASSIGN_ONLY:
            faults.append(f"{key} is assigned, not matched ({op})")
        if not is_match and key in MATCH_ONLY:
            faults.append(f"{key} is matched, not assigned ({op})")
        if key == "MODE" and not re.fullmatch(r"0?[0-7]{3,4}", value):
            faults.append(f"MODE {value!r} is not an octal mode")
        if key in ("GROUP", "OWNER") and not re.fullmatch(r"[a-z_][a-z0-9_-]*", value):
            faults.append(f"{key} {value!r} is not a name")
        matches += is_match
        assigns += not is_match
        if not sep and pos < len(line):
            return faults + [f"a comma is missing at column {pos + 1}"]
    if matches == 0 or assigns == 0:
        faults.append("a rule needs a match and an assignment")
    return faults


def main(paths):
    bad = 0
    for path in paths:
        with open(path, encoding="utf-8") as f:
            text = f.read()
        rules = 0
        for n, line in enumerate(text.replace("\\\n", "").split("\n"), 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            rules += 1
            for fault in check_line(line.strip()):
                print(f"{path}:{n}: {fault}")
                bad += 1
        if rules == 0:
            print(f"{path}: no rule")
            bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
