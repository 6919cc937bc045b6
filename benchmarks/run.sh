#!/usr/bin/env bash
# molmra benchmarks, side by side with the peer in the same run (make bench).
#   benchmarks/run.sh [BUILD_DIR] [VERTICES] [RUNS]
# 1. Decomposition of a generated protein-like mesh (default 1M vertices) to its base mesh:
#    molmra decompose (1 and 2 threads) against OpenMesh's Decimater with ModQuadric reducing
#    the same file to the same base size; whole commands, medians of RUNS alternating runs.
# 2. Google Benchmark: in-process decomposition and reconstruction rates.
# 3. Molecular surfaces against PyMOL and FreeSASA (benchmarks/surface_bench.sh; skipped with
#    MOLMRA_BENCH_SURFACE=0, shortened with MOLMRA_BENCH_QUICK=1).
# 4. Built-in electrostatics against APBS (benchmarks/electrostatics_agreement.py).
# Results go to bench-out/results.md, bench-out/surface_results.md and
# bench-out/electrostatics_results.md.
set -euo pipefail
BUILD="${1:-build}"
NV="${2:-1000000}"
RUNS="${3:-3}"
OUT=bench-out
mkdir -p "$OUT"
BIN="$BUILD/bin"
MESH="$OUT/blob_$NV.ply"
[ -s "$MESH" ] || "$BIN/molmra_gen_mesh" "$MESH" "$NV"
V=$("$BIN/molmra" info --json "$MESH" | sed -n 's/.*"vertices": \([0-9]*\).*/\1/p')

median() { sort -g | awk '{a[NR] = $1} END {if (NR % 2) print a[(NR + 1) / 2]; else print (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
# time_cmd FILE CMD...: appends "wall_seconds peak_kb" of one run to FILE
time_cmd() {
  local file="$1"; shift
  /usr/bin/time -f "%e %M" -o "$OUT/.time" "$@" >"$OUT/.stdout" 2>"$OUT/.stderr" || { cat "$OUT/.stderr"; exit 1; }
  cat "$OUT/.time" >>"$file"
  # the algorithm's own time: molmra --timing (stderr) or the peer's JSON (stdout)
  sed -n 's/.*decompose \([0-9.]*\) s.*/\1/p' "$OUT/.stderr" >>"${file%.txt}_alg.txt"
  sed -n 's/.*"decimate_seconds":\([0-9.]*\).*/\1/p' "$OUT/.stdout" >>"${file%.txt}_alg.txt"
}

"$BIN/molmra" decompose "$MESH" -o "$OUT/blob.mra" --quiet -j1
INFO=$("$BIN/molmra" info --json "$OUT/blob.mra")
field() { echo "$INFO" | sed -n "s/.*\"$1\": \([0-9.e+]*\).*/\1/p"; }
BASE=$(field base_vertices)
LEVELS=$(field levels)
FILEBPV=$(field file_bytes_per_vertex)
MEMBPV=$(field memory_bytes_per_vertex)

rm -f "$OUT"/t_*.txt
for i in $(seq "$RUNS"); do
  time_cmd "$OUT/t_molmra1.txt" "$BIN/molmra" decompose "$MESH" -o "$OUT/blob.mra" --quiet --timing -j1
  time_cmd "$OUT/t_molmra2.txt" "$BIN/molmra" decompose "$MESH" -o "$OUT/blob.mra" --quiet --timing -j2
  if [ -x "$BIN/openmesh_decimate" ]; then
    time_cmd "$OUT/t_openmesh.txt" "$BIN/openmesh_decimate" "$MESH" --target "$BASE"
    cp "$OUT/.stdout" "$OUT/openmesh.json"
  fi
done
m1=$(cut -d' ' -f1 "$OUT/t_molmra1.txt" | median); r1=$(cut -d' ' -f2 "$OUT/t_molmra1.txt" | median)
m2=$(cut -d' ' -f1 "$OUT/t_molmra2.txt" | median); r2=$(cut -d' ' -f2 "$OUT/t_molmra2.txt" | median)
a1=$(median <"$OUT/t_molmra1_alg.txt"); a2=$(median <"$OUT/t_molmra2_alg.txt")
{
  echo "# molmra benchmarks ($(date -u +%Y-%m-%d), $(nproc) cores)"
  echo
  echo "Input: $MESH, $V vertices; decomposition to $BASE base vertices in $LEVELS levels."
  echo
  echo "| command (whole process: read, prepare, decompose, write .mra) | median wall s | peak MB |"
  echo "|---|---|---|"
  echo "| molmra decompose -j1 | $m1 | $((r1 / 1024)) |"
  echo "| molmra decompose -j2 | $m2 | $((r2 / 1024)) |"
  echo
  echo "Decomposition alone (molmra --timing; OpenMesh: initialize + decimate_to + garbage_collection):" \
       "molmra $a1 s with one thread, $a2 s with two."
  if [ -s "$OUT/t_openmesh.txt" ]; then
    o=$(cut -d' ' -f1 "$OUT/t_openmesh.txt" | median); ro=$(cut -d' ' -f2 "$OUT/t_openmesh.txt" | median)
    echo "| openmesh_decimate --target $BASE (Decimater + ModQuadric) | $o | $((ro / 1024)) |"
    echo
    ao=$(median <"$OUT/t_openmesh_alg.txt")
    echo "OpenMesh decimation alone: $ao s."
    echo
    echo "Ratios OpenMesh / molmra, whole commands: $(awk -v a="$o" -v b="$m1" 'BEGIN {printf "%.1f", a / b}')x with one thread," \
         "$(awk -v a="$o" -v b="$m2" 'BEGIN {printf "%.1f", a / b}')x with two;" \
         "decomposition alone: $(awk -v a="$ao" -v b="$a1" 'BEGIN {printf "%.1f", a / b}')x with one thread," \
         "$(awk -v a="$ao" -v b="$a2" 'BEGIN {printf "%.1f", a / b}')x with two."
    echo "OpenMesh's own report of its last run: $(cat "$OUT/openmesh.json")"
  fi
  echo
  echo "Hierarchy: $MEMBPV bytes per input vertex in memory, $FILEBPV bytes per input vertex in the .mra file."
  echo
  echo "## In-process (Google Benchmark)"
  echo
  echo '```'
  "$BIN/molmra_bench" --benchmark_min_time=0.5 2>&1 | grep -E "^(BM_|Benchmark|-)" || true
  echo '```'
} | tee "$OUT/results.md"

if [ "${MOLMRA_BENCH_SURFACE:-1}" != 0 ]; then
  bash "$(dirname "$0")/surface_bench.sh" "$BUILD" "$OUT"
fi

# 4. Electrostatics: the built-in potentials (Coulomb sum and BEM Poisson-Boltzmann solver)
#    against APBS, Pearson r and the apbs / bem time ratio of whole commands, in the same run
#    (benchmarks/electrostatics_agreement.py; skipped with MOLMRA_BENCH_ELECTROSTATICS=0 or
#    without apbs and pdb2pqr).
if [ "${MOLMRA_BENCH_ELECTROSTATICS:-1}" != 0 ] && command -v apbs >/dev/null && command -v pdb2pqr >/dev/null; then
  {
    echo "# Built-in potentials against APBS ($(date -u +%Y-%m-%d), $(nproc) cores)"
    echo
    python3 "$(dirname "$0")/electrostatics_agreement.py" "$BIN/molmra" "$OUT/electrostatics" \
      examples/1ubq.pdb /usr/share/pymol/data/demo/il2.pdb tests/data/structures/1bbl.pqr
  } | tee "$OUT/electrostatics_results.md"
fi
