//! The self-contained HTML report of `sera demo` (and `sera replay`): stage summaries, figures (PNG files
//! embedded as data URIs), tables, and a 3-D replay of episodes drawn by the page itself
//! (canvas 2-D, painter's algorithm; no network, no library).
//!
//! The replay's data is computed here: for every logged instant, the world pose of every
//! cuboid body (both arms' links and the table), the world position of every sensor site and
//! whether it echoed since the previous instant, arm_2's current target and the true
//! clearance. The page plays it with a timeline slider and play/pause; `#frame=N` in the
//! address opens it at instant N, `#play` starts playing (what the browser test uses).
//! arm_1 is drawn in rgb(230, 85, 13), arm_2 in rgb(49, 130, 189), both shaded by the
//! face's angle to the light (the browser test looks for these hues in a screenshot).

use std::fmt::Write as _;
use std::path::Path;

use sera_scene::{Owner, QueryContext, Scene};
use sera_sensors::SensorSite;

use crate::chart::{PlotError, Result};

fn bad(message: String) -> PlotError {
    PlotError::Episode(message)
}

/// One part of the report.
#[derive(Debug, Clone, Default)]
pub struct Section {
    /// Heading.
    pub heading: String,
    /// Paragraphs (plain text; escaped).
    pub paragraphs: Vec<String>,
    /// Markdown tables (`| a | b |` lines) rendered as HTML tables.
    pub tables: Vec<String>,
    /// Figures: caption and PNG file.
    pub figures: Vec<(String, std::path::PathBuf)>,
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Standard base64 (RFC 4648) of `bytes`.
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(T[(n >> 18) as usize & 63] as char);
        out.push(T[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

/// A markdown table (`| a | b |` rows, the second a `|---|` rule) as HTML; other lines are
/// left out.
fn table_html(md: &str) -> String {
    let mut s = String::from("<table>");
    let mut header = true;
    for line in md.lines().map(str::trim).filter(|l| l.starts_with('|')) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        if cells
            .iter()
            .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
        {
            header = false;
            continue;
        }
        let tag = if header { "th" } else { "td" };
        s.push_str("<tr>");
        for c in cells {
            let _ = write!(s, "<{tag}>{}</{tag}>", escape(&c.replace('*', "")));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>");
    s
}

fn round(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// One logged instant of an episode file: the row and both arms' joints.
#[derive(Debug)]
pub struct TraceFrame<'e> {
    /// The trace row (JSON; non-finite numbers are `null`).
    pub row: &'e serde_json::Value,
    /// arm_1's joints.
    pub q1: Vec<f64>,
    /// arm_2's joints.
    pub q2: Vec<f64>,
}

/// An episode file's trace, read field by field and checked against the scene.
#[derive(Debug)]
pub struct EpisodeTrace<'e> {
    /// arm_2's targets (world).
    pub targets: Vec<[f64; 3]>,
    /// Every logged instant.
    pub frames: Vec<TraceFrame<'e>>,
}

impl EpisodeTrace<'_> {
    /// The target arm_2 heads for in `row` (the last one after the end).
    pub fn target(&self, row: &serde_json::Value) -> Option<[f64; 3]> {
        let i = row["target"].as_u64().unwrap_or(0) as usize;
        self.targets
            .get(i.min(self.targets.len().saturating_sub(1)))
            .copied()
    }
}

/// Reads the trace of an episode file's content (`{"scenario", "result"}`).
///
/// # Errors
/// No trace, or a row whose joints do not fit the scene's arms.
pub fn episode_trace<'e>(
    scene: &Scene,
    episode: &'e serde_json::Value,
) -> Result<EpisodeTrace<'e>> {
    let targets: Vec<[f64; 3]> = episode["scenario"]["arm2_targets"]
        .as_array()
        .map(|v| {
            v.iter()
                .filter_map(|t| serde_json::from_value::<[f64; 3]>(t[0].clone()).ok())
                .collect()
        })
        .unwrap_or_default();
    let trace = episode["result"]["trace"]
        .as_array()
        .ok_or_else(|| bad("the episode has no result.trace".into()))?;
    if scene.arms.len() != 2 {
        return Err(bad(format!(
            "the scene has {} arms, not 2",
            scene.arms.len()
        )));
    }
    let dofs: Vec<usize> = scene.arms.iter().map(|a| a.robot.dof()).collect();
    let frames = trace
        .iter()
        .enumerate()
        .map(|(k, row)| {
            let q = |key: &str, dof: usize| -> Result<Vec<f64>> {
                let q: Vec<f64> = serde_json::from_value(row[key].clone())
                    .map_err(|e| bad(format!("trace row {k}: field '{key}': {e}")))?;
                if q.len() != dof {
                    return Err(bad(format!(
                        "trace row {k}: '{key}' has {} joints, the scene's arm {dof}",
                        q.len()
                    )));
                }
                Ok(q)
            };
            Ok(TraceFrame {
                row,
                q1: q("q1", dofs[0])?,
                q2: q("q2", dofs[1])?,
            })
        })
        .collect::<Result<_>>()?;
    Ok(EpisodeTrace { targets, frames })
}

