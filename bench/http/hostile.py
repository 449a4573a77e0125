#!/usr/bin/env python3
"""What hostile or careless clients cost everyone else, measured against a real semmapd.

  python3 bench/http/hostile.py [--build build] [--idle 130] [--slow 450] [--costmaps 16]

Builds a small map from a synthetic street (`semmap ingest --truth`), serves it with semmapd
(hardened defaults, 8 threads so that a few hundred connections outnumber them), then:
  1. opens --idle keep-alive connections that make one request and go quiet, and times 50 fresh
     requests from another client while they idle;
  2. opens --slow connections that send half a request head and stall (slowloris), and times
     50 fresh requests while they hang;
  3. sends --costmaps concurrent GET /v1/costmap requests for a 2 km box at 0.5 m (JSON) and
     reports the server's peak and settled resident memory (VmHWM / VmRSS).
Prints one JSON document; nothing is downloaded.
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request


def get(port, path, timeout=10.0):
    t0 = time.perf_counter()
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=timeout) as r:
            r.read()
            return r.status, time.perf_counter() - t0
    except urllib.error.HTTPError as e:
        return e.code, time.perf_counter() - t0
    except Exception:
        return 0, time.perf_counter() - t0


def fresh_requests(port, n=50):
    results = [get(port, "/v1/map", timeout=10.0) for _ in range(n)]
    ok = [t for s, t in results if s == 200]
    ok.sort()
    return {
        "answered_200": len(ok),
        "of": n,
        "statuses": sorted({s for s, _ in results}),
        "p50_ms": round(1000 * ok[len(ok) // 2], 2) if ok else None,
        "max_ms": round(1000 * ok[-1], 2) if ok else None,
    }


def memory_kb(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.environ.get("SEMMAP_BUILD_DIR", "build"))
    ap.add_argument("--idle", type=int, default=130)
    ap.add_argument("--slow", type=int, default=450)
    ap.add_argument("--costmaps", type=int, default=16)
    args = ap.parse_args()
    semmap, semmapd = f"{args.build}/server/semmap", f"{args.build}/server/semmapd"
    work = tempfile.mkdtemp(prefix="semmap-hostile-")
    db = f"{work}/map.db"
    print("building a small map ...", file=sys.stderr)
    subprocess.run([semmap, "ingest", "sim:street?frames=12&seed=3&beams=16&width=200&height=60", "--truth",
                    "--map", db], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    config = f"{work}/config.json"
    with open(config, "w") as f:
        json.dump({"http": {"threads": 8, "max_waiting_connections": 64}}, f)
    log = open(f"{work}/semmapd.log", "w")
    server = subprocess.Popen([semmapd, "--map", db, "--config", config, "--listen", "127.0.0.1:0"], stderr=log)
    port = None
    for _ in range(200):
        time.sleep(0.05)
        text = open(f"{work}/semmapd.log").read()
        if "listening on http://127.0.0.1:" in text:
            port = int(text.split("listening on http://127.0.0.1:")[1].split()[0])
            break
    if port is None:
        server.kill()
        sys.exit("semmapd did not start; see " + f"{work}/semmapd.log")
    out = {"threads": 8, "baseline": fresh_requests(port)}
    try:
        idle = []
        for _ in range(args.idle):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
            s.recv(65536)
            idle.append(s)
        out["idle_keep_alive"] = {"connections": args.idle, **fresh_requests(port)}
        for s in idle:
            s.close()
        slow = []
        for _ in range(args.slow):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(b"GET /v1/map HTTP/1.1\r\nHo")
            slow.append(s)
        out["slow_heads"] = {"connections": args.slow, **fresh_requests(port)}
        for s in slow:
            s.close()
        rss_before = memory_kb(server.pid, "VmRSS")
        path = "/v1/costmap?bbox=-1000,-1000,1000,1000&resolution_m=0.5&costs=tarmac:0,pavement:20&format=json"
        statuses = []
        threads = [threading.Thread(target=lambda: statuses.append(get(port, path, timeout=120)[0]))
                   for _ in range(args.costmaps)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        time.sleep(1.0)
        out["costmaps_2km_json"] = {
            "concurrent": args.costmaps,
            "statuses": {str(s): statuses.count(s) for s in sorted(set(statuses))},
            "rss_before_mb": round(rss_before / 1024, 1),
            "peak_rss_mb": round(memory_kb(server.pid, "VmHWM") / 1024, 1),
            "rss_after_mb": round(memory_kb(server.pid, "VmRSS") / 1024, 1),
        }
    finally:
        server.terminate()
        server.wait(timeout=60)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
