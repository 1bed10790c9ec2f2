//! What every sensed method shares and what SERA's controller adds: [`SeraSettings`] holds
//! the [`Separation`] model every sensed method shares (speed and separation monitoring after
//! ISO/TS 15066 — speeds, accelerations, margins, the obstacle memory), the roadmap knobs of
//! the paper's controller, and [`Spacetime`], the knobs of sera's space-time controller;
//! [`Features`] are the parts of sera's controller that can be ablated, one flag each. A
//! settings file (`--settings`) keeps one flat layout for all of them ([`SeraSettings`]'s
//! serde form): every flag under `features`, the space-time numbers under `spacetime`, the
//! rest at the top level.

use sera_graph::Repair;
use serde::{Deserialize, Serialize};

use crate::separation::Separation;

/// Parameters of SERA's controllers; `Default` = sera's values, [`SeraSettings::paper`] =
/// the paper's controller (method `sera-paper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "SettingsFile", into = "SettingsFile")]
pub struct SeraSettings {
    /// The separation model (shared with the baselines).
    pub separation: Separation,
    /// The parts of sera's space-time controller that can be turned off (the perception
    /// ones are [`Separation`]'s).
    pub features: Features,
    /// The paper's controller: extra room a path should keep beyond `S` (m); nodes inside
    /// it cost `prefer_penalty_rad` more.
    pub prefer_m: f64,
    /// The paper's controller: the cost of a node with less than `prefer_m` of room to
    /// spare (rad of joint travel).
    pub prefer_penalty_rad: f64,
    /// The paper's controller: how a blocked path is repaired, the local bridge's budget
    /// and the heuristic weight of both repair searches (see [`sera_graph::Repair`]).
    pub repair: Repair,
    /// The paper's controller: expansions a reactive search (repair, retry, refinement)
    /// may spend at once. A search that runs out holds the arm (as when no path exists) and
    /// the next retry gets twice the budget, unbounded from 64× on; success resets it.
    pub search_budget: usize,
    /// Move away when stopped and approached (the paper's controller).
    pub evade: bool,
    /// Joint-space radius searched for a node to move away to (rad; both controllers).
    pub evade_radius_rad: f64,
    /// sera's space-time controller's numbers.
    pub spacetime: Spacetime,
}

/// The parts of sera's space-time controller ([`crate::SeraController`]) that can be turned
/// off alone, for the ablation. `Default` = what sera runs: all on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Features {
    /// Predict arm_1: a known arm_1 goes on along its line for [`Spacetime::horizon_s`], a
    /// sensed point keeps closing in at its approach speed. Off: arm_1 stays where it was
    /// last seen.
    pub prediction: bool,
    /// Motions off the roadmap: the search may go straight from where the arm is to the
    /// goal, and every tenth cycle the arm tries that straight motion when it arrives
    /// sooner than its plan. Off: roadmap edges only (and the goal's own entries).
    pub shortcut: bool,
    /// Break holds that do not clear: no progress toward the goal for
    /// [`Spacetime::stuck_s`] outside a planned wait backs the arm off to room. Off: it
    /// waits for the way to clear.
    pub unstick: bool,
    /// See all of arm_1 from its echoes (sensors only): a particle filter over arm_1's
    /// joints ([`crate::estimate`]) runs on the readings, and while it pins every link of
    /// arm_1 down its mean stands for arm_1 as a known arm — planned against and governed
    /// as joint states are, grown by the estimate's spread — in place of the echo points,
    /// which stand for arm_1 whenever it does not (the fallback, counted; then a settled
    /// estimate's mean still guards arm_2, [`Spacetime::estimate_guard`]). Off by default:
    /// with the 42 ultrasonic sensors it seldom pins arm_1 down, and when it is let do so
    /// more loosely it costs more than it gives; with a multi-zone skin it is what makes the
    /// skin usable (README, "Estimating arm_1").
    pub estimate: bool,
}

