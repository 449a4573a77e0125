#!/usr/bin/env bash
# HTTP benchmark: GET /v1/nearest on the map of a 1 km drive while live ingest replays a
# recorded drive at 10 Hz through the real pipeline, with cpp-httplib's defaults and with
# semmap's hardened server, at 16 and 64 connections, in one run (wrk from Debian).
#
#   bash bench/http/run.sh                      # everything; results in $OUT/results.md
#   SEMMAP_BENCH_DURATION=10 SEMMAP_BENCH_RUNS=hardened:live bash bench/http/run.sh
#
# Environment: SEMMAP_BUILD_DIR (default build), SEMMAP_MODEL (default models/default.smm;
# a small model is trained into $OUT when it is missing), SEMMAP_BENCH_OUT (work folder, kept
# between runs: the map, log and points are built once), SEMMAP_BENCH_DURATION [s per wrk
# run], SEMMAP_BENCH_CONNECTIONS, SEMMAP_BENCH_RUNS, SEMMAP_BENCH_DRIVE (sim: URI of the
# 1 km drive), SEMMAP_BENCH_LIVE_FRAMES (frames of that drive replayed live, A:B),
# SEMMAP_BENCH_INGEST (extra keys of the config's "ingest" section, e.g. '"worker_nice": 5'),
# SEMMAP_BENCH_HTTP (extra keys of the "http" section, e.g. '"max_active_requests": 1'),
# SEMMAP_BENCH_MAP (keys of the "map_options" section, e.g. '"sqlite_mmap_mb": 1024'),
# SEMMAP_BENCH_REPEAT (runs of every configuration, default 1; with more, a summary gives the
# median and range of req/s and p99: on a shared 2-core VM one run says little about p99).
# Measure on a quiet machine (`uptime`): the script prints the load it started with.
set -euo pipefail
cd "$(dirname "$0")/../.."
BUILD=${SEMMAP_BUILD_DIR:-build}
OUT=${SEMMAP_BENCH_OUT:-${TMPDIR:-/tmp}/semmap-bench-http}
DURATION=${SEMMAP_BENCH_DURATION:-20}
CONNECTIONS=${SEMMAP_BENCH_CONNECTIONS:-"16 64"}
# profile:mode pairs; mode "live" replays the drive at 10 Hz, "read-only" serves the map alone
# (to tell the HTTP layer's cost from the cost of fusing frames while serving). Profiles:
# "httplib-defaults" (cpp-httplib as it ships), "hardened" (semmap's server, default config),
# "robot" (hardened plus data/configs/robot-2core.json, the configuration docs/api.md
# recommends for a 2-core robot that maps and serves).
RUNS=${SEMMAP_BENCH_RUNS:-"httplib-defaults:live hardened:live robot:live hardened:read-only"}
ROBOT_CONFIG=data/configs/robot-2core.json
# The robot file's "http" and "ingest" sections as JSON fragments (it must hold no others).
robot_section() {
  python3 - "$ROBOT_CONFIG" "$1" <<'PY'
import json, sys
config = json.load(open(sys.argv[1]))
assert set(config) <= {"http", "ingest"}, f"{sys.argv[1]}: only http and ingest sections are merged"
print(json.dumps(config.get(sys.argv[2], {}))[1:-1])
PY
}
ROBOT_HTTP=$(robot_section http)
ROBOT_INGEST=$(robot_section ingest)
REPEAT=${SEMMAP_BENCH_REPEAT:-1}
DRIVE=${SEMMAP_BENCH_DRIVE:-"sim:street?frames=250&length_m=1000&seed=7"}
LIVE_FRAMES=${SEMMAP_BENCH_LIVE_FRAMES:-0:100}
# Extra "ingest" keys of the daemon's config for every run, e.g. '"worker_nice": 5'.
INGEST_EXTRA=${SEMMAP_BENCH_INGEST:-}
# Extra "http" keys for the hardened runs, e.g. '"max_active_requests": 1'.
HTTP_EXTRA=${SEMMAP_BENCH_HTTP:-}
# "map_options" keys for every run, e.g. '"sqlite_mmap_mb": 1024'.
MAP_EXTRA=${SEMMAP_BENCH_MAP:-}
MAP_SECTION=""
[ -n "$MAP_EXTRA" ] && MAP_SECTION=" \"map_options\": {$MAP_EXTRA},"
MODEL=${SEMMAP_MODEL:-models/default.smm}
SEMMAP="$BUILD/server/semmap"
SEMMAPD="$BUILD/server/semmapd"
LUA="$(pwd)/bench/http/nearest.lua"
mkdir -p "$OUT"
for tool in wrk curl python3 "$SEMMAP" "$SEMMAPD"; do
  command -v "$tool" >/dev/null || { echo "run.sh: $tool not found (build first: bash scripts/build)" >&2; exit 2; }