/// The replay data of one episode (JSON for the page) from an episode file's content
/// (`{"scenario", "result"}` as `sera run --out` writes it; non-finite numbers there are
/// `null`, so the trace is read field by field).
///
/// # Errors
/// A trace row without both arms' joints, or joints that do not fit the scene.
pub fn replay_data(
    scene: &Scene,
    sites: &[SensorSite],
    episode: &serde_json::Value,
    title: &str,
) -> Result<serde_json::Value> {
    // Cuboid bodies: arm links (arm 0 or 1) and statics (2).
    let bodies: Vec<(usize, u8, [f64; 3])> = scene
        .bodies
        .iter()
        .enumerate()
        .filter_map(|(i, b)| {
            let kind = match b.owner {
                Owner::Arm { arm, .. } => arm.min(1) as u8,
                Owner::Static { .. } => 2,
            };
            b.cuboid.map(|c| {
                let h = c.half_extents;
                (i, kind, [round(h.x), round(h.y), round(h.z)])
            })
        })
        .collect();
    let trace = episode_trace(scene, episode)?;
    let mut ctx = QueryContext::new(scene);
    let arm1_dof = scene.arms[0].robot.dof();
    let num = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::INFINITY);
    let mut frames = Vec::with_capacity(trace.frames.len());
    for TraceFrame { row, q1, q2 } in &trace.frames {
        ctx.set_configuration(&[q1, q2]);
        let poses: Vec<f64> = bodies
            .iter()
            .flat_map(|&(i, _, _)| pose_row(ctx.body_pose(i)))
            .collect();
        let sensors: Vec<f64> = sites
            .iter()
            .flat_map(|s| {
                let p = ctx.link_poses(s.arm)[s.link.0] * s.link_from_sensor;
                let t = p.translation.vector;
                [round(t.x), round(t.y), round(t.z)]
            })
            .collect();
        // What arm_2 believed of arm_1 (a controller with an estimate logs it while the
        // estimate stands for arm_1): arm_1's boxes at that configuration, drawn as
        // outlines (the context is done with the true arms by now).
        let believed: Vec<f64> =
            serde_json::from_value::<Vec<f64>>(row["telemetry"]["arm1_estimate"].clone())
                .ok()
                .filter(|q| q.len() == arm1_dof && q.iter().all(|x| x.is_finite()))
                .map(|qb| {
                    ctx.set_configuration(&[&qb, q2]);
                    bodies
                        .iter()
                        .filter(|&&(_, kind, _)| kind == 0)
                        .flat_map(|&(i, _, _)| pose_row(ctx.body_pose(i)))
                        .collect()
                })
                .unwrap_or_default();
        let target = trace.target(row).map(|x| x.map(round)).unwrap_or([0.0; 3]);
        let clearance = num(&row["clearance_m"]);
        frames.push(serde_json::json!({
            "t": round(num(&row["t"])),
            "poses": poses,
            "sensors": sensors,
            "lit": row["lit"].as_array().cloned().unwrap_or_default(),
            "target": target,
            "clearance": if clearance.is_finite() { round(clearance) } else { 9.99 },
            "stopped": row["telemetry"]["stopped"].as_bool().unwrap_or(false),
            "state": row["telemetry"]["state"].as_str(),
            "believed": believed,
        }));
    }
    // The controller's state machine: every transition (time, state), for the timeline.
    let states: Vec<serde_json::Value> = episode["result"]["states"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| Some(serde_json::json!([round(x[0].as_f64()?), x[1].as_str()?])))
                .collect()
        })
        .unwrap_or_default();
    Ok(serde_json::json!({
        "title": title,
        "states": states,
        "outcome": episode["result"]["outcome"].as_str().unwrap_or("?"),
        "bodies": bodies.iter().map(|(_, k, h)| serde_json::json!({"kind": k, "half": h})).collect::<Vec<_>>(),
        "frames": frames,
    }))
}

