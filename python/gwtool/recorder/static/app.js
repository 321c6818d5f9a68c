// gwtool demonstration recorder page: keys and buttons become POSTs to the local server, applied in
// order one at a time; each answer carries the new state and both images, so a press costs one round trip.
"use strict";

const $ = (id) => document.getElementById(id);
const KEYS = {
  ArrowUp: "forward", ArrowDown: "backward", ArrowRight: "rotate", " ": "rotate",
  Enter: "start", s: "start", Escape: "abort", a: "abort", f: "finish", q: "finish",
};
const COMMANDS = new Set(["forward", "backward", "rotate"]);
// the server accepts POSTs only with the session token it wrote into this page (no other site has it)
const TOKEN = document.querySelector('meta[name="gwtool-token"]').content;
const MAX_QUEUE = 2;   // held keys auto-repeat; beyond this many waiting presses a repeat is dropped

let state = null;
let receivedAt = 0;
let queue = [];
let busy = false;

function render(s) {
  state = s;
  receivedAt = performance.now();
  $("phantom").textContent = "phantom " + s.phantom;
  $("operator").textContent = s.operator ? "operator " + s.operator : "";
  $("status").textContent = s.status;
  $("status").className = "status " + s.status;
  $("target").textContent = s.target || "-";
  $("step").textContent = String(s.step);
  $("last-command").textContent = s.last_command || "-";
  $("subgoals").textContent = String(s.subgoals_reached);
  if (s.view_png) { $("view").src = s.view_png; $("view").dataset.frame = String(s.frame_id); }
  if (s.window_png) { $("window").src = s.window_png; $("window").dataset.frame = String(s.frame_id); }
  const ul = $("progress");
  ul.replaceChildren(...Object.entries(s.progress).map(([t, [done, quota]]) => {
    const li = document.createElement("li");
    li.textContent = `${t}: ${done} / ${quota}`;
    return li;
  }));
  let msg = "";
  if (s.last_result) {
    const r = s.last_result;
    const how = r.aborted ? "aborted" : r.success ? "reached the goal" : `ended (${r.terminal_reason || "no goal"})`;
    msg = `Last episode (${r.target}) ${how} after ${r.steps} steps: saved ${r.file}. `;
  }
  if (s.status === "ready") msg += `Press Enter to start the next episode (target ${s.target}).`;
  if (s.status === "finished") msg += "Recording finished; you may close this page.";
  $("message").textContent = msg;
  tick();
}

function tick() {
  if (!state) return;
  const extra = state.status === "running" ? (performance.now() - receivedAt) / 1000 : 0;
  $("elapsed").textContent = (state.elapsed_s + extra).toFixed(1) + " s";
}

async function send(op, t0) {
  const path = COMMANDS.has(op) ? "/api/command" : "/api/" + op;
  const body = COMMANDS.has(op) ? JSON.stringify({ action: op }) : "{}";
  try {
    const res = await fetch(path, { method: "POST", headers: { "Content-Type": "application/json", "X-Gwtool-Token": TOKEN }, body });
    const data = await res.json();
    if (!res.ok) { $("message").textContent = data.error || res.statusText; return; }
    render(data);
    // key press (queue wait included) to both new frames decoded and ready to paint
    await Promise.all([$("view").decode(), $("window").decode()]).catch(() => {});
    $("latency").textContent = Math.round(performance.now() - t0) + " ms";
  } catch (err) {
    $("status").textContent = "server stopped";
    $("status").className = "status finished";
  }
}

async function pump() {
  if (busy) return;
  busy = true;
  while (queue.length) {
    const [op, t0] = queue.shift();
    await send(op, t0);
  }
  busy = false;
}

function enqueue(op, repeat) {
  if (repeat && queue.length >= MAX_QUEUE) return;
  queue.push([op, performance.now()]);
  pump();
}

document.addEventListener("keydown", (ev) => {
  const op = KEYS[ev.key];
  if (!op || ev.ctrlKey || ev.metaKey || ev.altKey) return;
  ev.preventDefault();
  enqueue(op, ev.repeat);
});

for (const btn of document.querySelectorAll("button[data-op]")) {
  btn.addEventListener("click", (ev) => { ev.currentTarget.blur(); enqueue(btn.dataset.op, false); });
}

setInterval(tick, 100);
fetch("/api/state?images=1").then((r) => r.json()).then(render).catch(() => {
  $("status").textContent = "server stopped";
});
