//! `replay.html`: one self-contained page (no network, the run's trace inlined as JSON) that
//! plays the run in any browser: play/pause, a scrub bar, robots moving, fires growing and
//! going out, a line from each assigned robot to its fire. The current tick is in the element
//! with id `tick`; `#t=N` at the end of the URL opens the page at tick N.

use serde::Serialize;

use crate::render::{fire_colour, robot_colour};
use crate::report::Report;
use crate::trace::{Trace, TraceFrame};
use crate::world::World;

/// What the page's script reads.
#[derive(Serialize)]
struct PageData<'a> {
    title: String,
    dt: f64,
    arena: [f64; 2],
    walls: Vec<[f64; 4]>,
    robot_types: Vec<(String, &'static str)>,
    fire_types: Vec<(String, &'static str)>,
    robot_type: Vec<usize>,
    stride: u32,
    frames: &'a [TraceFrame],
    assignments: &'a [(usize, Vec<i64>)],
}

/// The page's title for a run.
pub fn title(report: &Report) -> String {
    format!(
        "{} — seed {}, {} robots, {} ticks, {}: prevented {:.1} %",
        report.scenario,
        report.seed,
        report.robots,
        report.ticks,
        report.policy,
        100.0 * report.prevented_fraction
    )
}

/// The page for a run: its world (for the arena and the types), a title, its trace.
pub fn replay_html(world: &World, title: &str, trace: &Trace) -> String {
    let scenario = world.scenario();
    let arena = scenario.arena();
    let data = PageData {
        title: title.to_string(),
        dt: scenario.dt(),
        arena: [arena.width, arena.height],
        walls: scenario
            .obstacles()
            .iter()
            .map(|w| [w.a.x, w.a.y, w.b.x, w.b.y])
            .collect(),
        robot_types: scenario
            .fleet()
            .types
            .iter()
            .enumerate()
            .map(|(i, t)| (t.name.clone(), robot_colour(i)))
            .collect(),
        fire_types: scenario
            .fire_types()
            .iter()
            .enumerate()
            .map(|(i, t)| (t.name.clone(), fire_colour(i)))
            .collect(),
        robot_type: world.robots().iter().map(|r| r.robot_type).collect(),
        stride: trace.stride,
        frames: &trace.frames,
        assignments: &trace.assignments,
    };
    // Inlined in a <script>: no `</` may end it early.
    let json = serde_json::to_string(&data)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/");
    let title = escape(&data.title);
    PAGE.replace("{{TITLE}}", &title).replace("{{DATA}}", &json)
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

const PAGE: &str = r##"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{{TITLE}}</title>
<style>
  body { font-family: sans-serif; margin: 16px; color: #222; background: #fafafa; }
  h1 { font-size: 18px; margin: 0 0 8px 0; }
  #controls { display: flex; align-items: center; gap: 12px; margin: 8px 0; }
  #scrub { flex: 1; }
  #play { width: 90px; }
  canvas { background: #fbfbf7; border: 1px solid #333; max-width: 100%; }
  #legend span { margin-right: 14px; white-space: nowrap; }
  .dot { display: inline-block; width: 10px; height: 10px; border-radius: 50%; margin-right: 4px; }
</style>
</head>
<body>
<h1>{{TITLE}}</h1>
<div id="controls">
  <button id="play" type="button">&#9654; play</button>
  <input id="scrub" type="range" min="0" max="0" value="0" step="1" aria-label="tick">
  <span>tick <span id="tick">0</span> / <span id="last">0</span></span>
  <span id="info"></span>
</div>
<canvas id="arena" width="1000" height="800"></canvas>
<div id="legend"></div>
<script>
"use strict";
const RUN = {{DATA}};
const canvas = document.getElementById("arena");
const ctx = canvas.getContext("2d");
const tickEl = document.getElementById("tick");
const scrub = document.getElementById("scrub");
const playBtn = document.getElementById("play");
const info = document.getElementById("info");
const frames = RUN.frames;
const lastTick = frames[frames.length - 1].tick;
const margin = 20;
const scale = Math.min((canvas.width - 2 * margin) / RUN.arena[0], (canvas.height - 2 * margin) / RUN.arena[1]);
canvas.height = Math.ceil(RUN.arena[1] * scale + 2 * margin);
const X = (x) => margin + x * scale;
const Y = (y) => canvas.height - margin - y * scale;
let current = 0;
let timer = null;

scrub.max = String(frames.length - 1);
document.getElementById("last").textContent = String(lastTick);

// The frame shown at tick t: the last one recorded at or before it.
function frameAt(t) {
  let lo = 0, hi = frames.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (frames[mid].tick <= t) lo = mid; else hi = mid - 1;
  }
  return lo;
}

function assignmentAt(k) {
  let orders = null;
  for (const [frame, o] of RUN.assignments) {
    if (frame <= k) orders = o; else break;
  }
  return orders;
}

function colourAlpha(hex, a) {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${a})`;
}

function draw(k) {
  const f = frames[k];
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.strokeStyle = "#333"; ctx.lineWidth = 2;
  ctx.strokeRect(X(0), Y(RUN.arena[1]), RUN.arena[0] * scale, RUN.arena[1] * scale);
  const fires = new Map();
  for (let i = 0; i < f.fires.length; i += 6) {
    const [id, type, x, y, r, q] = f.fires.slice(i, i + 6);
    fires.set(id, [x / 10, y / 10]);
    const colour = (RUN.fire_types[type] || ["?", "#ff7f00"])[1];
    ctx.beginPath();
    ctx.arc(X(x / 10), Y(y / 10), Math.max(3, (r / 10) * scale), 0, 2 * Math.PI);
    ctx.fillStyle = colourAlpha(colour, 0.25 + 0.6 * q / 1000);
    ctx.fill();
    ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.stroke();
  }
  ctx.strokeStyle = "#1f3fff"; ctx.lineWidth = 4; ctx.lineCap = "round";
  for (const [ax, ay, bx, by] of RUN.walls) {
    ctx.beginPath(); ctx.moveTo(X(ax), Y(ay)); ctx.lineTo(X(bx), Y(by)); ctx.stroke();
  }
  const orders = assignmentAt(k);
  const n = f.robots.length / 3;
  if (orders) {
    ctx.lineWidth = 1;
    for (let i = 0; i < n; i++) {
      const target = fires.get(orders[i]);
      if (orders[i] < 0 || !target || f.robots[3 * i + 2] !== 0) continue;
      const colour = RUN.robot_types[RUN.robot_type[i]][1];
      ctx.strokeStyle = colourAlpha(colour, 0.5);
      ctx.beginPath();
      ctx.moveTo(X(f.robots[3 * i] / 10), Y(f.robots[3 * i + 1] / 10));
      ctx.lineTo(X(target[0]), Y(target[1]));
      ctx.stroke();
    }
  }
  for (let i = 0; i < n; i++) {
    const x = X(f.robots[3 * i] / 10), y = Y(f.robots[3 * i + 1] / 10), state = f.robots[3 * i + 2];
    const colour = RUN.robot_types[RUN.robot_type[i]][1];
    ctx.beginPath(); ctx.arc(x, y, 4, 0, 2 * Math.PI);
    if (state === 0) { ctx.fillStyle = colour; ctx.fill(); }
    else if (state === 1) { ctx.fillStyle = "#fff"; ctx.fill(); ctx.strokeStyle = colour; ctx.lineWidth = 1.5; ctx.stroke(); }
    else {
      ctx.fillStyle = colourAlpha(colour, 0.35); ctx.fill();
      ctx.strokeStyle = "#000"; ctx.lineWidth = 1.5; ctx.beginPath();
      ctx.moveTo(x - 5, y - 5); ctx.lineTo(x + 5, y + 5); ctx.moveTo(x - 5, y + 5); ctx.lineTo(x + 5, y - 5); ctx.stroke();
    }
  }
  // Scale bar: 10 m (or a tenth of the arena if it is small).
  const bar = RUN.arena[0] >= 50 ? 10 : Math.max(1, Math.round(RUN.arena[0] / 10));
  ctx.strokeStyle = "#222"; ctx.lineWidth = 3; ctx.beginPath();
  ctx.moveTo(X(1), Y(1)); ctx.lineTo(X(1 + bar), Y(1)); ctx.stroke();
  ctx.fillStyle = "#222"; ctx.font = "12px sans-serif"; ctx.fillText(`${bar} m`, X(1), Y(1) - 6);
  current = k;
  tickEl.textContent = String(f.tick);
  scrub.value = String(k);
  info.textContent = `t = ${(f.tick * RUN.dt).toFixed(1)} s · ${f.fires.length / 6} fires burning · prevented ${(f.prevented / 10).toFixed(1)} %`;
}

function pause() {
  if (timer !== null) { clearInterval(timer); timer = null; }
  playBtn.innerHTML = "&#9654; play";
}

function play() {
  if (current >= frames.length - 1) draw(0);
  playBtn.innerHTML = "&#10074;&#10074; pause";
  timer = setInterval(() => {
    if (current >= frames.length - 1) { pause(); return; }
    draw(current + 1);
  }, 1000 / 30);
}

playBtn.addEventListener("click", () => (timer === null ? play() : pause()));
scrub.addEventListener("input", () => { pause(); draw(Number(scrub.value)); });

function fromHash() {
  const m = /(?:^#|&)t=(\d+)/.exec(location.hash);
  draw(m ? frameAt(Number(m[1])) : 0);
}
window.addEventListener("hashchange", fromHash);

const legend = document.getElementById("legend");
for (const [name, colour] of RUN.robot_types) {
  legend.insertAdjacentHTML("beforeend", `<span><span class="dot" style="background:${colour}"></span>robot: ${name}</span>`);
}
for (const [name, colour] of RUN.fire_types) {
  legend.insertAdjacentHTML("beforeend", `<span><span class="dot" style="background:${colour};opacity:0.6"></span>fire: ${name}</span>`);
}
legend.insertAdjacentHTML("beforeend", `<span>walls in blue · lines: robot to its assigned fire · hollow: battery empty · crossed: process lost</span>`);
fromHash();
</script>
</body>
</html>
"##;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Scenario;

    #[test]
    fn the_page_inlines_its_data_and_has_the_player() {
        let scenario = Scenario::paper()
            .unwrap()
            .with_overrides(Some(3), Some(2), None)
            .unwrap();
        let mut world = World::new(&scenario);
        let mut trace = Trace::new(&world);
        world.step(&[]);
        trace.record(&world, &[None, Some(0), None]);
        let html = replay_html(&world, "paper <3 robots>", &trace);
        assert!(html.contains("<title>paper &lt;3 robots&gt;</title>"));
        assert!(html.starts_with("<!doctype html>"));
        assert!(html.contains(r#"id="tick""#) && html.contains(r#"id="scrub""#));
        assert!(
            !html.contains("http://") && !html.contains("https://"),
            "no network"
        );
        let start = html.find("const RUN = ").unwrap() + "const RUN = ".len();
        let end = start + html[start..].find(";\nconst canvas").unwrap();
        let data: serde_json::Value = serde_json::from_str(&html[start..end]).unwrap();
        assert_eq!(data["frames"].as_array().unwrap().len(), 2);
        assert_eq!(data["robot_type"].as_array().unwrap().len(), 3);
    }
}