impl Default for Features {
    fn default() -> Self {
        Self::SERA
    }
}

impl Features {
    /// What sera runs.
    pub const SERA: Features = Features {
        prediction: true,
        shortcut: true,
        unstick: true,
        estimate: false,
    };
    /// None.
    pub const NONE: Features = Features {
        prediction: false,
        shortcut: false,
        unstick: false,
        estimate: false,
    };
}

/// The numbers of SERA's space-time controller ([`crate::SeraController`]); `Default` =
/// what sera runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spacetime {
    /// Clearance a plan keeps from what arm_1 may occupy (m), beyond which the governor
    /// seldom has to slow the arm.
    pub plan_margin_m: f64,
    /// Work a control cycle may spend on searches and checks (clearance queries and swept
    /// states; about 3–5 µs each on the box scene), so that a cycle stays under 1 ms.
    pub cycle_work: usize,
    /// The most work a control cycle's planning may reach, whatever its phases meet (a
    /// check that would pass it stops undecided and counts as not free; a search's motion
    /// cut that way is checked again at the next cycle, or given up when a whole budget
    /// did not decide it). The governor that follows is not cut: its work is bounded by
    /// its own steps.
    pub cycle_cap: usize,
    /// A fresh search from where the arm is this often (s): the plan improves as arm_1's
    /// motion becomes known.
    pub improve_every_s: f64,
    /// Once the arm has fallen this far behind its plan's schedule (s; the plan is re-timed
    /// as it falls behind), its motions are checked again at their new times.
    pub lag_s: f64,
    /// No progress toward the goal for this long (s) outside a planned wait is a hold that
    /// does not clear (feature `unstick`).
    pub stuck_s: f64,
    /// How far ahead a known arm_1's line is continued (s).
    pub horizon_s: f64,
    /// How fast the prediction's uncertainty grows while arm_1 moves (m/s).
    pub growth_m_s: f64,
    /// The most it grows to (m).
    pub growth_max_m: f64,
    /// Roadmap nodes nearest the goal tried for a straight motion into it (more, once, when
    /// arm_1 stands over all of them).
    pub goal_entries: usize,
    /// Motions a search for a way to the goal takes out of its queue before it settles for
    /// the best partial plan (an improvement's search, made while the arm has a plan to
    /// follow: 2,000). Such a search runs while the arm has nothing to follow, spread over
    /// cycles of bounded work: 2,000 motions held the arm for about 0.6 s. Settling soon for
    /// the way toward the goal and searching again from further on is faster (tuning seeds
    /// 0–149, sensors: T/T\* 1.6–1.8 at 200 against 1.9–2.1 at 2,500) and loses nothing
    /// with perfect perception.
    pub search_expansions: usize,
    /// Particles of the estimate of arm_1 (feature `estimate`; half the perception bench's
    /// 400: an update weighs every particle by every cone).
    pub estimate_particles: usize,
    /// The estimate takes a frame of readings at most this often (s; feature `estimate`;
    /// 0: every frame). It is updated beside the cycle, and the cycle waits for an update
    /// not through by the next frame it takes: where the update is slower than the sensor's
    /// frames (a 60 Hz multi-zone skin: 40 ms median in closed loop on this project's 2-core
    /// machine), a period of two or three frames keeps the cycle from waiting, at a price in
    /// T (tuning seeds 0–9, 200 particles: T/T\* 1.48 / 1.29 every frame, 1.47 / 1.46 every
    /// third). An estimate comes one of its frames after its readings, two at worst before
    /// the next: the staleness the governor counts.
    pub estimate_period_s: f64,
    /// A hold that does not clear ([`Self::stuck_s`]) while the estimate stands for arm_1
    /// shrinks the estimate's pad to its inflation alone ([`crate::EstimatorSettings::inflate_m`],
    /// 3 cm) for this long (s; 0: never). With the 42 ultrasonic sensors the pad is 8–12 cm
    /// (the spread of arm_1's least-heard link, its end link); a scripted arm_1 parks 10 cm
    /// from arm_2's target, and the grown arm closed the target: 12 of 200 tuning episodes
    /// (seeds 0–49) ended in a timeout with arm_2 hovering beside a parked arm_1. For this
    /// long the mean arm itself, its wrist included, is what arm_2 keeps clear of, and the
    /// echoes correct the mean as arm_2 comes close (tuning seeds: 6 timeouts → 1, T/T\*
    /// 1.62 / 1.75 → 1.59 / 1.61; handing over to the echo points instead also cleared the
    /// holds but left arm_2 blind to the unheard wrist: one more contact).
    pub estimate_yield_s: f64,
    /// While the estimate has settled but is too spread to stand for arm_1, its mean grown
    /// by its inflation (3 cm) is kept clear of beside the echo points — by the governor,
    /// which takes the slower of the two, and by the plans only with
    /// [`Self::estimate_guard_plans`] — its pad cut to nothing for [`Self::estimate_yield_s`]
    /// after a hold that does not clear ([`Self::estimate_guard_thin`]; else set aside as
    /// long). Why: the echo points say nothing of what no cone heard,
    /// and in the arm_2-moving contacts that were left (tuning seeds 50–149, 4 of 400
    /// episodes) arm_2 went at full speed into a parked arm_1's wrist that no sensor had
    /// heard for a second, with no echo point left, while the estimate's mean had that
    /// wrist within 4 cm: its particles, unheard, spread out (a link 30–70 cm wide) about a
    /// mean that stays where arm_1 was last heard.
    pub estimate_guard: bool,
    /// ... and the plans keep clear of it too, not the governor alone. Why: left to the
    /// governor, the guard is a brake and not a map — a plan heads straight at a parked
    /// arm_1 no cone hears any more (no echo point left of it) and the governor, against a
    /// mean a few cm off, lets arm_2 creep into its wrist. Measured on 42 ultrasonic sensors:
    /// at stop 43 (tuning seeds 0–149) plans too was the worse (3 arm_2-moving contacts and 5
    /// timeouts against 2 and 2); since hold-breaking works beside a parked arm_1 (stop 45) it
    /// is the better on every count — tuning seeds 0–299: 2 contacts, 3 timeouts, SR 100 /
    /// 99.2 %, T/T\* 1.66 / 1.63 against 4, 2, 99.8 / 99.0 %, 1.73 / 1.68; seeds 300–499: 3
    /// and 3, 98.8 / 99.5 %, 1.58 / 1.64 against 17 and 0, 97.2 / 98.2 %, 1.71 / 1.70.
    pub estimate_guard_plans: bool,
    /// A hold that does not clear cuts the guard's pad to nothing for
    /// [`Self::estimate_yield_s`] (its mean still governs) rather than setting the guard
    /// aside. Why: the arm_2-moving contacts left with the guard came inside a set-aside —
    /// arm_2 backed off a hold and, the guard aside, drove into the parked wrist no cone
    /// heard. Tuning seeds 0–299 (1,200 episodes, 42 ultrasonic sensors): set aside 8
    /// contacts and 5 timeouts, thinned 5 contacts and 9 timeouts.
    pub estimate_guard_thin: bool,
}

