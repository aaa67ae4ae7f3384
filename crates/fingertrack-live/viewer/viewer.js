// fingertrack viewer: a small hand-written 3-D renderer on a 2-D canvas (bones are segments,
// joints are spheres) fed by fingertrack's WebSocket. Every message is a JSON object: a frame
// (the JSONL object of docs/output.md, no "type" key) or a typed extra message ("input",
// "status", "demo"). Room coordinates in mm, Z up (DTrack's usual room).
(function () {
  'use strict';

  const FINGERS = ['thumb', 'index', 'middle', 'ring', 'little'];
  const COLORS = { thumb: '#ff8a3d', index: '#4fc3f7', middle: '#81c784', ring: '#ba68c8', little: '#ffd54f' };
  const JOINTS = { thumb: ['cmc', 'mcp', 'ip', 'tip'], long: ['mcp', 'pip', 'dip', 'tip'] };
  const BACKGROUND = '#15181d';
  const KEEP = 2000; // skeletons kept for inspection (window.__viewer.frames)

  // Everything the page knows; exposed for tests and for a curious user's console.
  const state = {
    connected: false,
    received: 0, // frame messages
    inputs: 0, // input messages
    frames: [], // the last KEEP skeletons, as drawn: {frame, hands: [{name, side, tracked, fingers: [{finger, state, confidence, joints: {name: [x, y, z]}}]}]}
    last: null, // the last skeleton
    input: null, // the last input message
    status: null,
    demo: null,
    drawn: 0, // frames rendered
    arrivals: [],
  };
  window.__viewer = state;

  // ---- messages ----------------------------------------------------------------------------
  function jointNames(finger) { return finger === 'thumb' ? JOINTS.thumb : JOINTS.long; }

  // The renderer's own model of a frame: the joint positions it draws.
  function skeleton(msg) {
    const hands = (msg.hands || []).map((h) => {
      const fingers = [];
      for (const f of FINGERS) {
        const r = h.fingers && h.fingers[f];
        if (!r) continue;
        const joints = {};
        if (r.joints) {
          for (const j of jointNames(f)) {
            const p = r.joints[j];
            if (Array.isArray(p) && p.length === 3) joints[j] = [p[0], p[1], p[2]];
          }
        }
        fingers.push({ finger: f, state: r.state, confidence: r.confidence, joints });
      }
      return { name: h.name, side: h.side, tracked: !!h.tracked, fingers };
    });
    return { frame: msg.frame, ts: msg.ts, hands };
  }

  function onMessage(text) {
    let m;
    try { m = JSON.parse(text); } catch (e) { return; }
    if (m.type === undefined) {
      const s = skeleton(m);
      state.last = s;
      state.frames.push(s);
      if (state.frames.length > KEEP) state.frames.shift();
      state.received += 1;
      const now = performance.now();
      state.arrivals.push(now);
      while (state.arrivals.length && now - state.arrivals[0] > 1000) state.arrivals.shift();
      follow(s);
      dirty = true;
    } else if (m.type === 'input') {
      state.input = m;
      state.inputs += 1;
      dirty = true;
    } else if (m.type === 'status') {
      m.receivedAt = Date.now();
      state.status = m;
    } else if (m.type === 'demo') {
      state.demo = m;
    }
  }

  let socket = null;
  function connect() {
    const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/ws';
    socket = new WebSocket(url);
    socket.onopen = () => { state.connected = true; hudDirty = true; };
    socket.onmessage = (ev) => onMessage(ev.data);
    socket.onclose = () => { state.connected = false; hudDirty = true; setTimeout(connect, 1000); };
    socket.onerror = () => { try { socket.close(); } catch (e) { /* closing anyway */ } };
  }

  // ---- camera ------------------------------------------------------------------------------
  const DEFAULT_VIEW = { yaw: -2.2, pitch: 0.5, dist: 480 };
  const cam = { yaw: DEFAULT_VIEW.yaw, pitch: DEFAULT_VIEW.pitch, dist: DEFAULT_VIEW.dist, target: null, fov: 45 * Math.PI / 180 };

  // The orbit centre follows the hands smoothly (the hand moves through the room).
  function follow(s) {
    let n = 0; const c = [0, 0, 0];
    for (const h of s.hands) for (const f of h.fingers) for (const j in f.joints) {
      const p = f.joints[j]; c[0] += p[0]; c[1] += p[1]; c[2] += p[2]; n += 1;
    }
    if (!n) return;
    c[0] /= n; c[1] /= n; c[2] /= n;
    if (!cam.target) cam.target = c;
    else for (let i = 0; i < 3; i++) cam.target[i] += 0.08 * (c[i] - cam.target[i]);
  }

  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };

  let view = null; // {eye, r, u, f, F, cx, cy}
  function setupView(w, h) {
    const t = cam.target || [0, 0, 0];
    const cp = Math.cos(cam.pitch);
    const eye = [t[0] + cam.dist * cp * Math.cos(cam.yaw), t[1] + cam.dist * cp * Math.sin(cam.yaw), t[2] + cam.dist * Math.sin(cam.pitch)];
    const f = norm(sub(t, eye));
    const r = norm(cross(f, [0, 0, 1]));
    const u = cross(r, f);
    view = { eye, f, r, u, F: 0.5 * h / Math.tan(cam.fov / 2), cx: w / 2, cy: h / 2 };
  }

  // Room point → [screen x, screen y, depth] (depth ≤ 0: behind the camera).
  function project(p) {
    const v = sub(p, view.eye);
    const z = dot(v, view.f);
    if (z <= 1) return [0, 0, -1];
    return [view.cx + view.F * dot(v, view.r) / z, view.cy - view.F * dot(v, view.u) / z, z];
  }

  // ---- drawing -----------------------------------------------------------------------------
  const canvas = document.getElementById('scene');
  const ctx = canvas.getContext('2d');
  let dirty = true;
  let hudDirty = true;

  function shade(hex, k) {
    const n = parseInt(hex.slice(1), 16);
    const c = [(n >> 16) & 255, (n >> 8) & 255, n & 255].map((x) => Math.round(Math.min(255, x * k)));
    return 'rgb(' + c.join(',') + ')';
  }

  function render() {
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; dirty = true; }
    if (dirty) {
      dirty = false;
      draw(w, h, dpr);
    }
    if (hudDirty || performance.now() - lastHud > 200) updateHud();
    requestAnimationFrame(render);
  }

  function draw(w, h, dpr) {
    ctx.fillStyle = BACKGROUND;
    ctx.fillRect(0, 0, w, h);
    setupView(w, h);
    const items = []; // {depth, paint()}
    const segment = (a, b, color, width) => {
      const pa = project(a), pb = project(b);
      if (pa[2] <= 0 || pb[2] <= 0) return;
      const depth = (pa[2] + pb[2]) / 2;
      items.push({ depth, paint: () => {
        ctx.strokeStyle = color; ctx.lineWidth = Math.max(1, view.F * width / depth); ctx.lineCap = 'round';
        ctx.beginPath(); ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]); ctx.stroke();
      } });
    };
    const sphere = (p, radius, color) => {
      const s = project(p);
      if (s[2] <= 0) return;
      items.push({ depth: s[2], paint: () => {
        const r = Math.max(1.5, view.F * radius / s[2]);
        const g = ctx.createRadialGradient(s[0] - r / 3, s[1] - r / 3, r / 6, s[0], s[1], r);
        g.addColorStop(0, shade(color, 1.35)); g.addColorStop(1, shade(color, 0.55));
        ctx.fillStyle = g; ctx.beginPath(); ctx.arc(s[0], s[1], r, 0, 2 * Math.PI); ctx.fill();
      } });
    };

    drawGrid(dpr);
    const s = state.last;
    if (s) {
      for (const hand of s.hands) {
        if (!hand.tracked) continue;
        const base = {};
        for (const f of hand.fingers) {
          const names = jointNames(f.finger);
          const pts = names.map((n) => f.joints[n]).filter(Boolean);
          if (!pts.length) continue;
          base[f.finger] = pts[0];
          const color = f.state === 'lost' ? '#6b717c' : COLORS[f.finger];
          const boneColor = f.state === 'measured' ? color : shade(color.startsWith('#') ? color : '#6b717c', 0.6);
          for (let i = 0; i + 1 < pts.length; i++) segment(pts[i], pts[i + 1], boneColor, 5);
          pts.forEach((p, i) => sphere(p, i === pts.length - 1 ? 6 : 5.5, color));
        }
        // The palm: base joints joined, thumb CMC to the index MCP and the little MCP.
        const chain = ['index', 'middle', 'ring', 'little'].map((f) => base[f]).filter(Boolean);
        for (let i = 0; i + 1 < chain.length; i++) segment(chain[i], chain[i + 1], '#9aa3b2', 4);
        if (base.thumb && base.index) segment(base.thumb, base.index, '#9aa3b2', 4);
        if (base.thumb && base.little) segment(base.thumb, base.little, '#5d6470', 3);
      }
    }
    const input = state.input;
    if (input) {
      for (const b of input.bodies || []) {
        if (!(b.quality >= 0)) continue;
        const p = b.position, R = b.rotation; // columns: body axes in room coordinates
        const axis = (k) => [p[0] + 40 * R[3 * k], p[1] + 40 * R[3 * k + 1], p[2] + 40 * R[3 * k + 2]];
        segment(p, axis(0), '#ef5350', 2.5); segment(p, axis(1), '#66bb6a', 2.5); segment(p, axis(2), '#42a5f5', 2.5);
        sphere(p, 7, '#cfd8dc');
      }
      for (const m of input.markers || []) sphere(m, 3.5, '#ffffff');
    }
    items.sort((a, b) => b.depth - a.depth);
    for (const it of items) it.paint();
    if (s) state.drawn += 1;
  }

  // A 50 mm grid 150 mm under the orbit centre, snapped to the room's 50 mm lines.
  function drawGrid(dpr) {
    if (!cam.target) return;
    const t = cam.target, step = 50, n = 6;
    const z = t[2] - 150;
    const x0 = Math.round(t[0] / step) * step, y0 = Math.round(t[1] / step) * step;
    ctx.strokeStyle = '#262b33'; ctx.lineWidth = dpr;
    ctx.beginPath();
    for (let i = -n; i <= n; i++) {
      const lines = [[[x0 + i * step, y0 - n * step, z], [x0 + i * step, y0 + n * step, z]], [[x0 - n * step, y0 + i * step, z], [x0 + n * step, y0 + i * step, z]]];
      for (const [a, b] of lines) {
        const pa = project(a), pb = project(b);
        if (pa[2] <= 0 || pb[2] <= 0) continue;
        ctx.moveTo(pa[0], pa[1]); ctx.lineTo(pb[0], pb[1]);
      }
    }
    ctx.stroke();
  }

  // ---- heads-up display --------------------------------------------------------------------
  let lastHud = 0;
  const $ = (id) => document.getElementById(id);
  const fmt = (v, d) => (typeof v === 'number' && isFinite(v) ? v.toFixed(d) : '–');

  function updateHud() {
    lastHud = performance.now(); hudDirty = false;
    $('conn').textContent = state.connected ? 'connected' : 'reconnecting…';
    $('conn').className = state.connected ? 'ok' : 'bad';
    const s = state.last;
    $('frame').textContent = s ? String(s.frame) : '–';
    $('fps').textContent = state.arrivals.length ? state.arrivals.length + ' Hz' : '–';
    const st = state.status;
    if (st) {
      $('latency').textContent = st.latency_us ? 'p50 ≤ ' + st.latency_us.p50 + ' µs, p99 ≤ ' + st.latency_us.p99 + ' µs' : '–';
      const age = st.receivedAt - st.unix_ms; // same machine: same clock
      $('age').textContent = age >= 0 && age < 60000 ? age + ' ms' : '–';
      $('drops').textContent = st.rejected + ' / ' + st.dropped;
    }
    let html = '';
    if (s) {
      for (const hand of s.hands) {
        html += '<table><tr><th>' + escapeHtml(hand.name) + ' (' + hand.side + ')</th><th>' + (hand.tracked ? 'state' : '<span class="bad">target not seen</span>') + '</th><th>confidence</th></tr>';
        for (const f of hand.fingers) {
          const c = typeof f.confidence === 'number' ? f.confidence : 0;
          html += '<tr><td><span class="swatch" style="background:' + COLORS[f.finger] + '"></span>' + f.finger + '</td><td class="' + f.state + '">' + f.state +
            '</td><td><span class="bar" style="width:' + Math.round(60 * Math.max(0, Math.min(1, c))) + 'px"></span> ' + fmt(c, 2) + '</td></tr>';
        }
        html += '</table>';
      }
    }
    $('hands').innerHTML = html;
    const d = state.demo;
    if (d) {
      $('demo').style.display = 'block';
      $('demo-long').textContent = fmt(d.long_rms_mm, 2) + ' mm';
      $('demo-thumb').textContent = fmt(d.thumb_rms_mm, 2) + ' mm';
      $('demo-long-total').textContent = fmt(d.total_long_rms_mm, 2) + ' mm';
      $('demo-thumb-total').textContent = fmt(d.total_thumb_rms_mm, 2) + ' mm';
      $('demo-time').textContent = fmt(d.elapsed_s, 0) + ' of ' + fmt(d.duration_s, 0) + ' s';
    }
  }

  function escapeHtml(s) {
    return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
  }

  // ---- orbit and zoom ----------------------------------------------------------------------
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    cam.yaw -= (e.clientX - drag.x) * 0.008;
    cam.pitch = Math.max(-1.45, Math.min(1.45, cam.pitch + (e.clientY - drag.y) * 0.008));
    drag = { x: e.clientX, y: e.clientY };
    dirty = true;
  });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    cam.dist = Math.max(80, Math.min(5000, cam.dist * Math.exp(e.deltaY * 0.001)));
    dirty = true;
  }, { passive: false });
  canvas.addEventListener('dblclick', () => { Object.assign(cam, DEFAULT_VIEW); dirty = true; });

  connect();
  requestAnimationFrame(render);
})();