done
echo "== load before the run: $(uptime)"

# 1. A model for the live pipeline.
if [ ! -f "$MODEL" ]; then
  MODEL="$OUT/bench.smm"
  if [ ! -f "$MODEL" ]; then
    echo "== training a small model (no models/default.smm)"
    "$SEMMAP" train --data 'sim:street?frames=6&seed=2' --out "$MODEL" --per-class 400 --calib-per-class 150 \
      --min-samples 50 --centres 32 > "$OUT/train.log" 2>&1
  fi
fi

# 2. The map of a 1 km drive, labelled by the same pipeline (built once).
if [ ! -f "$OUT/1km.db" ]; then
  echo "== mapping the 1 km drive $DRIVE (once; takes minutes)"
  rm -f "$OUT"/build.db*
  "$SEMMAP" ingest "$DRIVE" --model "$MODEL" --map "$OUT/build.db" > "$OUT/ingest.log" 2>&1
  "$SEMMAP" map-info "$OUT/build.db" > "$OUT/map-info.txt" 2>&1 || true
  for f in "$OUT"/build.db*; do mv "$f" "${f/build.db/1km.db}"; done
fi

# 3. The live stream: the same street driven again, recorded so that it replays at 10 Hz.
# Raw images: a camera delivers decoded frames, so the replay should not pay for PNG decoding
# (with PNG the feeder alone took ~17 ms of CPU a frame).
if [ ! -f "$OUT/live-raw.semlog" ]; then
  echo "== recording the live stream (frames $LIVE_FRAMES of the drive)"
  "$SEMMAP" record "$DRIVE" --frames "$LIVE_FRAMES" --image-codec raw --out "$OUT/live-raw.semlog" > "$OUT/record.log" 2>&1
fi

PID=""
PORT=""
stop_daemon() {
  if [ -n "$PID" ] && kill -0 "$PID" 2>/dev/null; then
    kill -TERM "$PID"
    for _ in $(seq 1 600); do kill -0 "$PID" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$PID" 2>/dev/null || true
  fi
  PID=""
}
trap stop_daemon EXIT

start_daemon() {  # $1 = profile, $2 = "live" or "read-only"
  local profile=$1 mode=$2 http_profile=$1 http_extra=$HTTP_EXTRA ingest_extra=$INGEST_EXTRA
  if [ "$profile" = robot ]; then
    http_profile=hardened
    http_extra="$ROBOT_HTTP${HTTP_EXTRA:+, $HTTP_EXTRA}"
    ingest_extra="$ROBOT_INGEST${INGEST_EXTRA:+, $INGEST_EXTRA}"
  fi
  rm -f "$OUT"/run.db*
  for f in "$OUT"/1km.db*; do cp "$f" "${f/1km.db/run.db}"; done
  sync  # the copy's write-back must not land in the measurement
  cat > "$OUT/$profile.json" <<JSON
{"http": {"profile": "$http_profile"${http_extra:+, $http_extra}},$MAP_SECTION
 "ingest": {"replay_speed": 1, "loop_source": true, "queue_capacity": 8, "workers": 1${ingest_extra:+, $ingest_extra}}}
JSON
  # (map_options stay at the daemon's defaults unless SEMMAP_BENCH_MAP sets some.)
  local args=(--map "$OUT/run.db" --config "$OUT/$profile.json" --listen 127.0.0.1:0)
  [ "$mode" = live ] && args+=(--model "$MODEL" --source "$OUT/live-raw.semlog")
  "$SEMMAPD" "${args[@]}" 2> "$OUT/semmapd-$profile.log" &
  PID=$!
  PORT=""
  for _ in $(seq 1 600); do
    PORT=$(sed -n 's/.*listening on http:\/\/127\.0\.0\.1:\([0-9]*\).*/\1/p' "$OUT/semmapd-$profile.log" | head -1)
    [ -n "$PORT" ] && break
    kill -0 "$PID" 2>/dev/null || { cat "$OUT/semmapd-$profile.log" >&2; exit 1; }
    sleep 0.1
  done
  [ -n "$PORT" ] || { echo "semmapd did not start" >&2; exit 1; }
}

metric() { curl -s "http://127.0.0.1:$PORT/metrics" | awk -v m="$1" '$1 == m {print $2}'; }
dropped() { curl -s "http://127.0.0.1:$PORT/metrics" | awk '/^semmap_frames_dropped_total/ {s += $2} END {print s + 0}'; }

# 4. Query points: ground voxels of the map (where a robot on the street would ask).
if [ ! -f "$OUT/points.txt" ]; then
  start_daemon hardened read-only
  python3 - "$PORT" "$OUT/points.txt" <<'PY'