impl Default for Spacetime {
    fn default() -> Self {
        Self {
            plan_margin_m: 0.04,
            cycle_work: 120,
            cycle_cap: 240,
            improve_every_s: 0.25,
            lag_s: 0.05,
            stuck_s: 1.0,
            horizon_s: 0.6,
            growth_m_s: 0.05,
            growth_max_m: 0.05,
            goal_entries: 16,
            search_expansions: 200,
            estimate_particles: 200,
            estimate_period_s: 0.0,
            estimate_yield_s: 2.0,
            estimate_guard: true,
            estimate_guard_plans: true,
            estimate_guard_thin: true,
        }
    }
}

impl Spacetime {
    /// Checks every number: finite, in range.
    ///
    /// # Errors
    /// The first field out of range, its value and the range, as text.
    pub fn validate(&self) -> Result<(), String> {
        let ranges = [
            ("spacetime.plan_margin_m", self.plan_margin_m, 1.0),
            ("spacetime.improve_every_s", self.improve_every_s, 3600.0),
            ("spacetime.lag_s", self.lag_s, 3600.0),
            ("spacetime.stuck_s", self.stuck_s, 3600.0),
            ("spacetime.horizon_s", self.horizon_s, 3600.0),
            ("spacetime.growth_m_s", self.growth_m_s, 100.0),
            ("spacetime.growth_max_m", self.growth_max_m, 10.0),
            ("spacetime.estimate_period_s", self.estimate_period_s, 1.0),
            ("spacetime.estimate_yield_s", self.estimate_yield_s, 3600.0),
        ];
        for (field, v, max) in ranges {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("{field} = {v}: must be in [0, {max}]"));
            }
        }
        for (field, v) in [
            ("spacetime.cycle_work", self.cycle_work),
            ("spacetime.cycle_cap", self.cycle_cap),
            ("spacetime.goal_entries", self.goal_entries),
            ("spacetime.search_expansions", self.search_expansions),
            ("spacetime.estimate_particles", self.estimate_particles),
        ] {
            if v == 0 || v > 1_000_000 {
                return Err(format!("{field} = {v}: must be in [1, 1000000]"));
            }
        }
        if self.cycle_cap < self.cycle_work {
            return Err(format!(
                "spacetime.cycle_cap = {}: must be at least spacetime.cycle_work ({})",
                self.cycle_cap, self.cycle_work
            ));
        }
        Ok(())
    }
}

