// semmap viewer: a top-down canvas of the map's voxels coloured by class, with a "nearest X"
// query. Plain browser JavaScript against the HTTP API (api/openapi.yaml); no build step.
'use strict';

const PAGE = 10000;          // /v1/voxels page size (the server's maximum)
const MAX_VOXELS = 60000;    // per view: beyond this, zoom in
const state = {
  map: null,
  classes: new Map(),        // name -> {color, display}
  view: { cx: 0, cy: 0, metresPerPx: 0.1 },
  voxels: [],
  marker: null,
  results: [],
  fetchSeq: 0,
};

const $ = (id) => document.getElementById(id);

function authHeaders() {
  const token = $('token').value.trim();
  return token ? { Authorization: 'Bearer ' + token } : {};
}

async function api(path) {
  const response = await fetch(path, { headers: authHeaders() });
  const body = await response.json().catch(() => ({}));
  if (!response.ok) {
    const e = body.error || {};
    throw new Error((e.field ? e.field + ': ' : '') + (e.message || response.statusText));
  }
  return body;
}

function setStatus(text) { $('status').textContent = text; }

// ---- coordinates: ENU metres <-> canvas pixels (north up) ----
function toPx(x, y) {
  const c = $('map'), v = state.view;
  return [c.width / 2 + (x - v.cx) / v.metresPerPx, c.height / 2 - (y - v.cy) / v.metresPerPx];
}
function toEnu(px, py) {
  const c = $('map'), v = state.view;
  return [v.cx + (px - c.width / 2) * v.metresPerPx, v.cy - (py - c.height / 2) * v.metresPerPx];
}
function viewBox() {
  const c = $('map');
  const [x0, y1] = toEnu(0, 0), [x1, y0] = toEnu(c.width, c.height);
  return [x0, y0, x1, y1];
}

// ---- drawing ----
function draw() {
  const c = $('map'), g = c.getContext('2d');
  g.fillStyle = '#1b1f23';
  g.fillRect(0, 0, c.width, c.height);
  const res = state.map ? state.map.resolution_m : 0.1;
  const size = Math.max(1, res / state.view.metresPerPx);
  for (const v of state.voxels) {
    const [px, py] = toPx(v.enu[0], v.enu[1]);
    g.fillStyle = (state.classes.get(v.class) || { color: '#888' }).color;
    g.fillRect(px - size / 2, py - size / 2, size, size);
  }
  if (state.marker) {
    const [mx, my] = toPx(state.marker[0], state.marker[1]);
    for (const r of state.results) {
      const [rx, ry] = toPx(r.enu[0], r.enu[1]);
      g.strokeStyle = '#fff';
      g.beginPath(); g.moveTo(mx, my); g.lineTo(rx, ry); g.stroke();
      g.beginPath(); g.arc(rx, ry, 5, 0, 2 * Math.PI); g.stroke();
    }
    g.fillStyle = '#ff1744';
    g.beginPath(); g.arc(mx, my, 5, 0, 2 * Math.PI); g.fill();
  }
}

// ---- data ----
async function loadVoxels() {
  const seq = ++state.fetchSeq;
  const [x0, y0, x1, y1] = viewBox();
  const bbox = [x0, y0, x1, y1].map((n) => n.toFixed(2)).join(',');
  const voxels = [];
  let offset = 0;
  try {
    while (offset !== null && voxels.length < MAX_VOXELS) {
      const page = await api(`/v1/voxels?bbox=${bbox}&limit=${PAGE}&offset=${offset}`);
      if (seq !== state.fetchSeq) return;  // the view moved on
      voxels.push(...page.voxels);
      offset = page.next_offset;
    }
    voxels.sort((a, b) => a.enu[2] - b.enu[2]);  // higher voxels drawn last (top-down)
    state.voxels = voxels;
    setStatus(`${voxels.length} voxels in view` + (offset !== null ? ' (more: zoom in)' : ''));
    draw();
  } catch (e) {
    setStatus('voxels: ' + e.message);
  }
}

let reloadTimer = null;
function scheduleReload() {
  draw();
  clearTimeout(reloadTimer);
  reloadTimer = setTimeout(loadVoxels, 250);
}

