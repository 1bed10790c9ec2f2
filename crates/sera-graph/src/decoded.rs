//! Does "safe" in the latent space mean safe arms? The decoder's label of latent points
//! against the exact geometry of the configurations it decodes them to (what `sera
//! evaluate-vae` reports beside the VAE's own figures).

use sera_scene::{PairMask, QueryContext, Scene, OTHER};
use sera_vae::{Scratch, Vae};

/// The decoder's label of grid points against the exact geometry of their decoded
/// configurations: does "safe" in the latent plane mean safe arms?
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GeometryCheck {
    /// Grid points decoded.
    pub points: usize,
    /// Share of points labelled safe whose decoded (q1, q2) has no arm–arm contact.
    pub predicted_safe_truly_free: f64,
    /// Share of points labelled colliding whose decoded (q1, q2) has arm–arm contact.
    pub predicted_colliding_truly_colliding: f64,
    /// Share of decoded configurations inside the joint limits.
    pub within_limits: f64,
}

/// Decodes a `grid` × `grid` (2–100) grid over `latent_box` and checks every decoded pair of
/// configurations on the exact geometry of `scene` (arm–arm contact, joint limits).
pub fn grid_check(vae: &Vae, scene: &Scene, latent_box: [f64; 4], grid: usize) -> GeometryCheck {
    let g = grid.clamp(2, 100);
    let z = sera_vae::eval::latent_grid(latent_box, g, vae.config.latent);
    let j = vae.config.joints;
    let (mut joints, mut prob) = (vec![0f32; g * g * j], vec![0f32; g * g]);
    vae.decode_batch(&z, &mut joints, &mut prob, &mut Scratch::default());
    let mut ctx = QueryContext::new(scene);
    let (mut safe_n, mut safe_ok, mut coll_n, mut coll_ok, mut inside) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    let split = scene.arms[OTHER].robot.dof();
    for k in 0..g * g {
        let q: Vec<f64> = joints[k * j..(k + 1) * j]
            .iter()
            .map(|&v| v as f64)
            .collect();
        let (q1, q2) = q.split_at(split);
        inside += usize::from(scene.check_joints(&[q1, q2]).is_ok());
        let hit = ctx.in_collision_with(&[q1, q2], PairMask::ARM_ARM);
        if prob[k] > 0.5 {
            safe_n += 1;
            safe_ok += usize::from(!hit);
        } else {
            coll_n += 1;
            coll_ok += usize::from(hit);
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    GeometryCheck {
        points: g * g,
        predicted_safe_truly_free: ratio(safe_ok, safe_n),
        predicted_colliding_truly_colliding: ratio(coll_ok, coll_n),
        within_limits: ratio(inside, g * g),
    }
}