impl Default for SeraSettings {
    fn default() -> Self {
        Self {
            separation: Separation::default(),
            features: Features::SERA,
            prefer_m: 0.08,
            prefer_penalty_rad: 0.5,
            repair: Repair::default(),
            search_budget: 300,
            evade: true,
            evade_radius_rad: 0.8,
            spacetime: Spacetime::default(),
        }
    }
}

impl SeraSettings {
    /// The names of the flags (for `--without` and `--with`): the perception ones
    /// ([`Separation`]'s) and the space-time controller's ([`Features`]).
    pub const FLAGS: [&'static str; 7] = [
        "memory",
        "directional",
        "unseen",
        "prediction",
        "shortcut",
        "unstick",
        "estimate",
    ];

    /// The paper's controller (method `sera-paper`): no flag, in perception or controller.
    pub fn paper() -> Self {
        Self {
            separation: Separation::paper(),
            features: Features::NONE,
            ..Self::default()
        }
    }

    /// Checks the separation model ([`Separation::validate`]), the space-time numbers and
    /// the paper's controller's: finite, not negative, searches of at least one expansion,
    /// a repair weight of at least 1.
    ///
    /// # Errors
    /// The first field out of range, its value and the range, as text.
    pub fn validate(&self) -> Result<(), String> {
        self.separation.validate()?;
        self.spacetime.validate()?;
        let not_negative = [
            ("prefer_m", self.prefer_m, 1.0),
            ("prefer_penalty_rad", self.prefer_penalty_rad, 1e3),
            ("evade_radius_rad", self.evade_radius_rad, 10.0),
        ];
        for (field, v, max) in not_negative {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("{field} = {v}: must be in [0, {max}]"));
            }
        }
        if self.search_budget == 0 {
            return Err("search_budget = 0: must be at least 1".into());
        }
        let w = self.repair.weight;
        if !(w.is_finite() && w >= 1.0) {
            return Err(format!(
                "repair.weight = {w}: must be finite and at least 1"
            ));
        }
        Ok(())
    }

    /// The flag called `name` (one of [`Self::FLAGS`]), if one is.
    pub fn flag(&mut self, name: &str) -> Option<&mut bool> {
        let (sep, f) = (&mut self.separation, &mut self.features);
        Some(match name {
            "memory" => &mut sep.memory,
            "directional" => &mut sep.directional,
            "unseen" => &mut sep.unseen,
            "prediction" => &mut f.prediction,
            "shortcut" => &mut f.shortcut,
            "unstick" => &mut f.unstick,
            "estimate" => &mut f.estimate,
            _ => return None,
        })
    }

    /// These settings with no flag on, the numbers kept (what the `sera-paper` method runs
    /// with the settings it is given).
    pub fn without_flags(&self) -> Self {
        let mut s = self.clone();
        for n in Self::FLAGS {
            if let Some(f) = s.flag(n) {
                *f = false;
            }
        }
        s
    }
}

