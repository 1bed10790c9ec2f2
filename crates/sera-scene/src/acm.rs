//! The allowed-collision matrix (ACM): link pairs a scene never checks, and why.
//!
//! A mesh robot's neighbouring-but-one links often overlap in *every* configuration (their
//! convex hulls share the joint between them), and others can never meet; checking either
//! only turns random configurations into false collisions or wastes time. Like MoveIt's
//! setup assistant, [`compute_acm`] samples N configurations of every arm uniformly within
//! its joint limits and disables, per link pair of one arm and per arm link against a static
//! box:
//!
//! * `adjacent` — links joined by one joint (already excluded when the scene is built);
//! * `always` — in collision in at least `always_fraction` of the samples (default 95 %, as
//!   MoveIt): a pair that touches in nearly every configuration is part of the arm's
//!   build, not an event;
//! * `never` — in collision in none of the N samples.
//!
//! Arm–arm pairs are never disabled: they are what sera exists to check (pairs that can
//! never meet are found exactly, without sampling, as `out_of_reach`).
//!
//! The result is an [`AcmFile`] (`acm.toml`) that a scene references with
//! `[collision] acm = "acm.toml"`; an SRDF's `<disable_collisions>` entries are read with
//! [`read_srdf_disabled`] (`[[arm]] srdf = "robot.srdf"`).

use std::path::Path;

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SceneError};
use crate::query::QueryContext;
use crate::scene::{PairKind, Scene};

/// How [`compute_acm`] samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AcmSettings {
    /// Configurations sampled per arm (MoveIt's default density: 10,000).
    pub samples: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// A pair colliding in at least this share of the samples is disabled as `always`.
    pub always_fraction: f64,
}

impl Default for AcmSettings {
    fn default() -> Self {
        Self {
            samples: 10_000,
            seed: 0,
            always_fraction: 0.95,
        }
    }
}

/// Why a pair is disabled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AcmReason {
    /// Joined by one joint.
    Adjacent,
    /// In collision in the default configuration.
    Default,
    /// In collision in (nearly) every sample.
    Always,
    /// In collision in none of the samples.
    Never,
}

impl AcmReason {
    /// The reason as [`Scene::excluded`] names it.
    pub fn as_str(self) -> &'static str {
        self.names().0
    }

    /// The reason as an SRDF's `disable_collisions` names it (MoveIt's setup assistant).
    pub fn srdf_name(self) -> &'static str {
        self.names().1
    }

    fn names(self) -> (&'static str, &'static str) {
        match self {
            AcmReason::Adjacent => ("adjacent", "Adjacent"),
            AcmReason::Default => ("default", "Default"),
            AcmReason::Always => ("always", "Always"),
            AcmReason::Never => ("never", "Never"),
        }
    }
}

/// One pair of an ACM file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcmPair {
    /// First link (`arm_1/shoulder_link`) or box.
    pub a: String,
    /// Second link or box.
    pub b: String,
    /// Why it is disabled.
    pub reason: AcmReason,
    /// Samples in which the pair was in collision (of [`AcmFile::samples`]).
    #[serde(default)]
    pub colliding: usize,
}

/// A pair that stays checked, with how often it collided.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AcmChecked {
    /// First link.
    pub a: String,
    /// Second link or box.
    pub b: String,
    /// Samples in which the pair was in collision.
    pub colliding: usize,
}

/// `acm.toml`: the disabled pairs and how they were found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AcmFile {
    /// The scene the matrix was computed for.
    pub scene: String,
    /// Configurations sampled per arm.
    pub samples: usize,
    /// Seed of the sampler.
    pub seed: u64,
    /// The `always` threshold used.
    pub always_fraction: f64,
    /// The disabled pairs.
    #[serde(rename = "disable", default)]
    pub pairs: Vec<AcmPair>,
}

/// What [`compute_acm`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AcmReport {
    /// The matrix, ready to write.
    pub file: AcmFile,
    /// Self and arm–static pairs left checked, with their collision counts.
    pub checked: Vec<AcmChecked>,
    /// Share of the samples in which some self or arm–static pair collided, before and after
    /// the `always` and `never` pairs are disabled.
    pub colliding_share_before: f64,
    /// See `colliding_share_before`.
    pub colliding_share_after: f64,
}