import json, random, sys, urllib.request
port, out = sys.argv[1], sys.argv[2]
get = lambda p: json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}{p}"))
b = get("/v1/map")["bounds"]
(x0, y0, _), (x1, y1, _) = b["min_enu"], b["max_enu"]
random.seed(7)
points = []
for _ in range(400):
    cx, cy = random.uniform(x0, x1), random.uniform(y0, y1)
    page = get(f"/v1/voxels?bbox={cx-25:.1f},{cy-25:.1f},{cx+25:.1f},{cy+25:.1f}&class=ground&limit=20")
    points += [(v["enu"][0], v["enu"][1]) for v in page["voxels"]]
with open(out, "w") as f:
    f.writelines(f"{x:.2f} {y:.2f}\n" for x, y in points)
print(f"{len(points)} query points in [{x0:.0f},{x1:.0f}] x [{y0:.0f},{y1:.0f}] m")
PY
  stop_daemon
fi
[ -s "$OUT/points.txt" ] || { echo "no query points (is the map empty?)" >&2; exit 1; }
export SEMMAP_POINTS="$OUT/points.txt"

# 5. Both server configurations, same map copy, same live stream, same queries.
RESULTS="$OUT/results.md"
{
  echo "| server | ingest | conns | req/s | p50 ms | p99 ms | max ms | errors | non-2xx | live frames in / labelled / fused / dropped |"
  echo "|---|---|---|---|---|---|---|---|---|---|"
} > "$RESULTS"
for run in $(for _ in $(seq 1 "$REPEAT"); do echo $RUNS; done); do
  profile=${run%%:*}
  mode=${run#*:}
  start_daemon "$profile" "$mode"
  sleep 3  # let the live stream start
  wrk -t2 -c16 -d3s -s "$LUA" "http://127.0.0.1:$PORT" > /dev/null  # warm the tile cache
  for c in $CONNECTIONS; do
    in0=$(metric semmap_frames_in_total); lab0=$(metric semmap_frames_labelled_total)
    fus0=$(metric semmap_frames_fused_total); drop0=$(dropped)
    run_no=$((${run_no:-0} + 1))
    # The query cap in effect, once a second (it moves with http.min_requests_per_s).
    ( while sleep 1; do metric semmap_http_request_rate_cap; done ) > "$OUT/cap-$run_no.txt" 2>/dev/null &
    CAP_PID=$!
    line=$(wrk -t2 -c"$c" -d"${DURATION}s" --latency -s "$LUA" "http://127.0.0.1:$PORT" |
           tee "$OUT/wrk-$run_no-$profile-$mode-$c.txt" | grep '^RESULT')  # one file per run: errors can be read later
    in1=$(metric semmap_frames_in_total); lab1=$(metric semmap_frames_labelled_total)
    fus1=$(metric semmap_frames_fused_total); drop1=$(dropped)
    val() { echo "$line" | tr ' ' '\n' | awk -F= -v k="$1" '$1 == k {print $2}'; }
    errors=$(( $(val errors_connect) + $(val errors_read) + $(val errors_write) + $(val errors_timeout) ))
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s / %s / %s / %s in %ss |\n' "$profile" "$mode" "$c" "$(val rps)" \
      "$(val p50_ms)" "$(val p99_ms)" "$(val max_ms)" "$errors" "$(val errors_status)" \
      $((in1 - in0)) $((lab1 - lab0)) $((fus1 - fus0)) $((drop1 - drop0)) "$DURATION" | tee -a "$RESULTS"
    kill "$CAP_PID" 2>/dev/null; wait "$CAP_PID" 2>/dev/null || true
    if [ -s "$OUT/cap-$run_no.txt" ] && [ "$(sort -u "$OUT/cap-$run_no.txt" | wc -l)" -gt 1 ]; then
      echo "  (query cap during the run, once a second: $(awk '{printf "%s%.0f", (NR > 1 ? " " : ""), $1}' "$OUT/cap-$run_no.txt"))"
    fi
  done
  stop_daemon
done
if [ "$REPEAT" -gt 1 ]; then
  python3 - "$RESULTS" <<'PY' | tee -a "$RESULTS"
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    if len(cells) < 10 or not cells[3].replace(".", "").isdigit():
        continue
    rows.setdefault(tuple(cells[:3]), []).append((float(cells[3]), float(cells[5])))
print("\n| server | ingest | conns | runs | req/s median (range) | p99 ms median (range) |\n|---|---|---|---|---|---|")
for key, runs in rows.items():
    rps, p99 = [r for r, _ in runs], [p for _, p in runs]
    print(f"| {' | '.join(key)} | {len(runs)} | {statistics.median(rps):.0f} ({min(rps):.0f}–{max(rps):.0f}) | "
          f"{statistics.median(p99):.2f} ({min(p99):.2f}–{max(p99):.2f}) |")
PY
fi
echo
echo "== results ($RESULTS)"
cat "$RESULTS"
echo "== load after the run: $(uptime)"
