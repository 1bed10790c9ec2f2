//! What every sensed method shares and what SERA's controller adds: [`SeraSettings`] (the
//! separation model after ISO/TS 15066 — speeds, accelerations, margins, the obstacle
//! memory — and SERA's own knobs) and [`Features`], sera's changes to the paper's
//! controller, each one flag.

//! SERA's own settings: [`SeraSettings`] holds the [`Separation`] model every sensed method
//! shares and the knobs only SERA's roadmap controller reads; [`Features`] are sera's
//! changes to the paper's controller, each one flag. A settings file (`--settings`) keeps
//! one flat layout for both ([`SeraSettings`]'s serde form), so that the files and the
//! records in `table1.json` stay as they were before the two were told apart.

use sera_graph::Repair;
use serde::{Deserialize, Serialize};

use crate::separation::Separation;

/// Parameters of SERA's controller; `Default` = sera's values, [`SeraSettings::paper`] =
/// the paper's controller (method `sera-paper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "SettingsFile", into = "SettingsFile")]
pub struct SeraSettings {
    /// The separation model (shared with the baselines).
    pub separation: Separation,
    /// sera's improvements over the paper's roadmap controller (each can be turned off
    /// alone; the perception ones are [`Separation`]'s).
    pub features: Features,
    /// Extra room a path should keep beyond `S` (m): nodes inside it cost
    /// `prefer_penalty_rad` more.
    pub prefer_m: f64,
    /// The cost of a node with less than `prefer_m` of room to spare (rad of joint travel).
    pub prefer_penalty_rad: f64,
    /// How a blocked path is repaired: the local bridge's budget and the heuristic weight
    /// of both repair searches (see [`sera_graph::Repair`]).
    pub repair: Repair,
    /// Expansions a reactive search (repair, retry, refinement) may spend in one control
    /// cycle. A search that runs out holds the arm (as when no path exists) and the next
    /// retry gets twice the budget, unbounded from 64× on; success resets it. This keeps a
    /// control cycle near 1 ms while no path exists, instead of exhausting the roadmap every
    /// sensor period.
    pub search_budget: usize,
    /// With `features.anytime`: the expansions a plan's search may spend per control cycle.
    pub cycle_expansions: usize,
    /// With `features.wait`: the shortest wait worth holding for (s).
    pub wait_min_s: f64,
    /// With `features.wait`: the wait as a share of the time the detour adds.
    pub wait_factor: f64,
    /// Move away when stopped and approached.
    pub evade: bool,
    /// Joint-space radius searched for an evasive node (rad).
    pub evade_radius_rad: f64,
    /// The space-time controller's settings (method `sera` and the oracle).
    pub spacetime: Spacetime,
}

/// The knobs of SERA's space-time controller ([`crate::SeraController`]); `Default` = what
/// sera runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Spacetime {
    /// Clearance a plan keeps from what arm_1 may occupy (m), beyond which the governor
    /// seldom has to slow the arm.
    pub plan_margin_m: f64,
    /// Work a control cycle may spend on searches and checks (clearance queries and swept
    /// states; about 3 µs each on the box scene), so that a cycle stays under 1 ms.
    pub cycle_work: usize,
    /// A fresh search from where the arm is this often (s): the plan improves as arm_1's
    /// motion becomes known.
    pub improve_every_s: f64,
    /// Behind its plan's schedule by more than this (s), the arm plans anew (the plan's
    /// timing is what its checks assumed).
    pub lag_s: f64,
    /// No progress toward the goal for this long (s) outside a planned wait is a hold that
    /// does not clear: the arm backs off to room and plans from there.
    pub stuck_s: f64,
    /// How far ahead arm_1's line is continued (s).
    pub horizon_s: f64,
    /// How fast the prediction's uncertainty grows while arm_1 moves (m/s).
    pub growth_m_s: f64,
    /// The most it grows to (m).
    pub growth_max_m: f64,
    /// Roadmap nodes nearest the goal tried for a straight motion into it.
    pub goal_entries: usize,
    /// Predict arm_1's motion (off: it is taken to stay where it was last seen).
    pub prediction: bool,
    /// Try the straight motion to the goal from where the arm is (every tenth cycle).
    pub shortcut: bool,
    /// Break holds that do not clear (off: the arm waits for the way to clear).
    pub unstick: bool,
}