/// Samples `settings.samples` configurations (every arm at once, each uniform in its joint
/// limits) and classifies every self and arm–static link pair the scene checks.
///
/// Pairs the scene already excludes (adjacent, base, allowed, an ACM it loaded) are not
/// sampled; adjacent ones are listed in the result for completeness, as MoveIt does.
///
/// # Errors
/// [`SceneError::Invalid`] for `samples == 0` or an `always_fraction` outside (0, 1].
pub fn compute_acm(scene: &Scene, settings: &AcmSettings) -> Result<AcmReport> {
    let invalid = |field: &str, message: String| SceneError::Invalid {
        scene: scene.name.clone(),
        field: field.into(),
        message,
    };
    if settings.samples == 0 || settings.samples > 100_000_000 {
        return Err(invalid(
            "samples",
            format!("{} must be in 1..=100000000", settings.samples),
        ));
    }
    if !(settings.always_fraction > 0.0 && settings.always_fraction <= 1.0) {
        return Err(invalid(
            "always_fraction",
            format!("{} must be in (0, 1]", settings.always_fraction),
        ));
    }
    // Link pairs (a link may have several bodies) of the self and arm–static kinds.
    let mut link_pairs: Vec<(String, String)> = Vec::new();
    // Per link pair: both of one arm (the only pairs `default` and `always` may disable).
    let mut within_arm: Vec<bool> = Vec::new();
    let mut of_pair: Vec<Option<usize>> = Vec::with_capacity(scene.pairs.len());
    for p in &scene.pairs {
        if p.kind == PairKind::ArmArm {
            of_pair.push(None);
            continue;
        }
        let a = scene.owner_ref(scene.bodies[p.a].owner).to_string();
        let b = scene.owner_ref(scene.bodies[p.b].owner).to_string();
        let k = match link_pairs.iter().position(|(x, y)| *x == a && *y == b) {
            Some(k) => k,
            None => {
                link_pairs.push((a, b));
                within_arm.push(p.kind == PairKind::SelfCollision);
                link_pairs.len() - 1
            }
        };
        of_pair.push(Some(k));
    }
    let mut ctx = QueryContext::new(scene);
    // The default configuration first.
    let zero: Vec<Vec<f64>> = scene
        .arms
        .iter()
        .map(|a| {
            a.robot
                .dof_limits()
                .iter()
                .map(|&(lo, hi)| 0.0f64.clamp(lo.min(hi), hi.max(lo)))
                .collect()
        })
        .collect();
    let refs: Vec<&[f64]> = zero.iter().map(Vec::as_slice).collect();
    ctx.set_configuration(&refs);
    // Marks the link pairs in collision at the configuration last set.
    let mark = |ctx: &mut QueryContext, hit: &mut [bool]| {
        for (i, of) in of_pair.iter().enumerate() {
            if let Some(k) = *of {
                if !hit[k] && ctx.pair_in_collision(i) {
                    hit[k] = true;
                }
            }
        }
    };
    let mut in_default = vec![false; link_pairs.len()];
    mark(&mut ctx, &mut in_default);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
    let mut counts = vec![0usize; link_pairs.len()];
    let mut hit = vec![false; link_pairs.len()];
    let mut hits_per_sample: Vec<Vec<u32>> = Vec::with_capacity(settings.samples);
    for _ in 0..settings.samples {
        let qs: Vec<Vec<f64>> = scene
            .arms
            .iter()
            .map(|a| a.robot.random_configuration(&mut rng))
            .collect();
        let refs: Vec<&[f64]> = qs.iter().map(Vec::as_slice).collect();
        ctx.set_configuration(&refs);
        hit.iter_mut().for_each(|h| *h = false);
        mark(&mut ctx, &mut hit);
        let mut these = Vec::new();
        for (k, &h) in hit.iter().enumerate() {
            if h {
                counts[k] += 1;
                these.push(k as u32);
            }
        }
        hits_per_sample.push(these);
    }
    let n = settings.samples;
    let mut pairs: Vec<AcmPair> = scene
        .excluded
        .iter()
        .filter(|(a, b, why)| *why == "adjacent" && a.arm.is_some() && b.arm.is_some())
        .map(|(a, b, _)| AcmPair {
            a: a.to_string(),
            b: b.to_string(),
            reason: AcmReason::Adjacent,
            colliding: 0,
        })
        .collect();
    let mut checked = Vec::new();
    let mut disabled = vec![false; link_pairs.len()];
    for (k, (a, b)) in link_pairs.iter().enumerate() {
        let c = counts[k];
        let reason = if c == 0 {
            Some(AcmReason::Never)
        } else if in_default[k] && within_arm[k] {
            Some(AcmReason::Default)
        } else if within_arm[k] && c as f64 >= settings.always_fraction * n as f64 {
            Some(AcmReason::Always)
        } else {
            None
        };
        match reason {
            Some(reason) => {
                disabled[k] = true;
                pairs.push(AcmPair {
                    a: a.clone(),
                    b: b.clone(),
                    reason,
                    colliding: c,
                });
            }
            None => checked.push(AcmChecked {
                a: a.clone(),
                b: b.clone(),
                colliding: c,
            }),
        }
    }
    let before = hits_per_sample.iter().filter(|h| !h.is_empty()).count();
    let after = hits_per_sample
        .iter()
        .filter(|h| h.iter().any(|&k| !disabled[k as usize]))
        .count();
    Ok(AcmReport {
        file: AcmFile {
            scene: scene.name.clone(),
            samples: n,
            seed: settings.seed,
            always_fraction: settings.always_fraction,
            pairs,
        },
        checked,
        colliding_share_before: before as f64 / n as f64,
        colliding_share_after: after as f64 / n as f64,
    })
}

