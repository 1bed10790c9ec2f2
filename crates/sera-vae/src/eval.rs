//! How good is the manifold: latent hulls of safe and colliding samples, decoder
//! classification, joint reconstruction error, and the decoded map of the latent plane.

use serde::{Deserialize, Serialize};

use crate::model::{Scratch, Vae};

/// Latent points of a `g × g` grid over `latent_box` (`[x_min, x_max, y_min, y_max]`),
/// row-major from `(x_min, y_min)`, as a flat `g·g × latent` array (extra latent dimensions
/// at 0): what the decoded maps of evaluation, plots and graph building share.
pub fn latent_grid(latent_box: [f64; 4], g: usize, latent: usize) -> Vec<f32> {
    let g = g.max(2);
    let [x0, x1, y0, y1] = latent_box;
    let mut z = Vec::with_capacity(g * g * latent);
    for iy in 0..g {
        for ix in 0..g {
            z.push((x0 + (x1 - x0) * ix as f64 / (g - 1) as f64) as f32);
            if latent > 1 {
                z.push((y0 + (y1 - y0) * iy as f64 / (g - 1) as f64) as f32);
            }
            z.extend(std::iter::repeat_n(0.0, latent.saturating_sub(2)));
        }
    }
    z
}

/// Convex hull (counter-clockwise, no repeated point) of 2-D points, Andrew's monotone chain.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Area of a simple polygon (shoelace), ≥ 0.
pub fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

/// Intersection of two convex counter-clockwise polygons (Sutherland–Hodgman).
pub fn convex_intersection(subject: &[[f64; 2]], clip: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = subject.to_vec();
    let n = clip.len();
    if n < 3 {
        return Vec::new();
    }
    for i in 0..n {
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        let inside =
            |p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0;
        let cut = |p: [f64; 2], q: [f64; 2]| {
            let (d1, d2) = (
                (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]),
                (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]),
            );
            let t = d1 / (d1 - d2);
            [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]
        };
        let input = std::mem::take(&mut out);
        for k in 0..input.len() {
            let (p, q) = (input[k], input[(k + 1) % input.len()]);
            match (inside(p), inside(q)) {
                (true, true) => out.push(q),
                (true, false) => out.push(cut(p, q)),
                (false, true) => {
                    out.push(cut(p, q));
                    out.push(q);
                }
                (false, false) => {}
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// The convex hulls of safe and colliding latent means and how much they overlap.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hulls {
    /// Hull of the safe samples (ccw).
    pub safe: Vec<[f64; 2]>,
    /// Hull of the colliding samples (ccw).
    pub colliding: Vec<[f64; 2]>,
    /// Areas (latent units²).
    pub safe_area: f64,
    /// Area of the colliding hull.
    pub colliding_area: f64,
    /// Area of their intersection.
    pub overlap_area: f64,
    /// Overlap as a share of the safe hull.
    pub overlap_share_of_safe: f64,
    /// Overlap as a share of the colliding hull.
    pub overlap_share_of_colliding: f64,
}

/// Evaluation figures (`evaluation.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Held-out rows evaluated.
    pub rows: usize,
    /// Share of colliding rows among them.
    pub colliding_share: f64,
    /// Encode → decode (z = μ) → flag > 0.5, accuracy over all rows.
    pub accuracy: f64,
    /// Precision for the colliding class.
    pub colliding_precision: f64,
    /// Recall for the colliding class.
    pub colliding_recall: f64,
    /// Accuracy of always answering the majority class (the chance level to beat).
    pub majority_accuracy: f64,
    /// Joint reconstruction RMSE (rad) per arm, in arm order.
    pub rmse_rad_per_arm: Vec<f64>,
    /// Latent hulls.
    pub hulls: Hulls,
    /// Latent box used for the grid `[x_min, x_max, y_min, y_max]`.
    pub latent_box: [f64; 4],
    /// Grid points per side.
    pub grid: usize,
    /// Share of grid points decoded as safe.
    pub grid_safe_share: f64,
}

/// What the plots need besides the report.
#[derive(Debug, Clone)]
pub struct EvalData {
    /// Latent means of the evaluated rows.
    pub latent: Vec<[f64; 2]>,
    /// Their flags (true = safe).
    pub safe: Vec<bool>,
    /// Decoded safe probability on the grid, row-major from (x_min, y_min).
    pub grid_safe_prob: Vec<f32>,
}

