"""The recorder's web page (``ilkit.collect.web``): one self-contained HTML file, no outside resources.

The page draws each frame on a canvas (pixelated, as the window scales it) with the overlay panel beside
it, and runs two loops: one long-polls ``/frame?after=N``; the other posts the queued keyboard, mouse
and wheel events with the first gamepad's state (Gamepad API, polled) to ``/input`` at least every 20 ms,
one post in flight at a time so events arrive in order, and draws the overlay lines it gets back.
Key auto-repeat is dropped; losing focus lets go of everything; pointer positions are sent in CSS pixels
with the canvas's shown size, so the server maps them to frame pixels whatever the scaling.
"""

from __future__ import annotations

import json
from typing import Any

PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>ilkit record</title>
<style>
body { margin: 0; padding: 8px; background: #18181c; color: #e6e6e6; font: 14px/20px monospace; display: flex; gap: 12px; }
canvas { image-rendering: pixelated; background: #000; cursor: crosshair; outline: none; touch-action: none; }
#side { min-width: 290px; }
#panel div { white-space: pre; }
#panel .hi, #status { color: #fac85a; }
#panel span.c0 { display: inline-block; min-width: 110px; }
#status { min-height: 20px; }
</style></head>
<body>
<canvas id="view" tabindex="0"></canvas>
<div id="side"><div id="status">connecting...</div><div id="panel"></div><div id="pad"></div></div>
<script>
"use strict";
const C = __CONFIG__;
const canvas = document.getElementById("view"), ctx = canvas.getContext("2d");
const panel = document.getElementById("panel"), statusEl = document.getElementById("status"), padEl = document.getElementById("pad");
const client = Math.random().toString(36).slice(2) + Date.now().toString(36);
const queue = [];
let wake = null, active = true, seq = 0, shownLines = "";
document.title = C.title;
canvas.width = C.w; canvas.height = C.h;

function url(path, query) {
  const q = [query, C.token ? "token=" + encodeURIComponent(C.token) : ""].filter(Boolean).join("&");
  return path + (q ? "?" + q : "");
}
function sleep(ms) { return new Promise(r => setTimeout(r, ms)); }
function push(ev) {
  const last = queue[queue.length - 1];
  if (ev.t === "move" && last && last.t === "move") queue[queue.length - 1] = ev; else queue.push(ev);
  if (wake) { wake(); wake = null; }
}
function nextEvent(ms) { return new Promise(r => { wake = r; setTimeout(r, ms); }); }
function status(text) { if (statusEl.textContent !== text) statusEl.textContent = text; }

function fit() {
  const s = Math.max(0.25, Math.min(C.scale, (innerWidth - 330) / C.w, (innerHeight - 16) / C.h));
  canvas.style.width = (C.w * s) + "px"; canvas.style.height = (C.h * s) + "px";
}
addEventListener("resize", fit); fit();

function drawLines(lines) {
  const text = lines.join("\\n");
  if (text === shownLines) return;
  shownLines = text;
  panel.replaceChildren(...lines.map(line => {
    const div = document.createElement("div");
    if (line.startsWith("!")) { div.className = "hi"; line = line.slice(1); }
    line.split("\\t").slice(0, 2).forEach((part, k) => {
      const span = document.createElement("span"); span.className = "c" + k; span.textContent = part || " "; div.appendChild(span);
    });
    return div;
  }));
}

addEventListener("keydown", e => {
  if (e.ctrlKey || e.metaKey) return;  // the browser's own shortcuts
  e.preventDefault();
  if (!e.repeat) push({t: "down", key: e.key, code: e.code});
});
addEventListener("keyup", e => { if (!(e.ctrlKey || e.metaKey)) e.preventDefault(); push({t: "up", key: e.key, code: e.code}); });
addEventListener("blur", () => push({t: "release"}));
document.addEventListener("visibilitychange", () => { if (document.hidden) push({t: "release"}); });

function at(e) {
  const r = canvas.getBoundingClientRect();
  return {t: "move", x: e.clientX - r.left, y: e.clientY - r.top, w: r.width, h: r.height};
}
canvas.addEventListener("pointermove", e => push(at(e)));
canvas.addEventListener("pointerdown", e => {
  canvas.focus(); canvas.setPointerCapture(e.pointerId); e.preventDefault();
  push(at(e)); push({t: "button", b: e.button, down: true});
});
canvas.addEventListener("pointerup", e => { push(at(e)); push({t: "button", b: e.button, down: false}); });
canvas.addEventListener("pointerleave", () => push({t: "leave"}));
canvas.addEventListener("contextmenu", e => e.preventDefault());
canvas.addEventListener("wheel", e => {
  e.preventDefault();
  const notches = e.deltaMode === 1 ? e.deltaY / 3 : e.deltaMode === 2 ? e.deltaY : e.deltaY / 100;
  push({t: "wheel", clicks: -notches});
}, {passive: false});

function gamepad() {
  for (const p of (navigator.getGamepads ? navigator.getGamepads() : [])) {
    if (p && p.connected) {
      padEl.textContent = "gamepad: " + p.id.slice(0, 36);
      return {axes: Array.from(p.axes), buttons: Array.from(p.buttons, b => b.value)};
    }
  }
  padEl.textContent = "";
  return null;
}

async function inputLoop() {
  let hello = true;
  while (active) {
    const t0 = performance.now();
    try {
      const events = queue.splice(0);
      const r = await fetch(url("input"), {method: "POST", headers: {"Content-Type": "application/json"},
                                           body: JSON.stringify({client, hello, events, pad: gamepad()})});
      if (!r.ok) throw new Error("HTTP " + r.status);
      hello = false;
      const a = await r.json();
      if (!a.active) { active = false; status("another page took over this recorder: reload to take it back"); return; }
      drawLines(a.lines);
      status(seq ? "" : "waiting for the first frame...");
    } catch (err) {
      status("the recorder is not answering (" + err.message + "): it ended, or the tunnel dropped");
      await sleep(500);
    }
    await nextEvent(Math.max(0, 20 - (performance.now() - t0)));
  }
}

async function frameLoop() {
  while (active) {
    try {
      const r = await fetch(url("frame", "after=" + seq));
      if (r.status === 200) {
        const bitmap = await createImageBitmap(await r.blob());
        ctx.drawImage(bitmap, 0, 0, C.w, C.h); bitmap.close();
        seq = +r.headers.get("X-Seq");
        canvas.dataset.seq = seq;
      } else if (r.status !== 204) throw new Error("HTTP " + r.status);
    } catch (err) { await sleep(500); }
  }
}
inputLoop(); frameLoop(); canvas.focus();
</script></body></html>
"""


def page(config: dict[str, Any]) -> str:
    """The page for ``config`` (title, frame w and h, scale, token), embedded as JSON safe inside a script."""
    return PAGE.replace("__CONFIG__", json.dumps(config).replace("</", "<\\/"))
