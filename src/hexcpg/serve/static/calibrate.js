// hexcpg calibrate --dashboard: each prompt with a done and a stop button, the asked leg joint by
// joint, and the 3D view (view3d.js) of the pose the servos read beside the pose asked (its
// ghost). The server reads the servos and computes every angle; this file only shows and answers.
"use strict";
(function () {
  const LEGS = ["L1", "L2", "L3", "R3", "R2", "R1"];
  const $ = (id) => document.getElementById(id);
  const params = new URLSearchParams(location.search);
  const token = params.get("token");
  const state = { ask: null, pose: null, done: null, errors: [], answered: 0, connected: false };
  window.hexcpg = state;  // view3d.js draws state.last and takes later frames through state.view3d.frame
  if (token !== null) {  // as the dashboard: the token leaves the address bar once loaded
    params.delete("token");
    const rest = params.toString();
    history.replaceState(history.state, "", location.pathname + (rest ? "?" + rest : "") + location.hash);
  }
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws" +
    (token !== null ? "?token=" + encodeURIComponent(token) : ""));
  ws.onopen = () => { state.connected = true; $("conn").textContent = "online"; $("conn").className = "good"; };
  ws.onclose = () => { state.connected = false; $("conn").textContent = "offline"; $("conn").className = "bad"; enable(false); };

  const deg = (rad) => (rad === null || rad === undefined ? null : rad * 180 / Math.PI);
  const fmt = (v) => (v === null ? "-" : v.toFixed(1));
  function enable(on) { $("ok").disabled = $("quit").disabled = !on; }
  function message(text) { const li = document.createElement("li"); li.textContent = text; $("messages").prepend(li); }

  function onAsk(m) {
    state.ask = m;
    $("n").textContent = String(m.n);
    $("prompt").textContent = m.text.replace(/; then press Enter$|, then press Enter$/, "; then press done");
    $("leg-caption").textContent = `${LEGS[m.leg]}, joint by joint, deg (asked: the pose of the prompt)`;
    enable(true);
  }

  function onPose(m) {
    if (!state.ask || m.n !== state.ask.n) return;
    state.pose = m;
    const leg = state.ask.leg, table = $("joints");
    while (table.rows.length > 1) table.deleteRow(1);
    m.ghost[leg].forEach((asked, k) => {
      const row = table.insertRow();
      row.id = `joint-${k + 1}`;
      if (state.ask.joint === k) row.className = "asked";
      const moved = m.moved ? deg(m.moved[k]) : null;
      for (const text of [`${k + 1}`, fmt(deg(asked)), fmt(deg(m.q[leg][k])), fmt(moved)]) row.insertCell().textContent = text;
    });
    const frame = { t: m.n, q: m.q, ghost: m.ghost, legs: m.legs, contact: [0, 0, 0, 0, 0, 0], rpy: null, support: [] };
    state.last = frame;
    if (state.view3d && state.view3d.frame) state.view3d.frame(frame);
  }

  function answer(text) {
    if (!state.ask || ws.readyState !== WebSocket.OPEN) return;
    enable(false);  // until the next prompt
    state.answered += 1;
    ws.send(JSON.stringify({ answer: text, n: state.ask.n }));
  }
  $("ok").addEventListener("click", () => answer("ok"));
  $("quit").addEventListener("click", () => answer("quit"));

  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "ask") onAsk(m);
    else if (m.type === "pose") onPose(m);
    else if (m.type === "done") { state.done = m; enable(false); $("prompt").textContent = m.text; }
    else if (m.type === "error") { state.errors.push(m.message); message(m.message); }
  };
})();
