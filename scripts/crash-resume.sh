#!/usr/bin/env bash
# Crash safety of `lasa-bench`: kill it with SIGKILL at random points KILLS times, resuming each
# time with --resume, then let it finish; the final per-demonstration scores and tables must
# equal those of an uninterrupted run, and no file may be torn (every JSON and CSV parses).
#
#   scripts/crash-resume.sh [OUT_DIR]     (KILLS=5 SEED=1 by default)
#
# Each kill comes after a random delay between 5 % and 30 % of the uninterrupted run's wall
# time, so some jobs finish between kills and others are cut mid-training or mid-write; the
# script fails if a run finished before its kill (fewer than KILLS crashes would be tested).
# Uses a small configuration (4 shapes × ODE and DMP × both protocols = 16 jobs, 200 Adam steps
# of a 1 × 16 field), so the whole check takes a few minutes on two cores.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/crash-resume}
KILLS=${KILLS:-5}
RANDOM=${SEED:-1}
# BIN=path/to/odemorph skips the build.
if [[ -z "${BIN:-}" ]]; then
    cargo build --release --quiet
    BIN=${CARGO_TARGET_DIR:-target}/release/odemorph
fi
ARGS=(lasa-bench --shapes Line,Sine,Worm,Spoon --methods ode,dmp
      --protocols reproduction,generalisation --iters 200 --layers 1 --width 16 --steps 4
      --threads 1)

# Every JSON and CSV file under $1 parses (temporary files of an interrupted write, named
# .NAME.PID.tmp, are never read and are listed separately).
check_files() {
    python3 - "$1" <<'PY'
import csv, json, pathlib, sys
root = pathlib.Path(sys.argv[1])
bad, n, tmp = [], 0, []
for p in sorted(root.rglob("*")):
    if not p.is_file():
        continue
    if p.name.startswith(".") and ".tmp" in p.name:
        tmp.append(p.name)
        continue
    try:
        if p.suffix == ".json":
            json.loads(p.read_text()); n += 1
        elif p.suffix == ".csv":
            rows = list(csv.reader(p.open(newline="")))
            assert rows and all(len(r) == len(rows[0]) for r in rows), "ragged"
            n += 1
    except Exception as e:
        bad.append(f"{p}: {e}")
print(f"  {n} JSON/CSV files parse; {len(bad)} torn; {len(tmp)} leftover temporary files")
if bad:
    print("\n".join(bad)); sys.exit(1)
PY
}

# per_demo.csv without the fit_seconds column, and table.md without its timing lines: the
# parts of a run that must not depend on when it was interrupted.
scores() {
    python3 - "$1" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1] + "/per_demo.csv", newline="")))
i = rows[0].index("fit_seconds")
for r in sorted(rows[1:]):
    print(",".join(r[:i] + r[i + 1:]))
for line in open(sys.argv[1] + "/table.md"):
    if "time" not in line.lower() and " s |" not in line:
        print(line, end="")
PY
}

rm -rf "$OUT"
echo "reference: uninterrupted run"
t0=$(date +%s%N)
"$BIN" "${ARGS[@]}" --out "$OUT/reference" > /dev/null 2>&1
ref_ms=$(( ($(date +%s%N) - t0) / 1000000 ))
echo "  ${ref_ms} ms"
check_files "$OUT/reference"

echo "killed run: $KILLS SIGKILLs at random points, resumed each time"
for k in $(seq 1 "$KILLS"); do
    "$BIN" "${ARGS[@]}" --resume --out "$OUT/killed" > /dev/null 2>&1 &
    pid=$!
    delay=$(( ref_ms / 20 + (RANDOM * 32768 + RANDOM) % (ref_ms / 4 + 1) ))
    sleep "$(printf '%d.%03d' $((delay / 1000)) $((delay % 1000)))"
    if kill -KILL "$pid" 2> /dev/null; then
        saved=$(find "$OUT/killed/trials" -name '*.json' 2> /dev/null | wc -l)
        echo " kill $k after ${delay} ms: $saved trials saved so far"
    else
        echo " kill $k: the run had already finished; try another SEED"; exit 1
    fi
    wait "$pid" 2> /dev/null || true
    check_files "$OUT/killed"
done
"$BIN" "${ARGS[@]}" --resume --out "$OUT/killed" > /dev/null 2>&1
check_files "$OUT/killed"
if diff <(scores "$OUT/reference") <(scores "$OUT/killed") > "$OUT/diff.txt"; then
    echo "PASS: the resumed run's scores and tables equal the uninterrupted run's"
else
    echo "FAIL: they differ (see $OUT/diff.txt)"; exit 1
fi
