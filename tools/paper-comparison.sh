#!/usr/bin/env bash
# The paper's study replayed on the simulated Kaspar: 16 sessions with the condition TD and 9 with ASD (as in
# the paper's section 6), each a whole headless session with simulated children, then `report` on the folder.
# Prints one line per replication: K, the ANOVA's F and p for the trial number, p for the group and the
# interaction, the trials per problem and the three readings of the final entropy.
#   tools/paper-comparison.sh [REPLICATIONS] [BINARY]
set -euo pipefail
reps=${1:-1}
bin=${2:-target/release/kaspar-teach}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
printf 'rep\tK\tF_trial\tp_trial\tp_group\tp_interaction\ttrials_per_problem\tfinal_entropy\tafter_update\tfirst_correct\n'
for rep in $(seq 1 "$reps"); do
    dir="$work/rep$rep"
    mkdir -p "$dir"
    for i in $(seq 1 25); do
        condition=TD
        [ "$i" -gt 16 ] && condition=ASD
        "$bin" headless --fast --seed $((rep * 1000 + i)) --condition "$condition" \
            --out "$dir/$condition-$i.ron" > /dev/null
    done
    "$bin" report "$dir" -o "$dir/report" > /dev/null
    python3 - "$dir/report/summary.json" "$rep" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
a = s.get("anova_entropy_by_trial")
f = lambda x: "-" if x is None else f"{x:.3g}"
cols = [sys.argv[2]]
cols += [str(a["trials"]), f(a["trial"]["f"]), f(a["trial"]["p"]), f(a["group"]["p"]), f((a["interaction"] or {}).get("p"))] if a else ["-"] * 5
tpp = s["trials_per_problem"]
cols.append(f"{tpp['mean']:.2f}±{tpp['sd']:.2f}")
for k in ["final_entropy", "final_entropy_after_update", "entropy_at_first_correct"]:
    cols.append(f"{s[k]['mean']:.2f}±{s[k]['sd']:.2f}")
print("\t".join(cols))
PY
done