/// The flat file layout of [`SeraSettings`]: the separation's fields and the paper's
/// controller's side by side, every flag under `features`, the space-time numbers under
/// `spacetime`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct SettingsFile {
    features: FeaturesFile,
    other_speed_m_s: f64,
    joint_speed: f64,
    joint_accel: f64,
    control_dt_s: f64,
    memory_s: f64,
    memory_max_s: f64,
    margin_m: f64,
    prefer_m: f64,
    prefer_penalty_rad: f64,
    blind: bool,
    repair: Repair,
    search_budget: usize,
    unseen_m: f64,
    evade: bool,
    evade_radius_rad: f64,
    evade_min_speed_m_s: f64,
    spacetime: Spacetime,
}

/// Every flag, as one `features` table.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct FeaturesFile {
    memory: bool,
    directional: bool,
    unseen: bool,
    prediction: bool,
    shortcut: bool,
    unstick: bool,
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    estimate: bool,
}

impl Default for SettingsFile {
    fn default() -> Self {
        SeraSettings::default().into()
    }
}

impl Default for FeaturesFile {
    fn default() -> Self {
        SettingsFile::default().features
    }
}

impl From<SeraSettings> for SettingsFile {
    fn from(s: SeraSettings) -> Self {
        let (p, f) = (s.separation, s.features);
        Self {
            features: FeaturesFile {
                memory: p.memory,
                directional: p.directional,
                unseen: p.unseen,
                prediction: f.prediction,
                shortcut: f.shortcut,
                unstick: f.unstick,
                estimate: f.estimate,
            },
            other_speed_m_s: p.other_speed_m_s,
            joint_speed: p.joint_speed,
            joint_accel: p.joint_accel,
            control_dt_s: p.control_dt_s,
            memory_s: p.memory_s,
            memory_max_s: p.memory_max_s,
            margin_m: p.margin_m,
            prefer_m: s.prefer_m,
            prefer_penalty_rad: s.prefer_penalty_rad,
            blind: p.blind,
            repair: s.repair,
            search_budget: s.search_budget,
            unseen_m: p.unseen_m,
            evade: s.evade,
            evade_radius_rad: s.evade_radius_rad,
            evade_min_speed_m_s: p.evade_min_speed_m_s,
            spacetime: s.spacetime,
        }
    }
}