async function loadMap() {
  try {
    const [map, classes] = await Promise.all([api('/v1/map'), api('/v1/classes')]);
    state.map = map;
    const select = $('nearest-class'), legend = $('legend');
    select.textContent = '';
    legend.textContent = '';
    for (const c of classes.classes) {
      state.classes.set(c.name, { color: c.color, display: c.display_name });
      const option = document.createElement('option');
      option.value = c.name;
      option.textContent = c.display_name + (c.leaf ? '' : ' (any)');
      select.appendChild(option);
      if (!c.leaf) continue;
      const item = document.createElement('li');
      const swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = c.color;
      item.append(swatch, `${c.display_name} (${map.counts[c.name] || 0})`);
      legend.appendChild(item);
    }
    const o = map.origin;
    $('summary').textContent = `${map.voxels} voxels, ${map.frames} frames, ${map.resolution_m} m; ` +
      `origin ${o.lat_deg.toFixed(6)}, ${o.lon_deg.toFixed(6)}`;
    if (map.bounds) {
      const [ax, ay] = map.bounds.min_enu, [bx, by] = map.bounds.max_enu;
      const c = $('map');
      state.view.cx = (ax + bx) / 2;
      state.view.cy = (ay + by) / 2;
      state.view.metresPerPx = Math.max((bx - ax) / c.width, (by - ay) / c.height, map.resolution_m / 4) * 1.05;
    }
    scheduleReload();
  } catch (e) {
    $('summary').textContent = 'cannot load the map: ' + e.message;
  }
}

async function nearest(event) {
  if (event) event.preventDefault();
  const x = Number($('nearest-x').value), y = Number($('nearest-y').value);
  const cls = $('nearest-class').value, k = Number($('nearest-k').value) || 1;
  state.marker = [x, y];
  try {
    const r = await api(`/v1/nearest?class=${encodeURIComponent(cls)}&x=${x}&y=${y}&k=${k}`);
    state.results = r.results;
    $('nearest-result').textContent = r.results.length === 0 ? `no ${cls} within ${r.query.max_distance_m} m`
      : r.results.map((h) => `${h.class} at ${h.distance_m.toFixed(2)} m  (${h.enu.map((n) => n.toFixed(2)).join(', ')})` +
          `  conf ${h.confidence.toFixed(2)}, ${h.observations} obs\n  ${h.wgs84[0].toFixed(7)}, ${h.wgs84[1].toFixed(7)}`).join('\n');
  } catch (e) {
    state.results = [];
    $('nearest-result').textContent = e.message;
  }
  draw();
}

async function describe(x, y) {
  try {
    const d = await api(`/v1/describe?x=${x}&y=${y}&radius_m=5`);
    $('describe-result').textContent = d.description || 'nothing mapped within 5 m';
  } catch (e) {
    $('describe-result').textContent = e.message;
  }
}

// ---- interaction: drag to pan, wheel to zoom, click to query ----
function installControls() {
  const c = $('map');
  let drag = null;
  c.addEventListener('mousedown', (e) => { drag = { x: e.offsetX, y: e.offsetY, moved: false }; });
  c.addEventListener('mousemove', (e) => {
    if (!drag) return;
    const dx = e.offsetX - drag.x, dy = e.offsetY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
    if (!drag.moved) return;
    state.view.cx -= dx * state.view.metresPerPx;
    state.view.cy += dy * state.view.metresPerPx;
    drag.x = e.offsetX;
    drag.y = e.offsetY;
    scheduleReload();
  });
  c.addEventListener('mouseup', (e) => {
    if (drag && !drag.moved) {
      const [x, y] = toEnu(e.offsetX, e.offsetY);
      $('nearest-x').value = x.toFixed(2);
      $('nearest-y').value = y.toFixed(2);
      nearest();
      describe(x.toFixed(2), y.toFixed(2));
    }
    drag = null;
  });
  c.addEventListener('wheel', (e) => {
    e.preventDefault();
    const [x, y] = toEnu(e.offsetX, e.offsetY);
    const f = e.deltaY > 0 ? 1.25 : 0.8;
    state.view.metresPerPx = Math.min(50, Math.max(0.005, state.view.metresPerPx * f));
    const [nx, ny] = toEnu(e.offsetX, e.offsetY);
    state.view.cx += x - nx;
    state.view.cy += y - ny;
    scheduleReload();
  }, { passive: false });
  $('nearest-form').addEventListener('submit', nearest);
  $('token').addEventListener('change', loadMap);
}

installControls();
loadMap();
