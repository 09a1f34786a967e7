// hexcpg dashboard: one WebSocket, plain <canvas> plots, nothing fetched from elsewhere; the 3D
// view is view3d.js (three.js). The server computes every point (hexcpg's kinematics); this file
// only draws and sends commands.
"use strict";
(function () {
  const LEGS = ["L1", "L2", "L3", "R3", "R2", "R1"];
  const COLORS = ["#d62728", "#ff7f0e", "#bcbd22", "#2ca02c", "#17becf", "#1f77b4"];
  const WINDOW_S = 6.0;
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);
  const echo = params.get("echo") === "1";
  const token = params.get("token");
  const state = {
    last: null, frames: 0, hello: null, errors: [], summary: null, hist: [], acks: 0, lastAck: null, connected: false,
    control: null, walking: false, notes: [],
  };
  window.hexcpg = state;
  // the token leaves the address bar (and so the history, a shared screen, a copied link) once
  // loaded: the WebSocket below carries it, and the cookie the server set carries it on a reload
  if (token !== null) {
    params.delete("token");
    const rest = params.toString();
    history.replaceState(history.state, "", location.pathname + (rest ? "?" + rest : "") + location.hash);
  }

  const wsUrl = (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" +
    (token !== null ? "?token=" + encodeURIComponent(token) : "");
  const ws = new WebSocket(wsUrl);
  state.send = (obj) => ws.send(JSON.stringify(obj));
  ws.onopen = () => { state.connected = true; $("conn").textContent = "online"; $("conn").className = "good"; };
  // the heartbeat (hello's beat_interval_s): the server stops a walk when a page falls silent
  const beat = new Worker("static/beat.js");
  beat.onmessage = () => { if (ws.readyState === WebSocket.OPEN) state.send({ beat: true }); };
  ws.onclose = () => { beat.terminate(); state.connected = false; $("conn").textContent = "offline"; $("conn").className = "bad"; };
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "tick") onTick(m);
    else if (m.type === "replay") onReplay(m);
    else if (m.type === "hello") onHello(m);
    else if (m.type === "status") { setWalking(m.walking); if (m.failed) message("walk failed: " + m.failed); }
    else if (m.type === "control") onControl(m);
    else if (m.type === "summary") onSummary(m);
    else if (m.type === "ack") { state.acks += 1; state.lastAck = m; }
    else if (m.type === "error") message(m.message);
  };

  // one page controls the walk; the others watch, and take control only with the button
  function onControl(c) {
    const had = state.control && state.control.you;
    state.control = c;
    const box = $("control"), take = $("take-control");
    if (c.you) box.textContent = "this page controls this walk";
    else if (c.controller === null) box.textContent = "no page controls this walk";
    else box.textContent = `another page (page ${c.controller}) controls this walk`;
    box.className = "live-only" + (c.you ? "" : " watching");
    take.hidden = c.you;
    $("controls").classList.toggle("watching", !c.you);
    for (const el of document.querySelectorAll("#controls button, #controls input")) {
      if (el.id !== "take-control" && el.id !== "stop") el.disabled = !c.you;
    }
    if (had && !c.you) note("this page lost control: " + (c.why || "another page took it"));
    else if (c.why) note(c.why);
  }

  function showMessage(text, cls) {
    const li = document.createElement("li");
    li.textContent = text;
    li.className = cls;
    $("messages").prepend(li);
  }
  function message(text) { state.errors.push(text); showMessage(text, "error"); }  // the server's error replies
  function note(text) { state.notes.push(text); showMessage(text, "note"); }  // who controls

  function setWalking(on) {
    state.walking = on;
    $("walking").textContent = on ? "walking" : "standing";
  }

  function onHello(h) {
    state.hello = h;
    if (h.mode === "live") onControl(h.control);
    beat.postMessage(1e3 * h.beat_interval_s);
    document.body.className = h.mode;
    $("backend").textContent = h.backend;
    setWalking(h.walking);
    const rb = h.robot, models = [...new Set(rb.servos)].join(", ");
    $("loads-caption").textContent = `joint loads |N m| (joints 1-${rb.joints_per_leg} per leg; ` +
      `full scale: the ${models} stall torque ${Math.max(...rb.stall_torque_nm)} N m)`;
    const box = $("gaits");
    box.textContent = "";
    for (const g of h.gaits) {
      const b = document.createElement("button");
      b.textContent = g;
      b.id = "gait-" + g;
      b.className = "gait";
      b.onclick = () => state.send({ gait: g });
      b.disabled = !(state.control && state.control.you);
      box.appendChild(b);
    }
    const c = h.config;
    if (c.period !== null) $("period").value = c.period;
    if (c.step_length !== null) $("step-length").value = c.step_length;
    $("heading").value = c.heading;
    $("yaw-rate").value = c.yaw_rate;
    if (h.summary) onSummary(h.summary);
    if (h.mode === "replay") {
      const s = $("slider");
      s.min = h.replay.t0; s.max = h.replay.t1; s.step = "any"; s.value = h.replay.t0;
      $("replay-file").textContent = h.replay.file;
      state.send({ seek: h.replay.t0 });
    }
  }

  $("walk").onclick = () => state.send({ walk: true });
  $("take-control").onclick = () => state.send({ control: true });
  // STOP works from every page: on a watching page it takes control first (the page that had
  // it is told), then stops
  $("stop").onclick = () => {
    if (!(state.control && state.control.you)) state.send({ control: true });
    state.send({ stop: true });
  };
  const numeric = { heading: "heading", "yaw-rate": "yaw_rate", period: "period", "step-length": "step_length" };
  for (const [id, key] of Object.entries(numeric)) {
    $(id).onchange = () => {
      const v = parseFloat($(id).value);
      if (Number.isFinite(v)) state.send({ [key]: v });
    };
  }
  $("slider").oninput = () => state.send({ seek: parseFloat($("slider").value) });
  let timer = null;
  $("play").onclick = () => {
    if (timer) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
    $("play").textContent = "pause";
    timer = setInterval(() => {
      const s = $("slider");
      const t = parseFloat(s.value) + 0.04;
      if (t > parseFloat(s.max)) { clearInterval(timer); timer = null; $("play").textContent = "play"; return; }
      s.value = t;
      state.send({ seek: t });
    }, 40);
  };

  function push(f) {
    state.hist.push({ t: f.t, y: f.y, stance: f.contact, rpy: f.rpy, margin: f.margin });
    while (state.hist.length && state.hist[0].t < f.t - WINDOW_S) state.hist.shift();
  }

  function onTick(f) {
    state.frames += 1;
    state.last = f;
    if (echo) ws.send(JSON.stringify({ echo: f.ts }));
    push(f);
    show(f);
    if (state.view3d && state.view3d.frame) state.view3d.frame(f);
    if (f.live) showLive(f.live);
  }

  function onReplay(f) {
    state.last = f;
    state.frames += 1;
    const h = f.hist;
    state.hist = h.t.map((t, i) => ({
      t: t, y: h.y[i], stance: h.contact[i], rpy: h.rpy[i][0] === null ? null : h.rpy[i], margin: h.margin[i][0],
    }));
    $("slider-t").textContent = f.t.toFixed(2);
    show(f);
    if (state.view3d && state.view3d.frame) state.view3d.frame(f);
  }

  const fmt = (v, d) => (v === null || v === undefined ? "-" : v.toFixed(d));

  function show(f) {
    $("ro-t").textContent = f.t.toFixed(3);
    $("gait").textContent = f.gait;
    for (const b of document.querySelectorAll("button.gait")) b.classList.toggle("on", b.id === "gait-" + f.gait);
    LEGS.forEach((leg, i) => {
      $("ro-y-" + leg).textContent = fmt(f.y[i], 4);
      $("ro-c-" + leg).textContent = f.contact[i] ? "down" : "up";
    });
    $("ro-margin").textContent = fmt(f.margin, 4);
    $("ro-roll").textContent = f.rpy ? fmt(f.rpy[0], 4) : "-";
    $("ro-pitch").textContent = f.rpy ? fmt(f.rpy[1], 4) : "-";
    $("ro-yaw").textContent = f.rpy ? fmt(f.rpy[2], 4) : "-";
    $("ro-heading").textContent = fmt(f.heading, 4);
    $("ro-yaw-rate").textContent = fmt(f.yaw_rate, 4);
    requestDraw();
  }

  function showLive(live) {
    LEGS.forEach((leg) => { $("ro-d-" + leg).textContent = fmt(live.duty[leg], 2); });
    if (!state.summary) {
      $("summary").textContent = `live: ${live.ticks} ticks; margin min ${live.margin_min_m === null ? "-" :
        (1e3 * live.margin_min_m).toFixed(1)} mm; peak load ${live.load_max_nm.toFixed(3)} N m`;
    }
  }

  function onSummary(s) {
    state.summary = s;
    const r = s.run;
    const lines = [
      `${r.ticks} ticks (${r.duration_s.toFixed(2)} s) on ${r.backend}: ${r.reason}`,
      `ended ${r.held ? "in a HOLD" : "at the stand"}` + (s.stop ? ` (stop seen: ${s.stop.reason})` : ""),
      `rate ${r.achieved_hz.toFixed(1)} Hz, jitter ${r.jitter_ms.toFixed(2)} ms, ${r.overruns} overruns`,
      `margin min ${s.figures.margin_min_m === null ? "-" : (1e3 * s.figures.margin_min_m).toFixed(1)} mm, ` +
        `peak load ${s.figures.load_max_nm.toFixed(3)} N m`,
      "duty (last cycle): " + LEGS.map((l) => `${l} ${fmt(s.figures.duty[l], 2)}`).join(", "),
    ];
    if (s.sim) {
      lines.push(`MuJoCo: speed ${fmt(s.sim.speed_mps, 4)} m/s (ideal ${fmt(s.sim.ideal_speed_mps, 4)}), ` +
        `roll max ${fmt(s.sim.roll_max_deg, 1)} deg, pitch max ${fmt(s.sim.pitch_max_deg, 1)} deg, fell ${s.sim.fell}`);
    }
    const box = $("summary");
    box.textContent = "";
    for (const l of lines) { const p = document.createElement("div"); p.textContent = l; box.appendChild(p); }
  }

  // -- drawing ------------------------------------------------------------------------------
  let pending = false;
  function requestDraw() {
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => { pending = false; drawAll(); });
  }

  function drawAll() {
    const f = state.last;
    if (!f) return;
    drawLines($("cpg"), state.hist.map((h) => h.y), COLORS, null);
    drawGait($("gaitdiag"));
    drawLines($("rpy"), state.hist.map((h) => (h.rpy ? h.rpy.map((v) => v * 180 / Math.PI) : [null, null, null])),
      ["#d62728", "#2ca02c", "#1f77b4"], ["roll", "pitch", "yaw"]);
    drawLines($("margin"), state.hist.map((h) => [h.margin === null ? null : 1e3 * h.margin]), ["#333"], null);
    drawLoads($("loads"), f.load);
  }

  function axes(c, t0, t1) {
    const g = c.getContext("2d");
    g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
    g.strokeStyle = "#ccc"; g.strokeRect(30, 5, c.width - 35, c.height - 20);
    g.fillStyle = "#555"; g.font = "10px sans-serif";
    g.fillText(t0.toFixed(1) + " s", 30, c.height - 3);
    g.fillText(t1.toFixed(1) + " s", c.width - 40, c.height - 3);
    return g;
  }

  function drawLines(c, series, colors, names) {
    const h = state.hist;
    if (!h.length) return;
    const t0 = h[0].t, t1 = Math.max(h[h.length - 1].t, t0 + 1e-3);
    const g = axes(c, t0, t1);
    let lo = Infinity, hi = -Infinity;
    for (const row of series) for (const v of row) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!Number.isFinite(lo)) { g.fillText("not measured by this backend", 40, 25); return; }
    if (hi - lo < 1e-6) { hi += 0.5; lo -= 0.5; }
    const X = (t) => 30 + (c.width - 35) * (t - t0) / (t1 - t0);
    const Y = (v) => 5 + (c.height - 20) * (1 - (v - lo) / (hi - lo));
    g.fillText(hi.toPrecision(3), 0, 12); g.fillText(lo.toPrecision(3), 0, c.height - 16);
    const n = series[0].length;
    for (let k = 0; k < n; k++) {
      g.strokeStyle = colors[k % colors.length]; g.lineWidth = 1.5; g.beginPath();
      let on = false;
      series.forEach((row, i) => {
        const v = row[k];
        if (v === null) { on = false; return; }
        if (on) g.lineTo(X(h[i].t), Y(v)); else g.moveTo(X(h[i].t), Y(v));
        on = true;
      });
      g.stroke();
      if (names) { g.fillStyle = colors[k]; g.fillText(names[k], c.width - 40, 15 + 12 * k); }
    }
  }

  function drawGait(c) {
    const h = state.hist;
    if (!h.length) return;
    const t0 = h[0].t, t1 = Math.max(h[h.length - 1].t, t0 + 1e-3);
    const g = axes(c, t0, t1);
    const rowH = (c.height - 20) / 6;
    const X = (t) => 30 + (c.width - 35) * (t - t0) / (t1 - t0);
    LEGS.forEach((leg, k) => {
      g.fillStyle = "#555"; g.fillText(leg, 5, 5 + rowH * (k + 0.7));
      g.fillStyle = "#111";
      for (let i = 0; i + 1 < h.length; i++) {
        if (h[i].stance[k]) g.fillRect(X(h[i].t), 6 + rowH * k, Math.max(1, X(h[i + 1].t) - X(h[i].t) + 0.5), rowH - 2);
      }
    });
  }

  function drawLoads(c, load) {
    const g = c.getContext("2d");
    g.fillStyle = "#fff"; g.fillRect(0, 0, c.width, c.height);
    g.fillStyle = "#555"; g.font = "10px sans-serif";
    if (!load) { g.fillText("not measured by this backend", 40, 25); return; }
    const rb = state.hello.robot, nj = rb.joints_per_leg;  // from the description: 3 or 4
    const full = Math.max(...rb.stall_torque_nm);  // N m, the servo catalogue's stall torque
    const base = c.height - 18, top = 8, bw = (c.width - 40) / (6 * nj);
    g.strokeStyle = "#c00"; g.beginPath(); g.moveTo(30, top); g.lineTo(c.width, top); g.stroke();
    g.fillText(String(full), 5, top + 4); g.fillText("0", 5, base);
    LEGS.forEach((leg, i) => {
      for (let j = 0; j < nj; j++) {
        const v = load[i][j];
        const x = 32 + (i * nj + j) * bw;
        if (v !== null) {
          const hgt = Math.min(1, Math.abs(v) / full) * (base - top);
          g.fillStyle = COLORS[i]; g.fillRect(x, base - hgt, bw - 2, hgt);
        }
      }
      g.fillStyle = "#555"; g.fillText(leg, 32 + i * nj * bw + bw, c.height - 4);
    });
  }
})();