impl AcmFile {
    /// Reads `acm.toml`.
    ///
    /// # Errors
    /// [`SceneError::Io`] or [`SceneError::Toml`] naming the file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.to_owned(),
            source,
        })?;
        toml::from_str(&text).map_err(|e| SceneError::Toml {
            file: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// The file's TOML text, with a header saying how it was made.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# Allowed-collision matrix of scene '{}' (sera scene acm): link pairs never checked.\n\
             # adjacent: joined by one joint; default: in collision at every joint = 0 (clamped\n\
             # to its limits); always: in collision in >= {} of {} sampled configurations;\n\
             # never: in none of them. Reference it from the scene file with\n\
             # [collision] acm = \"<this file>\".\n{body}",
            self.scene, self.always_fraction, self.samples
        )
    }

    /// The self pairs of arm `arm` as an SRDF (the file MoveIt's setup assistant writes):
    /// `<disable_collisions link1 link2 reason/>` with MoveIt's reason names (`Adjacent`,
    /// `Default`, `Always`, `Never`), inside `<robot name="robot">`. Pairs with a static
    /// box or the other arm have no place in a robot's SRDF and are left out.
    /// [`read_srdf_disabled`] reads it back.
    pub fn to_srdf(&self, arm: &str, robot: &str) -> String {
        let prefix = format!("{arm}/");
        let mut out = format!(
            "<?xml version=\"1.0\"?>\n\
             <!-- Self-collision pairs of {arm} in scene '{}' never checked (sera scene acm: {} \
             sampled configurations, seed {}). -->\n<robot name=\"{}\">\n",
            xml_escape(&self.scene),
            self.samples,
            self.seed,
            xml_escape(robot)
        );
        for p in &self.pairs {
            let (Some(a), Some(b)) = (p.a.strip_prefix(&prefix), p.b.strip_prefix(&prefix)) else {
                continue;
            };
            out.push_str(&format!(
                "  <disable_collisions link1=\"{}\" link2=\"{}\" reason=\"{}\"/>\n",
                xml_escape(a),
                xml_escape(b),
                p.reason.srdf_name()
            ));
        }
        out.push_str("</robot>\n");
        out
    }
}

/// `text` with XML's five special characters escaped, for an attribute value.
fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// The `<disable_collisions link1=… link2=…/>` pairs of an SRDF file, by link name.
///
/// # Errors
/// [`SceneError::Io`] when the file cannot be read, [`SceneError::Toml`] (naming the file)
/// when it is not XML or an entry lacks `link1`/`link2`.
pub fn read_srdf_disabled(path: &Path) -> Result<Vec<(String, String)>> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_owned(),
        source,
    })?;
    let bad = |message: String| SceneError::Toml {
        file: path.display().to_string(),
        message,
    };
    let doc = roxmltree::Document::parse(&text).map_err(|e| bad(format!("not XML: {e}")))?;
    let mut out = Vec::new();
    for (i, node) in doc
        .descendants()
        .filter(|n| n.has_tag_name("disable_collisions"))
        .enumerate()
    {
        let attr = |name: &str| {
            node.attribute(name).map(str::to_owned).ok_or_else(|| {
                let pos = doc.text_pos_at(node.range().start);
                bad(format!(
                    "disable_collisions #{i} (line {}) has no '{name}'",
                    pos.row
                ))
            })
        };
        out.push((attr("link1")?, attr("link2")?));
    }
    Ok(out)
}
