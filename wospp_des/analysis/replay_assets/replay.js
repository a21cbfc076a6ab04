// The replay page: decodes the data block, keeps the agents' states at the current
// time (from checkpoints and a scan of the events since), and draws the swarm and the
// metric series on canvases. Written by wospp_des.analysis.replay_page; no network.
"use strict";
(function () {
  const started = performance.now();
  const D = JSON.parse(document.getElementById("replay-data").textContent);
  const C = D.colours;

  // -- decoding ----------------------------------------------------------------------
  const TYPES = { u8: Uint8Array, u16: Uint16Array, u32: Uint32Array };
  function bytes(text) {
    if (Uint8Array.fromBase64) return Uint8Array.fromBase64(text); // newer browsers: native
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  const f64 = (text) => new Float64Array(bytes(text).buffer);
  const column = (c) => new TYPES[c.type](bytes(c.data).buffer);

  const ids = D.agents, N = ids.length;
  const indexOf = new Map(ids.map((a, i) => [String(a), i]));
  const X = f64(D.x), Y = f64(D.y);
  const EDGE = column(D.edges), ONE_WAY = bytes(D.one_way);
  const IT = f64(D.instant_time);
  const IC = new Uint32Array(bytes(D.instant_count).buffer);
  const NI = IT.length;
  const IS = new Uint32Array(NI + 1); // first event of each instant
  for (let i = 0; i < NI; i++) IS[i + 1] = IS[i] + IC[i];
  const EA = column(D.agent), EK = bytes(D.kind), ES = column(D.sender), EW = column(D.wave);
  const NE = EA.length;
  const WI = column(D.wave_initiator), WS = f64(D.wave_start);
  const END = D.horizon;
  const KINDS = D.kinds;
  const K = (name) => KINDS.indexOf(name);
  const BROADCAST = K("broadcast"), HEAR = K("hear"), LOST = K("lost"), JOIN = K("join");
  const STATES = ["inactive", "active", "refractory", "failed"];
  const STATE_OF = new Int8Array(KINDS.length).fill(-1);
  for (const [kind, s] of [["initiate", 1], ["relay", 1], ["broadcast", 2], ["inactive", 0],
    ["silent", 0], ["fail", 3], ["join", 0]]) if (K(kind) >= 0) STATE_OF[K(kind)] = s;

  const EI = new Uint32Array(NE); // instant of each event
  for (let i = 0; i < NI; i++) EI.fill(i, IS[i], IS[i + 1]);
  const AO = new Uint32Array(N + 1); // each agent's events: AE[AO[a] .. AO[a + 1]]
  for (let e = 0; e < NE; e++) AO[EA[e] + 1]++;
  for (let a = 0; a < N; a++) AO[a + 1] += AO[a];
  const AE = new Uint32Array(NE);
  { const fill = AO.slice(0, N); for (let e = 0; e < NE; e++) AE[fill[EA[e]]++] = e; }
  const waveStarts = Float64Array.from(new Set(WS)).sort();

  // -- states ------------------------------------------------------------------------
  // The state after events [from, to) applied to `state`; a failed agent stays failed
  // until it joins.
  function apply(state, from, to) {
    for (let e = from; e < to; e++) {
      const s = STATE_OF[EK[e]];
      if (s < 0) continue;
      const a = EA[e];
      if (state[a] === 3 && EK[e] !== JOIN) continue;
      state[a] = s;
    }
  }
  const CK = 32768; // events between checkpoints
  const checkpoints = [];
  {
    const s = new Uint8Array(N);
    for (let c = 0; c * CK <= NE; c++) {
      checkpoints.push(s.slice());
      apply(s, c * CK, Math.min(NE, (c + 1) * CK));
    }
  }
  // Number of instants at or before t.
  function instantsUpTo(t) {
    let lo = 0, hi = NI;
    while (lo < hi) { const m = (lo + hi) >> 1; if (IT[m] <= t) lo = m + 1; else hi = m; }
    return lo;
  }
  const eventsUpTo = (t) => IS[instantsUpTo(t)];
  function statesAtPos(pos, out) {
    const c = Math.floor(pos / CK);
    out.set(checkpoints[c]);
    apply(out, c * CK, pos);
    return out;
  }
  const state = new Uint8Array(N);
  let statePos = 0;
  function moveTo(pos) {
    if (pos >= statePos && pos - statePos <= CK) apply(state, statePos, pos);
    else statesAtPos(pos, state);
    statePos = pos;
  }

  // -- geometry ----------------------------------------------------------------------
  const dpr = window.devicePixelRatio || 1;
  const swarm = document.getElementById("swarm");
  const ctx = swarm.getContext("2d", { willReadFrequently: true });
  let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity;
  for (let i = 0; i < N; i++) {
    xmin = Math.min(xmin, X[i]); xmax = Math.max(xmax, X[i]);
    ymin = Math.min(ymin, Y[i]); ymax = Math.max(ymax, Y[i]);
  }
  const dx = Math.max(xmax - xmin, 1e-9), dy = Math.max(ymax - ymin, 1e-9);
  const W = Math.max(320, Math.min(760, window.innerWidth - 440));
  const H = Math.round(Math.max(0.45 * W, Math.min(1.1 * W, W * dy / dx)));
  const PAD = 16;
  const scale = Math.min((W - 2 * PAD) / dx, (H - 2 * PAD) / dy);
  const ox = (W - scale * dx) / 2, oy = (H - scale * dy) / 2;
  const R = N <= 100 ? 5 : N <= 1000 ? 4 : N <= 5000 ? 2.6 : 1.8;
  const PX = new Float64Array(N), PY = new Float64Array(N); // CSS pixels
  for (let i = 0; i < N; i++) {
    PX[i] = ox + (X[i] - xmin) * scale;
    PY[i] = H - oy - (Y[i] - ymin) * scale;
  }
  function sized(canvas, w, h) {
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    canvas.style.width = w + "px"; canvas.style.height = h + "px";
    const c = canvas.getContext("2d", { willReadFrequently: true });
    c.setTransform(dpr, 0, 0, dpr, 0, 0);
    return c;
  }
  sized(swarm, W, H);

  // The links, drawn once: two-way grey lines, one-way dashed with an arrowhead.
  const links = document.createElement("canvas");
  {
    const g = sized(links, W, H);
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, W, H);
    g.lineWidth = 0.7; g.strokeStyle = C.link; g.beginPath();
    for (let k = 0; k < ONE_WAY.length; k++) {
      if (ONE_WAY[k]) continue;
      const a = EDGE[2 * k], b = EDGE[2 * k + 1];
      g.moveTo(PX[a], PY[a]); g.lineTo(PX[b], PY[b]);
    }
    g.stroke();
    g.strokeStyle = C.one_way; g.fillStyle = C.one_way; g.setLineDash([4, 3]); g.beginPath();
    const heads = [];
    for (let k = 0; k < ONE_WAY.length; k++) {
      if (!ONE_WAY[k]) continue;
      const a = EDGE[2 * k], b = EDGE[2 * k + 1];
      g.moveTo(PX[a], PY[a]); g.lineTo(PX[b], PY[b]);
      if (heads.length < 200000) heads.push(a, b);
    }
    g.stroke(); g.setLineDash([]); g.beginPath();
    for (let h = 0; h < heads.length; h += 2) {
      const a = heads[h], b = heads[h + 1];
      const ux = PX[b] - PX[a], uy = PY[b] - PY[a], len = Math.hypot(ux, uy) || 1;
      const ex = ux / len, ey = uy / len, tipx = PX[b] - ex * (R + 1), tipy = PY[b] - ey * (R + 1);
      g.moveTo(tipx, tipy);
      g.lineTo(tipx - ex * 7 - ey * 3.5, tipy - ey * 7 + ex * 3.5);
      g.lineTo(tipx - ex * 7 + ey * 3.5, tipy - ey * 7 - ex * 3.5);
      g.closePath();
    }
    g.fill();
  }

  // -- metric series -----------------------------------------------------------------
  const series = document.getElementById("series");
  const metrics = D.metrics.slice(0, 6).map((m) => ({ name: m.name, t: f64(m.t), v: f64(m.v) }));
  const ROW = 64, AXIS = 18, SW = W, SH = metrics.length ? metrics.length * ROW + AXIS : 1;
  const sctx = sized(series, SW, SH);
  const tx = (t) => PAD + (END > 0 ? t / END : 0) * (SW - 2 * PAD);
  const plot = document.createElement("canvas");
  {
    const g = sized(plot, SW, SH);
    g.fillStyle = "#ffffff"; g.fillRect(0, 0, SW, SH);
    g.font = "11px sans-serif";
    metrics.forEach((m, r) => {
      let lo = Infinity, hi = -Infinity;
      for (const v of m.v) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
      if (!Number.isFinite(lo)) { lo = 0; hi = 1; }
      if (hi === lo) { hi = lo + 1; }
      m.lo = lo; m.hi = hi;
      const top = r * ROW + 14, bottom = (r + 1) * ROW - 4;
      g.strokeStyle = "#e0e0e0"; g.strokeRect(PAD, top, SW - 2 * PAD, bottom - top);
      g.fillStyle = "#444";
      g.fillText(`${m.name}  [${+lo.toPrecision(4)}, ${+hi.toPrecision(4)}]`, PAD, top - 3);
      g.strokeStyle = "#1f5fa8"; g.lineWidth = 1.2; g.beginPath();
      let pen = false;
      for (let i = 0; i < m.t.length; i++) {
        const v = m.v[i];
        if (!Number.isFinite(v)) { pen = false; continue; }
        const px = tx(m.t[i]), py = bottom - (v - lo) / (hi - lo) * (bottom - top);
        if (pen) g.lineTo(px, py); else g.moveTo(px, py);
        pen = true;
      }
      g.stroke();
    });
    if (metrics.length) {
      g.fillStyle = "#444";
      g.fillText("0", PAD, SH - 4);
      const label = `t = ${+END.toPrecision(6)} steps`;
      g.fillText(label, SW - PAD - g.measureText(label).width, SH - 4);
    }
  }
  function valueAt(m, t) {
    let lo = 0, hi = m.t.length;
    while (lo < hi) { const k = (lo + hi) >> 1; if (m.t[k] <= t) lo = k + 1; else hi = k; }
    return lo > 0 ? m.v[lo - 1] : NaN;
  }
  function drawSeries() {
    if (!metrics.length) return;
    sctx.drawImage(plot, 0, 0, SW, SH);
    sctx.fillStyle = "#d00000"; // a crisp two-pixel band
    sctx.fillRect(Math.round(tx(T)) - 1, 0, 2, SH - AXIS + 4);
    sctx.font = "11px sans-serif"; sctx.fillStyle = "#d00000";
    metrics.forEach((m, r) => {
      const v = valueAt(m, T);
      const text = Number.isFinite(v) ? `${+v.toPrecision(4)}` : "-";
      sctx.fillText(text, SW - PAD - sctx.measureText(text).width, r * ROW + 11);
    });
  }

  // -- drawing -----------------------------------------------------------------------
  const HALO = 1; // steps a broadcast stays shown (more while playing: the frame's advance)
  let T = 0, halo = HALO, selected = -1, pinned = false, playing = false;
  function windowEvents() {
    return [eventsUpTo(T - halo), eventsUpTo(T)];
  }
  // Over STAMP agents the dots are written into the pixels directly: thousands of arcs
  // are slow to fill, a disc of a few pixels per agent is not.
  const STAMP = 2000;
  const rgba = (hex) => { const v = parseInt(hex.slice(1), 16); return 0xff000000 | (v & 0xff) << 16 | (v & 0xff00) | (v >> 16); };
  const STATE_RGBA = STATES.map((s) => rgba(C[s])); // little-endian RGBA as one uint32
  const disc = []; // pixel offsets of a dot
  { const r = R * dpr; for (let dy = -Math.ceil(r); dy <= Math.ceil(r); dy++)
    for (let dx = -Math.ceil(r); dx <= Math.ceil(r); dx++) if (dx * dx + dy * dy <= r * r) disc.push([dx, dy]); }
  function stampDots() {
    const w = swarm.width, h = swarm.height;
    const image = ctx.getImageData(0, 0, w, h);
    const px = new Uint32Array(image.data.buffer);
    for (let a = 0; a < N; a++) {
      const cx = Math.round(PX[a] * dpr), cy = Math.round(PY[a] * dpr), colour = STATE_RGBA[state[a]];
      for (const [dx, dy] of disc) {
        const x = cx + dx, y = cy + dy;
        if (x >= 0 && y >= 0 && x < w && y < h) px[y * w + x] = colour;
      }
    }
    ctx.putImageData(image, 0, 0);
  }
  let frames = 0, drawMs = 0; // frames drawn, and the time the last one took
  function draw() {
    const t0 = performance.now();
    moveTo(eventsUpTo(T));
    ctx.drawImage(links, 0, 0, W, H);
    const [lo, hi] = windowEvents();
    ctx.lineWidth = 1; ctx.strokeStyle = C.hear; ctx.globalAlpha = 0.6; ctx.beginPath();
    for (let e = lo; e < hi; e++) {
      if (EK[e] !== HEAR || !ES[e]) continue;
      const s = ES[e] - 1, a = EA[e];
      ctx.moveTo(PX[s], PY[s]); ctx.lineTo(PX[a], PY[a]);
    }
    ctx.stroke(); ctx.globalAlpha = 1;
    ctx.lineWidth = 1.5; ctx.strokeStyle = C.lost; ctx.setLineDash([3, 3]); ctx.beginPath();
    for (let e = lo; e < hi; e++) {
      if (EK[e] !== LOST || !ES[e]) continue;
      const s = ES[e] - 1, a = EA[e];
      ctx.moveTo(PX[s], PY[s]); ctx.lineTo(PX[a], PY[a]);
    }
    ctx.stroke(); ctx.setLineDash([]);
    ctx.lineWidth = 3; ctx.strokeStyle = C.broadcast; ctx.beginPath();
    for (let e = lo; e < hi; e++) {
      if (EK[e] !== BROADCAST) continue;
      const a = EA[e];
      ctx.moveTo(PX[a] + R + 3.5, PY[a]); ctx.arc(PX[a], PY[a], R + 3.5, 0, 2 * Math.PI);
    }
    ctx.stroke();
    if (N > STAMP) stampDots(); else {
      for (let s = 0; s < 4; s++) {
        ctx.fillStyle = C[STATES[s]]; ctx.beginPath();
        for (let a = 0; a < N; a++) {
          if (state[a] !== s) continue;
          ctx.moveTo(PX[a] + R, PY[a]); ctx.arc(PX[a], PY[a], R, 0, 2 * Math.PI);
        }
        ctx.fill();
      }
    }
    if (selected >= 0) {
      ctx.lineWidth = 1.5; ctx.strokeStyle = "#1f5fa8"; ctx.beginPath();
      ctx.arc(PX[selected], PY[selected], R + 7, 0, 2 * Math.PI); ctx.stroke();
    }
    drawSeries();
    showClock();
    showInfo();
    frames++;
    drawMs = performance.now() - t0;
  }

  // -- controls ----------------------------------------------------------------------
  const $ = (id) => document.getElementById(id);
  const slider = $("slider"), speed = $("speed"), playButton = $("play");
  slider.max = String(END);
  const fmt = (t) => `${+t.toPrecision(8)}`;
  function showClock() {
    const counts = [0, 0, 0, 0];
    for (let a = 0; a < N; a++) counts[state[a]]++;
    const parts = STATES.map((s, i) => `${counts[i]} ${s}`).filter((_, i) => i < 3 || counts[i]);
    $("clock").textContent = `t = ${fmt(T)} of ${fmt(END)} steps; ${parts.join(", ")}`;
    if (document.activeElement !== slider) slider.value = String(T);
  }
  function seek(t, fromHash) {
    T = Math.min(END, Math.max(0, Number(t) || 0));
    if (!playing) halo = HALO;
    draw();
    if (!playing && !fromHash) {
      try { history.replaceState(null, "", "#t=" + fmt(T)); } catch (err) { /* file: URL */ }
    }
    return T;
  }
  function stepInstant(dir) {
    pause();
    const i = instantsUpTo(T);
    if (dir > 0) return seek(i < NI ? IT[i] : END);
    const before = i > 0 && IT[i - 1] === T ? i - 2 : i - 1;
    return seek(before >= 0 ? IT[before] : 0);
  }
  function stepWave(dir) {
    pause();
    let lo = 0, hi = waveStarts.length;
    while (lo < hi) { const m = (lo + hi) >> 1; if (waveStarts[m] <= T) lo = m + 1; else hi = m; }
    if (dir > 0) return seek(lo < waveStarts.length ? waveStarts[lo] : END);
    const before = lo > 0 && waveStarts[lo - 1] === T ? lo - 2 : lo - 1;
    return seek(before >= 0 ? waveStarts[before] : 0);
  }
  let lastFrame = 0;
  function frame(now) {
    if (!playing) return;
    const advance = Math.min(0.25, (now - lastFrame) / 1000) * Number(speed.value);
    lastFrame = now;
    halo = Math.max(HALO, advance);
    T = Math.min(END, T + advance);
    draw();
    if (T >= END) pause(); else requestAnimationFrame(frame);
  }
  function play() {
    if (playing) return;
    if (T >= END) T = 0;
    playing = true; playButton.textContent = "|| pause";
    lastFrame = performance.now();
    requestAnimationFrame(frame);
  }
  function pause() {
    if (!playing) return;
    playing = false; playButton.textContent = "\u25B6 play"; halo = HALO;
    seek(T);
  }
  for (const s of [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000]) {
    const o = document.createElement("option");
    o.value = String(s); o.textContent = `${s} steps/s`;
    speed.appendChild(o);
  }
  { // whole run in about 20 s
    let best = speed.options[0];
    for (const o of speed.options) if (Number(o.value) <= Math.max(1, END / 20)) best = o;
    best.selected = true;
  }
  playButton.onclick = () => (playing ? pause() : play());
  $("step-back").onclick = () => stepInstant(-1);
  $("step-fwd").onclick = () => stepInstant(1);
  $("wave-back").onclick = () => stepWave(-1);
  $("wave-fwd").onclick = () => stepWave(1);
  slider.oninput = () => { pause(); seek(Number(slider.value)); };
  document.addEventListener("keydown", (ev) => {
    if (ev.target.tagName === "SELECT") return;
    if (ev.key === " ") { ev.preventDefault(); playing ? pause() : play(); }
    else if (ev.key === "ArrowRight") { ev.preventDefault(); ev.shiftKey ? stepWave(1) : stepInstant(1); }
    else if (ev.key === "ArrowLeft") { ev.preventDefault(); ev.shiftKey ? stepWave(-1) : stepInstant(-1); }
  });

  // -- hovering and the agent's events -----------------------------------------------
  function nearest(cx, cy) {
    let best = -1, bd = Math.max(R + 3, 6) ** 2;
    for (let a = 0; a < N; a++) {
      const d = (PX[a] - cx) ** 2 + (PY[a] - cy) ** 2;
      if (d <= bd) { bd = d; best = a; }
    }
    return best;
  }
  function where(ev) {
    const box = swarm.getBoundingClientRect();
    return [ev.clientX - box.left, ev.clientY - box.top];
  }
  swarm.addEventListener("mousemove", (ev) => {
    if (pinned) return;
    const a = nearest(...where(ev));
    if (a !== selected) { selected = a; draw(); }
  });
  swarm.addEventListener("click", (ev) => {
    const a = nearest(...where(ev));
    pinned = a >= 0; selected = a; draw();
  });
  const esc = (v) => String(v).replace(/[&<>"]/g, (c) => `&#${c.charCodeAt(0)};`);
  function waveText(e) {
    const w = EW[e];
    return w ? `${esc(ids[WI[w - 1]])} @ ${fmt(WS[w - 1])}` : "";
  }
  function showInfo() {
    const box = $("info");
    if (selected < 0) {
      box.innerHTML = "<p>Hover over an agent for its id, state and events; click to keep it.</p>";
      return;
    }
    const a = selected, first = AO[a], last = AO[a + 1];
    const until = instantsUpTo(T);
    let k = first, hi = last; // first of the agent's events after T
    while (k < hi) { const m = (k + hi) >> 1; if (EI[AE[m]] < until) k = m + 1; else hi = m; }
    const rows = [];
    for (let j = Math.max(first, k - 8); j < Math.min(last, k + 4); j++) {
      const e = AE[j], t = IT[EI[e]];
      const cls = t > T ? "later" : t > T - halo ? "now" : "";
      const from = ES[e] ? `from ${esc(ids[ES[e] - 1])}` : "";
      rows.push(`<tr class="${cls}"><td>${fmt(t)}</td><td>${KINDS[EK[e]]}</td>` +
        `<td>${from}</td><td>${waveText(e)}</td></tr>`);
    }
    box.innerHTML = `<p><b>agent ${esc(ids[a])}</b>: ${STATES[state[a]]} at t = ${fmt(T)}` +
      ` (${last - first} events; x ${+X[a].toPrecision(4)}, y ${+Y[a].toPrecision(4)})</p>` +
      (rows.length ? `<table><tr><td>time</td><td>event</td><td>sender</td><td>wave</td></tr>` +
        rows.join("") + "</table>" : "<p>no events</p>") + (pinned ? "<p>(click elsewhere to release)</p>" : "");
  }

  // -- legend and notes --------------------------------------------------------------
  function legendEntry(label, paint) {
    const row = document.createElement("div"), c = document.createElement("canvas");
    const span = document.createElement("span");
    paint(sized(c, 28, 16)); span.textContent = label; row.append(c, span); $("legend").appendChild(row);
  }
  const has = (kind) => { for (let e = 0; e < NE; e++) if (EK[e] === kind) return true; return false; };
  const dot = (colour) => (g) => { g.fillStyle = colour; g.beginPath(); g.arc(14, 8, 5, 0, 7); g.fill(); };
  legendEntry("inactive", dot(C.inactive));
  legendEntry("active", dot(C.active));
  legendEntry("refractory", dot(C.refractory));
  if (has(K("fail"))) legendEntry("failed", dot(C.failed));
  legendEntry(`broadcast (shown for ${HALO} step; longer while playing)`, (g) => {
    g.lineWidth = 2.5; g.strokeStyle = C.broadcast; g.beginPath(); g.arc(14, 8, 6, 0, 7); g.stroke();
    dot(C.refractory)(g);
  });
  if (has(HEAR)) legendEntry("ping heard", (g) => {
    g.strokeStyle = C.hear; g.globalAlpha = 0.6; g.beginPath(); g.moveTo(2, 8); g.lineTo(26, 8); g.stroke();
  });
  if (has(LOST)) legendEntry("ping lost", (g) => {
    g.lineWidth = 1.5; g.strokeStyle = C.lost; g.setLineDash([3, 3]); g.beginPath(); g.moveTo(2, 8); g.lineTo(26, 8); g.stroke();
  });
  if (ONE_WAY.length > ONE_WAY.reduce((s, v) => s + v, 0)) legendEntry("link", (g) => {
    g.strokeStyle = C.link; g.lineWidth = 1.5; g.beginPath(); g.moveTo(2, 8); g.lineTo(26, 8); g.stroke();
  });
  if (ONE_WAY.some((v) => v)) legendEntry("one-way link (pings go along the arrow)", (g) => {
    g.strokeStyle = C.one_way; g.fillStyle = C.one_way; g.setLineDash([4, 3]); g.beginPath();
    g.moveTo(2, 8); g.lineTo(20, 8); g.stroke(); g.beginPath(); g.moveTo(26, 8); g.lineTo(19, 4.5);
    g.lineTo(19, 11.5); g.fill();
  });
  if (metrics.length) legendEntry("current time (metric series)", (g) => {
    g.strokeStyle = "#d00000"; g.lineWidth = 1.5; g.beginPath(); g.moveTo(14, 1); g.lineTo(14, 15); g.stroke();
  });
  const notes = D.notes.slice();
  if (D.layout !== "positions") $("title").textContent += ` (the topology has no positions: agents placed by a ${D.layout})`;
  if (D.metrics.length > metrics.length) notes.push(`${D.metrics.length - metrics.length} metric series not drawn`);
  if (notes.length) { $("notes").hidden = false; $("notes").textContent = "Not shown whole: " + notes.join("; ") + "."; }

  // -- opening -----------------------------------------------------------------------
  function fromHash() {
    const m = /(?:^#|&)t=([^&]*)/.exec(location.hash);
    return m ? Number(decodeURIComponent(m[1])) : 0;
  }
  window.addEventListener("hashchange", () => { pause(); seek(fromHash(), true); });
  seek(fromHash(), true);

  window.replay = {
    agents: ids,
    end: END,
    nEvents: NE,
    notes: notes,
    canvas: swarm,
    series: series,
    seek: (t) => { pause(); return seek(t); },
    time: () => T,
    play: play,
    pause: pause,
    playing: () => playing,
    stepInstant: stepInstant,
    stepWave: stepWave,
    stateAt: (t) => Array.from(statesAtPos(eventsUpTo(t), new Uint8Array(N)), (s) => STATES[s]),
    agentPixel: (id) => {
      const a = indexOf.get(String(id));
      return a === undefined ? null : { x: PX[a] * dpr, y: PY[a] * dpr, radius: R * dpr };
    },
    haloPixel: (id) => {
      const a = indexOf.get(String(id));
      return a === undefined ? null : { x: (PX[a] + R + 3.5) * dpr, y: PY[a] * dpr };
    },
    cursorX: () => (Math.round(tx(T)) - 1) * dpr, // first pixel of the band
    select: (id) => { const a = indexOf.get(String(id)); selected = a === undefined ? -1 : a; pinned = selected >= 0; draw(); },
    info: () => $("info").textContent,
    loadMs: 0,
    frames: () => frames,
    drawMs: () => drawMs,
  };
  window.replay.loadMs = performance.now() - started;
})();
