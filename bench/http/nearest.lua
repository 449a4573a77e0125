-- wrk script: GET /v1/nearest at positions where a robot on the mapped street would ask.
--
-- SEMMAP_POINTS names a file of "x y" lines (ENU metres; run.sh samples them from the map's
-- ground voxels); each wrk thread shuffles them with its own seed and cycles through the
-- resulting paths, asking for one of several classes with k = 1..3. SEMMAP_MIN_PATCH, when set,
-- is sent as min_patch_m2 (unset: the API's default minimum patch).
local classes = {"pavement", "tarmac", "ground", "wall", "vehicle", "foliage", "grass"}
local paths = {}
local next_index = 0
local thread_seed = 0

function setup(thread)
  thread_seed = thread_seed + 1
  thread:set("seed", thread_seed)
end

function init(args)
  local points = {}
  local file = assert(io.open(os.getenv("SEMMAP_POINTS") or "points.txt", "r"))
  for line in file:lines() do
    local x, y = line:match("^(%S+)%s+(%S+)")
    if x then points[#points + 1] = {tonumber(x), tonumber(y)} end
  end
  file:close()
  assert(#points > 0, "no query points")
  local patch = os.getenv("SEMMAP_MIN_PATCH")
  local extra = patch and ("&min_patch_m2=" .. patch) or ""
  math.randomseed(1000 + (seed or 0))
  for i = 1, 4096 do
    local p = points[math.random(#points)]
    local jitter_x, jitter_y = (math.random() - 0.5) * 6.0, (math.random() - 0.5) * 6.0
    paths[i] = string.format("/v1/nearest?class=%s&x=%.2f&y=%.2f&z=0.5&k=%d%s",
                             classes[math.random(#classes)], p[1] + jitter_x, p[2] + jitter_y, math.random(3), extra)
  end
end

-- Whole requests are formatted once: wrk runs on the same two cores as the server, and
-- formatting each request in Lua cost it ~20 % of its CPU.
local requests = {}

function request()
  next_index = next_index % #paths + 1
  local r = requests[next_index]
  if not r then
    r = wrk.format("GET", paths[next_index])
    requests[next_index] = r
  end
  return r
end

function done(summary, latency, requests)
  local e = summary.errors
  io.write(string.format(
    "RESULT requests=%d duration_s=%.3f rps=%.1f p50_ms=%.3f p90_ms=%.3f p99_ms=%.3f max_ms=%.3f " ..
    "errors_connect=%d errors_read=%d errors_write=%d errors_timeout=%d errors_status=%d\n",
    summary.requests, summary.duration / 1e6, summary.requests / (summary.duration / 1e6),
    latency:percentile(50) / 1000, latency:percentile(90) / 1000, latency:percentile(99) / 1000,
    latency.max / 1000, e.connect, e.read, e.write, e.timeout, e.status))
end