impl From<SettingsFile> for SeraSettings {
    fn from(f: SettingsFile) -> Self {
        let g = f.features;
        Self {
            separation: Separation {
                other_speed_m_s: f.other_speed_m_s,
                joint_speed: f.joint_speed,
                joint_accel: f.joint_accel,
                control_dt_s: f.control_dt_s,
                memory_s: f.memory_s,
                memory_max_s: f.memory_max_s,
                margin_m: f.margin_m,
                unseen_m: f.unseen_m,
                evade_min_speed_m_s: f.evade_min_speed_m_s,
                blind: f.blind,
                memory: g.memory,
                directional: g.directional,
                unseen: g.unseen,
            },
            features: Features {
                prediction: g.prediction,
                shortcut: g.shortcut,
                unstick: g.unstick,
                estimate: g.estimate,
            },
            prefer_m: f.prefer_m,
            prefer_penalty_rad: f.prefer_penalty_rad,
            repair: f.repair,
            search_budget: f.search_budget,
            evade: f.evade,
            evade_radius_rad: f.evade_radius_rad,
            spacetime: f.spacetime,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_layout_round_trips_and_keeps_its_flat_keys() {
        let mut s = SeraSettings::default();
        s.separation.margin_m = 0.05;
        s.separation.unseen = true;
        s.features.shortcut = false;
        s.spacetime.plan_margin_m = 0.07;
        s.prefer_m = 0.1;
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["margin_m"], 0.05);
        assert_eq!(v["features"]["unseen"], true);
        assert_eq!(v["features"]["shortcut"], false);
        assert_eq!(v["spacetime"]["plan_margin_m"], 0.07);
        assert!(v.get("separation").is_none());
        let back: SeraSettings = serde_json::from_value(v).unwrap();
        assert_eq!(back, s);
        // A partial file keeps the defaults; an unknown key is refused, at any depth.
        let p: SeraSettings = serde_json::from_str(r#"{"features": {"memory": false}}"#).unwrap();
        assert!(!p.separation.memory && p.features.prediction);
        assert!(serde_json::from_str::<SeraSettings>(r#"{"margin": 1}"#).is_err());
        // The paper's controller's old features are gone: named, not ignored.
        let e = serde_json::from_str::<SeraSettings>(r#"{"features": {"anytime": true}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("anytime"), "{e}");
        assert!(
            serde_json::from_str::<SeraSettings>(r#"{"spacetime": {"foo": 1}}"#)
                .unwrap_err()
                .to_string()
                .contains("foo")
        );
        let r: SeraSettings = serde_json::from_str(r#"{"repair": {"weight": 3}}"#).unwrap();
        assert_eq!((r.repair.weight, r.repair.local_expansions), (3.0, 0));
    }

    #[test]
    fn out_of_range_settings_are_named() {
        assert_eq!(SeraSettings::default().validate(), Ok(()));
        assert_eq!(SeraSettings::paper().validate(), Ok(()));
        type Case = (&'static str, fn(&mut SeraSettings));
        let cases: [Case; 10] = [
            ("joint_speed", |s| s.separation.joint_speed = -1.0),
            ("control_dt_s", |s| s.separation.control_dt_s = 0.0),
            ("memory_s", |s| s.separation.memory_s = -0.1),
            ("margin_m", |s| s.separation.margin_m = 1e308),
            ("memory_max_s", |s| s.separation.memory_max_s = 0.1),
            ("search_budget", |s| s.search_budget = 0),
            ("repair.weight", |s| s.repair.weight = f64::NAN),
            ("spacetime.cycle_work", |s| s.spacetime.cycle_work = 0),
            ("spacetime.cycle_cap", |s| s.spacetime.cycle_cap = 10),
            ("spacetime.horizon_s", |s| {
                s.spacetime.horizon_s = f64::INFINITY
            }),
        ];
        for (field, set) in cases {
            let mut s = SeraSettings::default();
            set(&mut s);
            let e = s.validate().unwrap_err();
            assert!(e.starts_with(field), "{field}: {e}");
        }
    }

    #[test]
    fn every_flag_name_reaches_one_flag_and_paper_has_none() {
        let mut s = SeraSettings::default();
        for n in SeraSettings::FLAGS {
            *s.flag(n).unwrap() = true;
        }
        let v = serde_json::to_value(&s).unwrap();
        assert!(v["features"]
            .as_object()
            .unwrap()
            .values()
            .all(|b| b == true));
        assert_eq!(
            v["features"].as_object().unwrap().len(),
            SeraSettings::FLAGS.len()
        );
        assert!(s.flag("fast").is_none());
        assert_eq!(
            SeraSettings::default().without_flags(),
            SeraSettings::paper()
        );
    }
}