impl Default for Spacetime {
    fn default() -> Self {
        Self {
            plan_margin_m: 0.04,
            cycle_work: 120,
            improve_every_s: 0.25,
            lag_s: 0.05,
            stuck_s: 1.0,
            horizon_s: 0.6,
            growth_m_s: 0.05,
            growth_max_m: 0.05,
            goal_entries: 16,
            prediction: true,
            shortcut: true,
            unstick: true,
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
        ];
        for (field, v, max) in ranges {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("{field} = {v}: must be in [0, {max}]"));
            }
        }
        for (field, v) in [
            ("spacetime.cycle_work", self.cycle_work),
            ("spacetime.goal_entries", self.goal_entries),
        ] {
            if v == 0 || v > 1_000_000 {
                return Err(format!("{field} = {v}: must be in [1, 1000000]"));
            }
        }
        Ok(())
    }
}

/// sera's changes to the paper's roadmap controller, one flag each so that each can be
/// ablated alone (the perception flags — `memory`, `directional`, `unseen` — are
/// [`Separation`]'s, shared with the baselines). `Default` = what sera runs: the flags that
/// measured better than the paper's controller on the tuning seeds (see the README's
/// ablation table); the others are kept, off, for the ablation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Features {
    /// Paths that go straight: each control cycle the arm tries to skip the next node (every
    /// tenth cycle the goal itself) by a straight motion that keeps `prefer_m` of room from
    /// the remembered points (checked again whenever the memory changes). Off: it drives
    /// arm_2's wrist into arm_1's unseen wrist (see the README).
    pub straight: bool,
    /// Held by the governor with nothing approaching for two sensor periods, back off to
    /// the evasive node and plan on from there (else the arm may wait where an edge passes
    /// nearer than its nodes). Off: it loses more than it frees.
    pub back_off: bool,
    /// Every control cycle bounded: a plan's search runs at most
    /// [`SeraSettings::cycle_expansions`] expansions per cycle and goes on in the next
    /// (the arm holds meanwhile), instead of a retry budget that doubles until a search
    /// takes as long as it needs.
    pub anytime: bool,
    /// Waiting is a move: when a threat blocks the path ahead and the detour adds more than
    /// [`SeraSettings::wait_min_s`] of travel, hold where the arm is for that extra time ×
    /// [`SeraSettings::wait_factor`] (a ski-rental rule) and go on along the path if the way
    /// clears, else take the way there is then (and no new wait for as long again). Off: near
    /// a parked arm_1 the wait ends with the arm so close that the radii capped at its own
    /// distance call the blocked path free, and the governor holds it there (see the README).
    pub wait: bool,
}

impl Default for Features {
    fn default() -> Self {
        Self::SERA
    }
}

impl Features {
    /// What sera runs.
    pub const SERA: Features = Features {
        straight: false,
        back_off: false,
        anytime: true,
        wait: false,
    };
    /// None (the paper's controller).
    pub const NONE: Features = Features {
        straight: false,
        back_off: false,
        anytime: false,
        wait: false,
    };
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
            cycle_expansions: 1000,
            wait_min_s: 0.2,
            wait_factor: 0.5,
            evade: true,
            evade_radius_rad: 0.8,
            spacetime: Spacetime::default(),
        }
    }
}

impl SeraSettings {
    /// The names of sera's changes to the paper's controller, in order (for `--without`
    /// and `--with`): the perception ones ([`Separation`]'s) and the roadmap controller's
    /// ([`Features`]).
    pub const FLAGS: [&'static str; 10] = [
        "memory",
        "straight",
        "directional",
        "back-off",
        "anytime",
        "wait",
        "unseen",
        "prediction",
        "shortcut",
        "unstick",
    ];

    /// The paper's controller (method `sera-paper`): no flag, in perception or controller.
    pub fn paper() -> Self {
        Self {
            separation: Separation::paper(),
            features: Features::NONE,
            spacetime: Spacetime {
                prediction: false,
                shortcut: false,
                unstick: false,
                ..Spacetime::default()
            },
            ..Self::default()
        }
    }