/// A body's pose as the replay reads it: the rotation's rows, each followed by that
/// coordinate of the translation (rounded).
fn pose_row(p: &nalgebra::Isometry3<f64>) -> [f64; 12] {
    let m = p.rotation.to_rotation_matrix();
    let m = m.matrix();
    let t = p.translation.vector;
    [
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        t.x,
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        t.y,
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
        t.z,
    ]
    .map(round)
}

/// Writes the report to `path`.
///
/// # Errors
/// A figure that cannot be read, or the file not written.
pub fn write(
    path: &Path,
    title: &str,
    sections: &[Section],
    replays: &[serde_json::Value],
) -> Result<()> {
    let mut body = String::new();
    let _ = write!(body, "<h1>{}</h1>", escape(title));
    if !replays.is_empty() {
        body.push_str(
            "<section id=\"replay\"><h2>Replay</h2>\
             <div class=\"controls\"><select id=\"episode\"></select>\
             <button id=\"play\">play</button>\
             <input id=\"slider\" type=\"range\" min=\"0\" max=\"0\" value=\"0\">\
             <span id=\"frame\">0</span> <span id=\"info\"></span></div>\
             <canvas id=\"view\" width=\"900\" height=\"560\"></canvas>\
             <p class=\"legend\"><b style=\"color:#e6550d\">arm_1</b> · <b style=\"color:#3182bd\">arm_2</b> · \
             sensors (yellow when they echo) · <b style=\"color:#2ca02c\">arm_2's target</b> · \
             dashed: arm_1 as arm_2 believed it (with the feature estimate, while the estimate stands for it). Drag to turn the view.</p></section>",
        );
    }
    for s in sections {
        let _ = write!(body, "<section><h2>{}</h2>", escape(&s.heading));
        for p in &s.paragraphs {
            let _ = write!(body, "<p>{}</p>", escape(p));
        }
        for t in &s.tables {
            body.push_str(&table_html(t));
        }
        for (caption, file) in &s.figures {
            let bytes = std::fs::read(file).map_err(|source| PlotError::Io {
                path: file.clone(),
                source: std::sync::Arc::new(source),
            })?;
            let _ = write!(
                body,
                "<figure><img alt=\"{c}\" src=\"data:image/png;base64,{}\"><figcaption>{c}</figcaption></figure>",
                base64(&bytes),
                c = escape(caption)
            );
        }
        body.push_str("</section>");
    }
    let data = serde_json::to_string(replays)
        .map_err(|e| bad(e.to_string()))?
        .replace("</", "<\\/");
    let html = format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title><style>{CSS}</style></head>\
         <body>{body}<script type=\"application/json\" id=\"replay-data\">{data}</script><script>{JS}</script></body></html>",
        t = escape(title)
    );
    // Whole or not at all: written beside its name, then renamed over it.
    let io = |source| PlotError::Io {
        path: path.to_path_buf(),
        source: std::sync::Arc::new(source),
    };
    let tmp = path.with_extension("html.tmp");
    std::fs::write(&tmp, html).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })?;
    std::fs::rename(&tmp, path).map_err(io)
}