/// Evaluates `vae` on raw rows (`rows × width`, joints then flag); `arm_joints` gives the
/// number of joint columns of each arm, in order (e.g. `[6, 6]`).
pub fn evaluate(
    vae: &Vae,
    raw: &[f32],
    arm_joints: &[usize],
    grid: usize,
) -> (EvalReport, EvalData) {
    let (w, l, j) = (vae.config.width(), vae.config.latent, vae.config.joints);
    let rows = raw.len() / w;
    let mut scratch = Scratch::default();
    let (mut mu, mut lv) = (vec![0f32; rows * l], vec![0f32; rows * l]);
    vae.encode_batch(raw, &mut mu, &mut lv, &mut scratch);
    let (mut joints, mut prob) = (vec![0f32; rows * j], vec![0f32; rows]);
    vae.decode_batch(&mu, &mut joints, &mut prob, &mut scratch);
    let safe: Vec<bool> = (0..rows).map(|r| raw[r * w + j] >= 0.5).collect();
    let predicted_safe: Vec<bool> = prob.iter().map(|&p| p > 0.5).collect();
    let (mut tp, mut fp, mut fneg, mut correct) = (0usize, 0usize, 0usize, 0usize);
    for (&truth, &pred) in safe.iter().zip(&predicted_safe) {
        correct += usize::from(truth == pred);
        match (truth, pred) {
            (false, false) => tp += 1, // colliding predicted colliding
            (true, false) => fp += 1,
            (false, true) => fneg += 1,
            _ => {}
        }
    }
    let colliding = safe.iter().filter(|s| !**s).count();
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let mut rmse = Vec::new();
    let mut col = 0;
    for &n in arm_joints {
        let mut sq = 0f64;
        for r in 0..rows {
            for k in col..col + n {
                let d = (joints[r * j + k] - raw[r * w + k]) as f64;
                sq += d * d;
            }
        }
        rmse.push((sq / (rows * n).max(1) as f64).sqrt());
        col += n;
    }
    let latent: Vec<[f64; 2]> = (0..rows)
        .map(|r| [mu[r * l] as f64, mu[r * l + 1.min(l - 1)] as f64])
        .collect();
    let pts = |want: bool| -> Vec<[f64; 2]> {
        latent
            .iter()
            .zip(&safe)
            .filter(|(_, s)| **s == want)
            .map(|(p, _)| *p)
            .collect()
    };
    let (hs, hc) = (convex_hull(&pts(true)), convex_hull(&pts(false)));
    let (a_s, a_c) = (polygon_area(&hs), polygon_area(&hc));
    let overlap = if hs.len() >= 3 && hc.len() >= 3 {
        polygon_area(&convex_intersection(&hs, &hc))
    } else {
        0.0
    };
    // Grid over the latent box of the evaluated means, 10% margin.
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &latent {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let (mx, my) = (0.1 * (x1 - x0).max(1e-6), 0.1 * (y1 - y0).max(1e-6));
    let bx = [x0 - mx, x1 + mx, y0 - my, y1 + my];
    let g = grid.max(2);
    let z = latent_grid(bx, g, l);
    let (mut gj, mut gp) = (vec![0f32; g * g * j], vec![0f32; g * g]);
    vae.decode_batch(&z, &mut gj, &mut gp, &mut scratch);
    let report = EvalReport {
        rows,
        colliding_share: ratio(colliding, rows),
        accuracy: ratio(correct, rows),
        colliding_precision: ratio(tp, tp + fp),
        colliding_recall: ratio(tp, tp + fneg),
        majority_accuracy: ratio(colliding.max(rows - colliding), rows),
        rmse_rad_per_arm: rmse,
        hulls: Hulls {
            safe: hs,
            colliding: hc,
            safe_area: a_s,
            colliding_area: a_c,
            overlap_area: overlap,
            overlap_share_of_safe: if a_s > 0.0 { overlap / a_s } else { 0.0 },
            overlap_share_of_colliding: if a_c > 0.0 { overlap / a_c } else { 0.0 },
        },
        latent_box: bx,
        grid: g,
        grid_safe_share: ratio(gp.iter().filter(|&&p| p > 0.5).count(), g * g),
    };
    (
        report,
        EvalData {
            latent,
            safe,
            grid_safe_prob: gp,
        },
    )
}