    /// Checks the separation model ([`Separation::validate`]) and SERA's own numbers:
    /// finite, not negative, searches of at least one expansion, a repair weight of at
    /// least 1.
    ///
    /// # Errors
    /// The first field out of range, its value and the range, as text.
    pub fn validate(&self) -> Result<(), String> {
        self.separation.validate()?;
        self.spacetime.validate()?;
        let not_negative = [
            ("prefer_m", self.prefer_m, 1.0),
            ("prefer_penalty_rad", self.prefer_penalty_rad, 1e3),
            ("wait_min_s", self.wait_min_s, 3600.0),
            ("wait_factor", self.wait_factor, 1e3),
            ("evade_radius_rad", self.evade_radius_rad, 10.0),
        ];
        for (field, v, max) in not_negative {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(format!("{field} = {v}: must be in [0, {max}]"));
            }
        }
        for (field, v) in [
            ("search_budget", self.search_budget),
            ("cycle_expansions", self.cycle_expansions),
        ] {
            if v == 0 {
                return Err(format!("{field} = 0: must be at least 1"));
            }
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
        let (sep, f, st) = (
            &mut self.separation,
            &mut self.features,
            &mut self.spacetime,
        );
        Some(match name {
            "memory" => &mut sep.memory,
            "straight" => &mut f.straight,
            "directional" => &mut sep.directional,
            "back-off" => &mut f.back_off,
            "anytime" => &mut f.anytime,
            "wait" => &mut f.wait,
            "unseen" => &mut sep.unseen,
            "prediction" => &mut st.prediction,
            "shortcut" => &mut st.shortcut,
            "unstick" => &mut st.unstick,
            _ => return None,
        })
    }

    /// These settings with no flag of sera's on, the separation's numbers kept (what the
    /// `sera-paper` method runs with the settings it is given).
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

/// The flat file layout of [`SeraSettings`]: the separation's fields and SERA's side by
/// side, every flag under `features` (as files and records were written before the
/// separation model had its own type).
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
    oracle: bool,
    repair: Repair,
    search_budget: usize,
    cycle_expansions: usize,
    wait_min_s: f64,
    wait_factor: f64,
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
    straight: bool,
    directional: bool,
    back_off: bool,
    anytime: bool,
    wait: bool,
    unseen: bool,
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
                straight: f.straight,
                directional: p.directional,
                back_off: f.back_off,
                anytime: f.anytime,
                wait: f.wait,
                unseen: p.unseen,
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
            oracle: p.oracle,
            repair: s.repair,
            search_budget: s.search_budget,
            cycle_expansions: s.cycle_expansions,
            wait_min_s: s.wait_min_s,
            wait_factor: s.wait_factor,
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
                oracle: f.oracle,
                memory: g.memory,
                directional: g.directional,
                unseen: g.unseen,
            },
            features: Features {
                straight: g.straight,
                back_off: g.back_off,
                anytime: g.anytime,
                wait: g.wait,
            },
            prefer_m: f.prefer_m,
            prefer_penalty_rad: f.prefer_penalty_rad,
            repair: f.repair,
            search_budget: f.search_budget,
            cycle_expansions: f.cycle_expansions,
            wait_min_s: f.wait_min_s,
            wait_factor: f.wait_factor,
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
        s.features.wait = true;
        s.prefer_m = 0.1;
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v["margin_m"], 0.05);
        assert_eq!(v["features"]["unseen"], true);
        assert_eq!(v["features"]["wait"], true);
        assert!(v.get("separation").is_none());
        let back: SeraSettings = serde_json::from_value(v).unwrap();
        assert_eq!(back, s);
        // A partial file keeps the defaults; an unknown key is refused.
        let p: SeraSettings = serde_json::from_str(r#"{"features": {"memory": false}}"#).unwrap();
        assert!(!p.separation.memory && p.features.anytime);
        assert!(serde_json::from_str::<SeraSettings>(r#"{"margin": 1}"#).is_err());
        assert!(
            serde_json::from_str::<SeraSettings>(r#"{"repair": {"foo": 1}}"#)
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
        let cases: [Case; 7] = [
            ("joint_speed", |s| s.separation.joint_speed = -1.0),
            ("control_dt_s", |s| s.separation.control_dt_s = 0.0),
            ("memory_s", |s| s.separation.memory_s = -0.1),
            ("margin_m", |s| s.separation.margin_m = 1e308),
            ("memory_max_s", |s| s.separation.memory_max_s = 0.1),
            ("search_budget", |s| s.search_budget = 0),
            ("repair.weight", |s| s.repair.weight = f64::NAN),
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
        assert!(s.flag("fast").is_none());
        assert_eq!(
            SeraSettings::default().without_flags(),
            SeraSettings::paper()
        );
    }
}