const CSS: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #ccc;padding:3px 6px}\
th{background:#f0f0f0}figure{margin:1em 0}img{max-width:100%}figcaption{font-size:13px;color:#555}\
canvas{border:1px solid #ccc;background:#fafafa;cursor:grab}.controls{margin:.5em 0}\
#slider{width:420px;vertical-align:middle}.legend{font-size:13px}";

/// The replay: a perspective view of every cuboid, faces sorted far to near.
const JS: &str = r#"
(function(){
const data = JSON.parse(document.getElementById('replay-data').textContent);
if (!data.length) return;
const cv = document.getElementById('view'), g = cv.getContext('2d');
const slider = document.getElementById('slider'), label = document.getElementById('frame');
const info = document.getElementById('info'), sel = document.getElementById('episode');
const play = document.getElementById('play');
const colours = [[230,85,13],[49,130,189],[170,170,170]];
const stateColour = {'planning': '#bbbbbb', 'following': '#2ca02c', 'detouring': '#9467bd', 'waiting': '#f2c80f', 'evading': '#d62728', 'backing-off': '#8c564b', 'stopped': '#111111'};
let ep = 0, frame = 0, timer = null, az = -0.9, el = 0.45;
data.forEach((d, i) => { const o = document.createElement('option'); o.value = i; o.textContent = d.title + ' (' + d.outcome + ')'; sel.appendChild(o); });
const corners = [[-1,-1,-1],[1,-1,-1],[1,1,-1],[-1,1,-1],[-1,-1,1],[1,-1,1],[1,1,1],[-1,1,1]];
const faces = [[0,1,2,3,[0,0,-1]],[4,5,6,7,[0,0,1]],[0,1,5,4,[0,-1,0]],[2,3,7,6,[0,1,0]],[1,2,6,5,[1,0,0]],[0,3,7,4,[-1,0,0]]];
function camera(){
  const c = [0.35 + 2.2*Math.cos(el)*Math.cos(az), 2.2*Math.cos(el)*Math.sin(az), 0.25 + 2.2*Math.sin(el)];
  const look = [0.35, 0, 0.25];
  let f = [look[0]-c[0], look[1]-c[1], look[2]-c[2]]; const n = Math.hypot(...f); f = f.map(v => v/n);
  let r = [f[1], -f[0], 0]; const rn = Math.hypot(...r); r = r.map(v => v/rn);
  const u = [r[1]*f[2]-r[2]*f[1], r[2]*f[0]-r[0]*f[2], r[0]*f[1]-r[1]*f[0]];
  return {c, f, r, u};
}
function project(cam, p){
  const d = [p[0]-cam.c[0], p[1]-cam.c[1], p[2]-cam.c[2]];
  const z = d[0]*cam.f[0]+d[1]*cam.f[1]+d[2]*cam.f[2];
  const x = d[0]*cam.r[0]+d[1]*cam.r[1]+d[2]*cam.r[2];
  const y = d[0]*cam.u[0]+d[1]*cam.u[1]+d[2]*cam.u[2];
  const s = 700 / Math.max(z, 0.05);
  return [cv.width/2 + x*s, cv.height/2 - y*s, z];
}
// A box's eight corners in the world: its pose `m` (rotation rows, each with its translation) and half extents.
function boxCorners(m, half){
  return corners.map(c => { const l = [c[0]*half[0], c[1]*half[1], c[2]*half[2]];
    return [m[0]*l[0]+m[1]*l[1]+m[2]*l[2]+m[3], m[4]*l[0]+m[5]*l[1]+m[6]*l[2]+m[7], m[8]*l[0]+m[9]*l[1]+m[10]*l[2]+m[11]]; });
}
function draw(){
  const d = data[ep], fr = d.frames[Math.min(frame, d.frames.length-1)];
  const cam = camera();
  g.fillStyle = '#fafafa'; g.fillRect(0, 0, cv.width, cv.height);
  const polys = [];
  const light = [0.3, -0.4, 0.85];
  d.bodies.forEach((b, i) => {
    const m = fr.poses.slice(12*i, 12*i+12);
    const world = boxCorners(m, b.half);
    const pts = world.map(p => project(cam, p));
    faces.forEach(fc => {
      const nl = fc[4]; const n = [m[0]*nl[0]+m[1]*nl[1]+m[2]*nl[2], m[4]*nl[0]+m[5]*nl[1]+m[6]*nl[2], m[8]*nl[0]+m[9]*nl[1]+m[10]*nl[2]];
      const ctr = [0,1,2].map(k => (world[fc[0]][k]+world[fc[1]][k]+world[fc[2]][k]+world[fc[3]][k])/4);
      const toCam = [cam.c[0]-ctr[0], cam.c[1]-ctr[1], cam.c[2]-ctr[2]];
      if (n[0]*toCam[0]+n[1]*toCam[1]+n[2]*toCam[2] <= 0) return;
      const shade = 0.55 + 0.45*Math.max(0, n[0]*light[0]+n[1]*light[1]+n[2]*light[2]);
      const col = colours[b.kind].map(v => Math.round(Math.min(255, v*shade)));
      const depth = (pts[fc[0]][2]+pts[fc[1]][2]+pts[fc[2]][2]+pts[fc[3]][2])/4;
      polys.push({depth, pts: [pts[fc[0]], pts[fc[1]], pts[fc[2]], pts[fc[3]]], col, kind: b.kind});
    });
  });
  polys.sort((a, b) => b.depth - a.depth);
  polys.forEach(p => {
    g.beginPath(); g.moveTo(p.pts[0][0], p.pts[0][1]); for (let k = 1; k < 4; k++) g.lineTo(p.pts[k][0], p.pts[k][1]); g.closePath();
    g.fillStyle = 'rgb(' + p.col.join(',') + ')'; g.fill(); g.strokeStyle = 'rgba(0,0,0,0.25)'; g.stroke();
  });
  // arm_1 as arm_2 believed it (its estimate, while that stands for arm_1): dashed outlines.
  if (fr.believed && fr.believed.length) {
    const arm1 = d.bodies.filter(b => b.kind === 0);
    const edges = [[0,1],[1,2],[2,3],[3,0],[4,5],[5,6],[6,7],[7,4],[0,4],[1,5],[2,6],[3,7]];
    g.setLineDash([5, 4]); g.strokeStyle = '#a63603'; g.lineWidth = 1.5;
    arm1.forEach((b, i) => {
      const m = fr.believed.slice(12*i, 12*i+12);
      if (m.length < 12) return;
      const pts = boxCorners(m, b.half).map(p => project(cam, p));
      g.beginPath(); edges.forEach(e => { g.moveTo(pts[e[0]][0], pts[e[0]][1]); g.lineTo(pts[e[1]][0], pts[e[1]][1]); }); g.stroke();
    });
    g.setLineDash([]); g.lineWidth = 1;
  }
  const lit = new Set(fr.lit);
  for (let s = 0; s < fr.sensors.length/3; s++) {
    const q = project(cam, fr.sensors.slice(3*s, 3*s+3));
    g.beginPath(); g.arc(q[0], q[1], lit.has(s) ? 5 : 2.5, 0, 2*Math.PI);
    g.fillStyle = lit.has(s) ? '#ffd700' : '#444'; g.fill();
  }
  const tq = project(cam, fr.target);
  g.strokeStyle = '#2ca02c'; g.lineWidth = 3; g.beginPath(); g.arc(tq[0], tq[1], 9, 0, 2*Math.PI); g.stroke(); g.lineWidth = 1;
  // The controller's states over the episode: a strip along the bottom, the time marked.
  if (d.states && d.states.length) {
    const t1 = d.frames[d.frames.length-1].t || 1, y = cv.height - 16, x0 = 10, w = cv.width - 20;
    const seen = [];
    d.states.forEach((s, k) => {
      const a = s[0], b = k + 1 < d.states.length ? d.states[k+1][0] : t1;
      g.fillStyle = stateColour[s[1]] || '#999';
      g.fillRect(x0 + w*a/t1, y, Math.max(1, w*(b-a)/t1), 8);
      if (!seen.includes(s[1])) seen.push(s[1]);
    });
    g.font = '11px sans-serif';
    let lx = x0;
    seen.forEach(n => { g.fillStyle = stateColour[n] || '#999'; g.fillRect(lx, y - 14, 8, 8); g.fillStyle = '#333'; g.fillText(n, lx + 11, y - 6); lx += 16 + g.measureText(n).width; });
    g.strokeStyle = '#000'; g.beginPath(); g.moveTo(x0 + w*fr.t/t1, y - 2); g.lineTo(x0 + w*fr.t/t1, y + 10); g.stroke();
  }
  slider.max = d.frames.length - 1; slider.value = frame; label.textContent = frame;
  info.textContent = 't = ' + fr.t.toFixed(2) + ' s, clearance ' + (fr.clearance*100).toFixed(1) + ' cm' + (fr.stopped ? ', protective stop' : '') + (fr.state ? ', ' + fr.state : '');
  document.title = 'frame ' + frame;
}
function step(){ const n = data[ep].frames.length; frame = (frame + 1) % n; draw(); }
function toggle(on){ if (on && !timer) { timer = setInterval(step, 50); play.textContent = 'pause'; } else if (!on && timer) { clearInterval(timer); timer = null; play.textContent = 'play'; } }
play.onclick = () => toggle(!timer);
slider.oninput = () => { frame = +slider.value; draw(); };
sel.onchange = () => { ep = +sel.value; frame = 0; draw(); };
let drag = null;
cv.onmousedown = e => { drag = [e.clientX, e.clientY, az, el]; };
window.onmouseup = () => { drag = null; };
cv.onmousemove = e => { if (!drag) return; az = drag[2] - (e.clientX-drag[0])*0.01; el = Math.max(-0.2, Math.min(1.4, drag[3] + (e.clientY-drag[1])*0.01)); draw(); };
const h = location.hash;
const m = /frame=(\d+)/.exec(h); if (m) frame = +m[1];
const e = /episode=(\d+)/.exec(h); if (e && +e[1] < data.length) { ep = +e[1]; sel.value = ep; }
draw();
if (/play/.test(h)) toggle(true);
})();
"#;

#[cfg(test)]
mod tests {
    use super::{base64, replay_data, table_html};

    /// A frame draws arm_1 as arm_2 believed it: the believed configuration's arm_1 boxes,
    /// which at the true configuration are exactly the true ones (the first of `poses`), and
    /// nothing when the row has no estimate or one of the wrong length.
    #[test]
    fn the_replay_draws_the_believed_arm_1_beside_the_true_one() {
        let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
        let q1 = [0.3, -0.2, 0.4, 0.1, -0.5, 0.2];
        let other = [0.0, 0.5, -0.4, 0.0, 0.3, 0.0];
        let q2 = [0.0; 6];
        let row = |est: serde_json::Value| {
            serde_json::json!({"t": 0.0, "q1": q1, "q2": q2, "clearance_m": 0.1, "lit": [],
                "target": 0, "telemetry": {"stopped": false, "arm1_estimate": est}})
        };
        let episode = serde_json::json!({
            "scenario": {"arm2_targets": [[[0.5, 0.0, 0.3], q2]]},
            "result": {"outcome": "success", "trace": [
                row(serde_json::json!(q1)), row(serde_json::json!(other)),
                row(serde_json::Value::Null), row(serde_json::json!([0.1, 0.2]))]},
        });
        let d = replay_data(&scene, &[], &episode, "t").unwrap();
        let frames = d["frames"].as_array().unwrap();
        let arm1 = d["bodies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|b| b["kind"] == 0)
            .count();
        assert!(arm1 > 0);
        let nums = |v: &serde_json::Value| -> Vec<f64> {
            v.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        let at_truth = nums(&frames[0]["believed"]);
        assert_eq!(at_truth.len(), 12 * arm1);
        // arm_1's bodies come first in the scene, so first in `poses`.
        assert_eq!(at_truth, nums(&frames[0]["poses"])[..12 * arm1].to_vec());
        let elsewhere = nums(&frames[1]["believed"]);
        assert_eq!(elsewhere.len(), 12 * arm1);
        assert_ne!(elsewhere, at_truth);
        assert!(nums(&frames[2]["believed"]).is_empty());
        assert!(nums(&frames[3]["believed"]).is_empty());
    }

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn markdown_tables_become_html_tables() {
        let h = table_html("intro\n| a | b |\n|---|---|\n| 1 | <2> |\n");
        assert_eq!(
            h,
            "<table><tr><th>a</th><th>b</th></tr><tr><td>1</td><td>&lt;2&gt;</td></tr></table>"
        );
    }
}
